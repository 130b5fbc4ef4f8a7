"""``python -m ricepsd.synth``."""
from .cli import main

raise SystemExit(main())
