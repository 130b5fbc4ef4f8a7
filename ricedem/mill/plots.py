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


SPEED_FIGURES = {"contact_number": ("contact number", 1.0, "Fig. 13"),
                 "mean_normal_force_N": ("normal force per contact, N", 1.0, "Figs. 8, 10, 11"),
                 "mean_sliding_distance_m": ("sliding distance per contact per step, um", 1e6, "Figs. 8, 10, 11"),
                 "abrasion_rate_g_s": ("abrasion rate, g/s", 1.0, ""),
                 "lifetime_sliding_distance_m": ("sliding distance over a contact's life, um", 1e6,
                                                 "Figs. 8, 10, 11")}


def speed_pngs(tab, out: Path) -> list[Path]:
    """One figure per quantity of the sweep's per-speed table (`compare.speed_table`): three panels
    (pp, pr, ps), the quantity against region, one line per speed with one standard error."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    rpms = sorted(tab.rpm.unique())
    for q, (label, scale, fig_ref) in SPEED_FIGURES.items():
        fig, axes = plt.subplots(1, 3, figsize=(10.0, 3.2), sharex=True)
        for ax, c in zip(axes, ("pp", "pr", "ps")):
            for r in rpms:
                t = tab[(tab.rpm == r) & (tab.contact_type == c)].sort_values("region")
                ax.errorbar(t.region, t[q] * scale, yerr=t[f"{q}_err"] * scale, marker="o", ms=3,
                            capsize=2, lw=1, label=f"{r:g} rpm")
            ax.set_title(c)
            ax.set_xlabel("region")
        axes[0].set_ylabel(label)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"{label} by region and speed" + (f" (the seed's {fig_ref})" if fig_ref else ""), fontsize=9)
        fig.tight_layout()
        p = Path(out) / f"sweep_{q}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def tornado_png(rows: list[dict], path: Path, rpms=(700.0, 1400.0), seed_top=None, experiment=None) -> Path:
    """Change of Ar against the baseline per variant at each speed (bars, one-sigma whiskers),
    sorted by the size of the change at the top speed; with the seed's Eq. (7) and experiment
    at the top speed as lines where given."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    top = f"{max(rpms):g}"
    var = [r for r in rows if r["key"] != "baseline"]

    def size(r):
        vals = [abs(r[f"change_{rpm:g}"]) for rpm in rpms if np.isfinite(r[f"change_{rpm:g}"])]
        return max(vals) if vals else 0.0
    var.sort(key=size)
    base = next((r for r in rows if r["key"] == "baseline"), None)
    fig, ax = plt.subplots(figsize=(10.0, 0.55 * len(var) + 1.8))
    y = np.arange(len(var))
    h = 0.8 / len(rpms)
    for k, rpm in enumerate(sorted(rpms)):
        tag = f"{rpm:g}"
        c = np.array([100 * r[f"change_{tag}"] for r in var])
        e = np.array([100 * r[f"change_{tag}_err"] for r in var])
        ax.barh(y + (k - (len(rpms) - 1) / 2) * h, c, height=h, xerr=e, capsize=2,
                label=f"{tag} rpm", color=("tab:blue", "tab:orange", "tab:green")[k % 3])
    if base is not None:
        b = base[f"ar_{top}_g_s"]
        for val, lab, ls in ((seed_top, "seed Eq. (7)", "--"), (experiment, "seed experiment", ":")):
            if val:
                ax.axvline(100 * (val / b - 1), color="k", ls=ls, lw=1, label=f"{lab} at {top} rpm")
    ax.axvline(0, color="0.4", lw=0.8)
    ax.set_yticks(y)
    def label(r):
        gone = [f"{rpm:g}" for rpm in sorted(rpms) if not np.isfinite(r[f"change_{rpm:g}"])]
        return f"{r['choice']}: {r['key']}" + (f"\n(no result at {', '.join(gone)} rpm)" if gone else "")
    ax.set_yticklabels([label(r) for r in var], fontsize=8)
    ax.set_xlabel("abrasion rate against the baseline, %")
    ax.set_title("What the seed leaves open: change of Ar (one-sigma whiskers)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
