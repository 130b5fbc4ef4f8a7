"""ParaView frames: binary, zlib-compressed VTU files written by meshio, and .pvd time series.

A run folder's `vtk/` holds
- `particles_NNNNN.vtu`: one point per active sphere (clump spheres of multi-sphere grains), a
  vertex cell each, with the point arrays of `particle_arrays`;
- `meshes_NNNNN.vtu` (scenes with mesh walls): the wall triangles where they are at that time,
  with the cell arrays of `mesh_arrays`; `meshes.vtu`: the same at the start of the run;
- `particles.pvd`, `meshes.pvd`: the series, one `DataSet` per frame whose `timestep` is the
  simulated time (s). ParaView opens the .pvd and plays the run in simulated time.
"""
from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np

__all__ = ["VTU_OPTIONS", "VtkWriter", "mesh_arrays", "particle_arrays", "read_pvd", "write_pvd",
           "write_vtu_mesh", "write_vtu_points"]

# meshio's VTU writer: every DataArray format="binary" (base64), zlib-compressed in 32 kB blocks
VTU_OPTIONS = {"binary": True, "compression": "zlib"}

_FRAME = re.compile(r"^(particles|meshes)_(\d{5,})\.vtu$")


def _array(v, n, name):
    a = np.asarray(v)
    if a.dtype == np.bool_:
        a = a.astype(np.uint8)
    elif a.dtype.kind in "iu" and a.dtype.itemsize < 4:
        a = a.astype(np.int32)
    if len(a) != n:
        raise ValueError(f"VTU array {name!r}: {len(a)} values for {n} points/cells")
    return np.ascontiguousarray(a)


def _write(path, mesh) -> None:
    """Write through a temporary name, so a viewer that follows a running job never opens half a file."""
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    meshio.write(tmp, mesh, file_format="vtu", **VTU_OPTIONS)
    os.replace(tmp, path)


