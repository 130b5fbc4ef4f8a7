"""Where on a grain the wear happens: slots of a clump along its long axis.

A multi-sphere grain's spheres are numbered by their position along the
grain's long axis (slot 0 at one tip, slot n-1 at the other): a contact's
wear is charged to the slot of the sphere that touched, in the grain's own
frame, whatever the grain's orientation.  Each slot owns the segment of the
grain between the midpoints to its neighbours (the end slots reach the tips),
which is what ``pipelines.wear`` needs to turn a wear profile into a length
and width change.

Pure numpy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contacts import N_TYPES, OTHER

__all__ = ["SlotLayout", "slot_layout", "slot_work"]


@dataclass(frozen=True)
class SlotLayout:
    axis: np.ndarray          # (3,) unit long axis in the body frame
    offsets: np.ndarray       # (n, 3) sphere centres in slot order
    axial: np.ndarray         # (n,) centre positions along the axis, m, increasing
    radii: np.ndarray         # (n,) in slot order
    half_length: float        # tip distance from the centre of mass along the axis, m

    @property
    def n(self) -> int:
        return len(self.axial)

    def segments_rel(self) -> np.ndarray:
        """(n, 2) segment bounds along the axis, as fractions of the half-length (-1 .. 1)."""
        mid = 0.5 * (self.axial[1:] + self.axial[:-1])
        lo = np.concatenate([[self.axial[0] - self.radii[0]], mid])
        hi = np.concatenate([mid, [self.axial[-1] + self.radii[-1]]])
        return np.column_stack([lo, hi]) / self.half_length

    def slots_of(self, offsets: np.ndarray, tol: float | None = None) -> np.ndarray:
        """Slot of each sphere given its body-frame centre; -1 where none matches within ``tol``.

        The nearest slot along the axis, then a check of the full distance to its centre (a
        sphere of another template falls out): linear in the number of spheres."""
        off = np.asarray(offsets, dtype=np.float64).reshape(-1, 3)
        tol = 0.05 * float(self.radii.min()) if tol is None else tol
        ax = off @ self.axis
        if self.n == 1:
            k = np.zeros(len(off), np.int64)
        else:
            k = np.searchsorted(0.5 * (self.axial[1:] + self.axial[:-1]), ax).astype(np.int64)
        d2 = np.sum((off - self.offsets[k]) ** 2, axis=1)
        return np.where(d2 <= tol * tol, k, -1)


def slot_layout(offsets, radii) -> SlotLayout:
    """Slots of a template (sphere centres in its principal frame, COM at 0).

    The long axis is the direction of the largest spread of the centres (for
    a single sphere, x); slots follow the centres' positions along it.
    """
    off = np.asarray(offsets, dtype=np.float64).reshape(-1, 3)
    rad = np.asarray(radii, dtype=np.float64).ravel()
    if len(off) != len(rad) or len(off) == 0:
        raise ValueError(f"slot_layout: {len(off)} centres and {len(rad)} radii")
    if len(off) == 1:
        axis = np.array([1.0, 0.0, 0.0])
    else:
        c = off - off.mean(axis=0)
        _, vecs = np.linalg.eigh(c.T @ c)
        axis = vecs[:, -1]
        if axis[np.argmax(np.abs(axis))] < 0:
            axis = -axis
    ax = off @ axis
    order = np.argsort(ax, kind="stable")
    half = float(max(np.max(ax + rad), np.max(-(ax - rad))))
    return SlotLayout(axis, off[order], ax[order], rad[order], half)


def slot_work(slots: np.ndarray, work_pp: np.ndarray, work_pw: np.ndarray, wall_type: np.ndarray,
              n_slots: int) -> np.ndarray:
    """(n_slots, N_TYPES + 1) sums of per-sphere wear work by slot and contact type.

    ``work_pp``: (spheres,) pair work; ``work_pw``: (spheres, walls) wall work;
    ``wall_type``: (walls,) contact type of each wall (PR, PS or OTHER).
    Spheres with slot -1 are left out.
    """
    s = np.asarray(slots, dtype=np.int64)
    wt = np.minimum(np.asarray(wall_type, dtype=np.int64), OTHER)
    onehot = np.zeros((len(wt), N_TYPES + 1))
    onehot[np.arange(len(wt)), wt] = 1.0
    per_type = np.asarray(work_pw, np.float64) @ onehot               # (spheres, 4): pr, ps, other by column
    per_type[:, 0] = work_pp
    ok = s >= 0
    key = s[ok][:, None] * (N_TYPES + 1) + np.arange(N_TYPES + 1)[None, :]
    out = np.bincount(key.ravel(), weights=per_type[ok].ravel(), minlength=n_slots * (N_TYPES + 1))
    return out[: n_slots * (N_TYPES + 1)].reshape(n_slots, N_TYPES + 1)
