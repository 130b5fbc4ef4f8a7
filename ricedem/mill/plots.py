"""Pictures of a mill run's tables (matplotlib, Agg; imported only when a picture is written)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def screen_pressure_png(rows: list[dict], path: Path) -> Path:
    """The unrolled screen: pressure by position around the octagon (mm) and height (mm)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    faces = max(r["face"] for r in rows) + 1
    strips = max(r["strip"] for r in rows) + 1
    z = sorted({r["z_lo_m"] for r in rows})
    nz = len(z)
    side = rows[0]["u_hi_m"] - rows[0]["u_lo_m"]
    p = np.zeros((nz, faces * strips))
    for r in rows:
        p[z.index(r["z_lo_m"]), r["face"] * strips + r["strip"]] = r["pressure_Pa"]
    z_hi = max(r["z_hi_m"] for r in rows)
    fig, ax = plt.subplots(figsize=(8.0, 3.6))
    im = ax.imshow(p, origin="lower", aspect="auto", cmap="magma",
                   extent=(0, faces * strips * side * 1e3, z[0] * 1e3, z_hi * 1e3))
    for f in range(1, faces):
        ax.axvline(f * strips * side * 1e3, color="w", lw=0.6, ls=":")
    ax.set_xlabel("position around the screen, mm (dotted: corners)")
    ax.set_ylabel("height, mm")
    ax.set_title("Particle-screen normal force per unit area (Fig. 12)", fontsize=10)
    fig.colorbar(im, ax=ax, label="pressure, Pa")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
