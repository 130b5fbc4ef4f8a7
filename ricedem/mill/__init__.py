"""The seed's vertical rice mill: geometry builder (``geometry``), its
dimensions (``dimensions``), the statistics observer plugged into
``ricedem simulate`` (``observe``), the result files (``output``) and the
speed sweep with the Eq. (7) fit (``sweep``, ``cli_sweep``)."""
from .dimensions import MillDimensions
from .geometry import build_part

__all__ = ["MillDimensions", "build_part"]