def write_vtu_points(path, points, point_data: dict) -> None:
    """Points (N,3) with one vertex cell each; `point_data` name -> (N,) or (N,k) array."""
    pts = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    n = len(pts)
    cells = [meshio.CellBlock("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
    _write(path, meshio.Mesh(pts, cells, point_data={k: _array(v, n, k) for k, v in point_data.items()}))


def write_vtu_mesh(path, vertices, faces, cell_data: dict) -> None:
    """Triangles: `vertices` (V,3), `faces` (T,3) indices; `cell_data` name -> (T,) or (T,k) array."""
    pts = np.ascontiguousarray(vertices, dtype=np.float64).reshape(-1, 3)
    tri = np.ascontiguousarray(faces, dtype=np.int64).reshape(-1, 3)
    cd = {k: [_array(v, len(tri), k)] for k, v in cell_data.items()}
    _write(path, meshio.Mesh(pts, [meshio.CellBlock("triangle", tri)], cell_data=cd))


def particle_arrays(sim):
    """(points, point arrays) of the active spheres of `sim`.

    Per sphere: `radius` (m), `body` (the grain's id, as in particles_final.csv), `material`
    (index into the scene's [[materials]]), `template` (index of the grain's template),
    `velocity`, `omega` (the grain's centre-of-mass velocity, m/s, and angular velocity, rad/s),
    `speed` (|velocity|). With the scene's "wear" effect also the engine's Archard wear work
    (sum of Fn |vt| dt since the start, J): `wear_work_J` of the sphere (`wear_work_pp_J` from
    grain-grain contacts plus `wear_work_pw_J` from wall contacts) and `grain_wear_work_J`, the
    sum over the grain's spheres (the same on each of them). The worn volume is K W / H.
    """
    sbody = sim.sbody
    s = np.nonzero(sim.active[sbody])[0]
    b = sbody[s]
    vel = sim.bvel[b]
    d = {"radius": sim.srad[s], "body": sim.body_id[b]}
    if getattr(sim, "smat", None) is not None:
        d["material"] = sim.smat[s]
    if getattr(sim, "btemplate", None) is not None:
        d["template"] = sim.btemplate[b]
    d.update({"velocity": vel, "speed": np.linalg.norm(vel, axis=1), "omega": sim.bomega[b]})
    if _has_wear(sim):
        pp = np.asarray(sim.spheres.wear_work_pp, dtype=np.float64)
        pw = np.asarray(sim.spheres.wear_work_pw, dtype=np.float64).sum(axis=1)
        tot = pp + pw
        grain = np.bincount(sbody, weights=tot, minlength=len(sim.active))
        d.update({"wear_work_J": tot[s], "wear_work_pp_J": pp[s], "wear_work_pw_J": pw[s],
                  "grain_wear_work_J": grain[b]})
    return sim.spos[s], d


def _has_wear(sim) -> bool:
    """Whether the scene asked for the "wear" effect (the engine integrates Fn |vt| dt only then)."""
    flag = getattr(sim, "f_wear", None)
    if flag is None:
        flag = "wear" in sim.scene.data["simulation"]["effects"]
    return bool(flag)


def mesh_arrays(sim):
    """(vertices, faces, cell arrays) of the mesh walls of `sim` where they are now.

    Per triangle: `wall` (the wall's index in the scene's [[walls]]), `wear_work_J` (the
    particle-wall Fn |vt| dt accumulated on it from the observers' contact samples, J) and
    `wear_work_J_per_m2` (the same per unit area)."""
    tri = np.asarray(sim.tri_v, dtype=np.float64)
    verts = tri.reshape(-1, 3)
    faces = np.arange(len(verts), dtype=np.int64).reshape(-1, 3)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    wear = np.asarray(sim.tri_wear, dtype=np.float64)
    return verts, faces, {"wall": sim.tri_wall, "wear_work_J": wear,
                          "wear_work_J_per_m2": wear / np.where(area > 0, area, 1.0)}


def write_pvd(path, entries) -> None:
    """A ParaView collection: `entries` = [(time_s, file name relative to the .pvd), ...]."""
    root = ET.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    col = ET.SubElement(root, "Collection")
    for t, name in entries:
        ET.SubElement(col, "DataSet", timestep=f"{float(t):.12g}", group="", part="0", file=str(name))
    ET.indent(root)
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    ET.ElementTree(root).write(tmp, encoding="utf-8", xml_declaration=True)
    os.replace(tmp, path)


def read_pvd(path):
    """[(time_s, file name), ...] of a .pvd collection, in file order."""
    root = ET.parse(path).getroot()
    return [(float(e.get("timestep")), e.get("file")) for e in root.iter("DataSet")]


class VtkWriter:
    """Sphere frames (particles_NNNNN.vtu) and wall meshes (meshes_NNNNN.vtu) plus .pvd series.

    `resume_t`: continue the series of an earlier run into the same folder, keeping its frames
    up to that time (a `--resume`); otherwise earlier frames in the folder are removed."""

    def __init__(self, out_dir, resume_t: float | None = None):
        self.dir = Path(out_dir) / "vtk"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.frames = []
        self.mesh_frames = []
        self._next = 0
        if resume_t is None:
            self._remove_old()
        else:
            self._keep_until(float(resume_t))

    def _remove_old(self):
        for p in self.dir.iterdir():
            if _FRAME.match(p.name) or p.name in ("particles.pvd", "meshes.pvd"):
                p.unlink()

    def _keep_until(self, t_end):
        tol = 1e-9 * max(1.0, abs(t_end))
        for fname, frames in (("particles.pvd", self.frames), ("meshes.pvd", self.mesh_frames)):
            p = self.dir / fname
            if not p.exists():
                continue
            for t, name in read_pvd(p):
                m = _FRAME.match(name or "")
                if m and t <= t_end + tol and (self.dir / name).exists():
                    frames.append((t, name))
                    self._next = max(self._next, int(m.group(2)) + 1)

    def frame(self, sim) -> None:
        k = self._next
        self._next += 1
        name = f"particles_{k:05d}.vtu"
        pts, data = particle_arrays(sim)
        write_vtu_points(self.dir / name, pts, data)
        self.frames.append((float(sim.t), name))
        if sim.T:
            mname = f"meshes_{k:05d}.vtu"
            self.meshes(sim, mname)
            self.mesh_frames.append((float(sim.t), mname))
        self._write_pvd()

    def meshes(self, sim, name="meshes.vtu") -> None:
        if not sim.T:
            return
        write_vtu_mesh(self.dir / name, *mesh_arrays(sim))

    def _write_pvd(self):
        for fname, frames in (("particles.pvd", self.frames), ("meshes.pvd", self.mesh_frames)):
            if frames:
                write_pvd(self.dir / fname, frames)

    def close(self):
        self._write_pvd()
