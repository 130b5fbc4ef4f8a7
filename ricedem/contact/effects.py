"""The registry of effects: the one list that the scene, the engine and the LIGGGHTS export read.

An effect is a name in a scene's `simulation.effects`. Each maps to one compile-time flag of
the kernels (ricedem/engine/kernels/), so a term that a scene does not name is pruned and
runs no code ("simulate only the effects a scene calls for"). Adding a term: add it here, give
it a flag in `KernelFlags`, and call it in the kernel under that flag.
"""
from __future__ import annotations

from dataclasses import dataclass

# name -> what it adds
EFFECTS = {
    "hertz": "Hertz normal spring + dashpot (always needed)",
    "hertz_mindlin": "Hertz normal + Mindlin tangential spring with history",
    "coulomb_friction": "Coulomb cap mu_s |F_n| on the tangential spring",
    "rolling_friction": "EDEM type A rolling friction (constant directional torque)",
    "rolling_friction_cdt": "LIGGGHTS cdt rolling friction",
    "gravity": "body force m g",
    "wear": "per-contact F_n, |v_t| bookkeeping for wear statistics",
    "shared_damping": "multi-sphere correction: the n contacts that two bodies (or a body and a "
                      "wall) share split the body mass among their dashpots (m*/n each)",
}
DEFAULT = ("hertz_mindlin", "coulomb_friction", "gravity")
ROLL_NONE, ROLL_EDEM_A, ROLL_CDT = 0, 1, 2


def check(effects) -> str | None:
    """Why a list of effect names cannot run (None when it can)."""
    if not isinstance(effects, (list, tuple)) or not all(isinstance(e, str) for e in effects):
        return f"must be a list of names, got {effects!r}"
    for e in effects:
        if e not in EFFECTS:
            return f"unknown effect {e!r} (known: {', '.join(EFFECTS)})"
    if "hertz" not in effects and "hertz_mindlin" not in effects:
        return "needs a normal contact term: add \"hertz_mindlin\" (or \"hertz\")"
    if "coulomb_friction" in effects and "hertz_mindlin" not in effects:
        return "\"coulomb_friction\" caps the tangential spring: add \"hertz_mindlin\""
    if "rolling_friction" in effects and "rolling_friction_cdt" in effects:
        return "choose one of rolling_friction / rolling_friction_cdt"
    return None


@dataclass(frozen=True)
class KernelFlags:
    """The kernels' compile-time flags of a list of effects."""
    tang: bool      # Mindlin tangential spring
    cap: bool       # Coulomb cap on it
    roll: int       # ROLL_NONE, ROLL_EDEM_A or ROLL_CDT
    wear: bool      # per-contact F_n, |v_t|, |v_n| and per-sphere work sums
    grav: bool      # body force
    share: bool = False  # dashpots of the contacts of one body pair share its mass

    @classmethod
    def of(cls, effects) -> "KernelFlags":
        eff = set(effects)
        roll = ROLL_EDEM_A if "rolling_friction" in eff else (
            ROLL_CDT if "rolling_friction_cdt" in eff else ROLL_NONE)
        return cls(tang="hertz_mindlin" in eff, cap="coulomb_friction" in eff, roll=roll,
                   wear="wear" in eff, grav="gravity" in eff, share="shared_damping" in eff)
