"""Run outputs: particles_final.csv, summary.json, VTU/PVD frames and meshes for ParaView (`ricedem.output.vtk`)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .summary import run_summary
from .vtk import VtkWriter, read_pvd, write_pvd, write_vtu_mesh, write_vtu_points

__all__ = ["write_particles_csv", "write_summary", "VtkWriter", "write_state_csv", "read_pvd", "write_pvd",
           "write_vtu_mesh", "write_vtu_points"]


def write_particles_csv(sim, path) -> None:
    """id,x,y,z,vx,vy,vz,wx,wy,wz (SI) for every active body (clump centre of mass)."""
    write_state_csv(path, sim.bpos, sim.bvel, sim.bomega, sim.active, getattr(sim, "body_id", None))


def write_state_csv(path, pos, vel, omega, active, ids=None) -> None:
    """Rows in id order; `ids[b]` is the id of memory slot b (default: the slot itself)."""
    act = np.asarray(active)
    ids = np.arange(len(act)) if ids is None else np.asarray(ids)
    idx = np.nonzero(act)[0]
    idx = idx[np.argsort(ids[idx], kind="stable")]
    data = np.column_stack([ids[idx], pos[idx], vel[idx], omega[idx]])
    with open(path, "w") as fh:
        fh.write("id,x,y,z,vx,vy,vz,wx,wy,wz\n")
        for row in data:
            fh.write("%d," % int(row[0]) + ",".join("%.10g" % x for x in row[1:]) + "\n")


def write_summary(sim, path, extra: dict | None = None) -> dict:
    d = run_summary(sim)
    if extra:
        d.update(extra)
    Path(path).write_text(json.dumps(d, indent=2, default=_jsonable))
    return d


def _jsonable(x):
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)
