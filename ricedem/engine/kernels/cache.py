"""The explicit cache step of the kernels: drop compiled kernels whose inlined sources changed.

Numba's on-disk cache (`cache=True`) keys a kernel by its own file only, so it does not notice
an edit of the contact terms in ricedem/contact/*.py or of the shared `contact_force`, which
are inlined into the force kernels. `prepare_cache()` hashes those sources and this package,
and deletes this package's cached kernels when the hash differs from the one recorded beside
them. `Simulation` calls it once per process before its first kernel call; importing the
kernels touches no file.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

_done = False


def sources() -> list[Path]:
    """The files whose content the compiled kernels depend on."""
    here = Path(__file__).resolve().parent
    return sorted(here.glob("*.py")) + sorted((here.parent.parent / "contact").glob("*.py"))


def prepare_cache() -> bool:
    """Delete stale cached kernels (once per process); True if it deleted any."""
    global _done
    if _done:
        return False
    _done = True
    h = hashlib.sha1(b"".join(p.read_bytes() for p in sources())).hexdigest()
    cache = Path(__file__).resolve().parent / "__pycache__"
    stamp = cache / "kernels.deps"
    try:
        if stamp.exists() and stamp.read_text() == h:
            return False
        cache.mkdir(exist_ok=True)
        stale = list(cache.glob("*.nbi")) + list(cache.glob("*.nbc"))
        for f in stale:
            f.unlink()
        stamp.write_text(h)
        return bool(stale)
    except OSError:        # a read-only install: Numba then compiles in memory or elsewhere
        return False
