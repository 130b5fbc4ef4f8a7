"""Run outputs: particles_final.csv, summary.json, VTU/PVD frames and meshes for ParaView."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["write_particles_csv", "write_summary", "VtkWriter", "write_state_csv"]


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
    d = sim.summary()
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


def _da(name, arr, ncomp=1, typ="Float64"):
    a = np.asarray(arr)
    fmt = "%d" if typ.startswith("Int") else "%.9g"
    body = " ".join(fmt % v for v in a.reshape(-1))
    return (f'<DataArray type="{typ}" Name="{name}" NumberOfComponents="{ncomp}" format="ascii">'
            f"{body}</DataArray>\n")


def write_vtu_points(path, points, point_data: dict) -> None:
    n = len(points)
    with open(path, "w") as fh:
        fh.write('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">\n'
                 f'<UnstructuredGrid><Piece NumberOfPoints="{n}" NumberOfCells="{n}">\n<PointData>\n')
        for k, v in point_data.items():
            v = np.asarray(v)
            typ = "Int64" if v.dtype.kind in "iub" else "Float64"
            fh.write(_da(k, v.astype(np.int64) if typ == "Int64" else v, 1 if v.ndim == 1 else v.shape[1], typ))
        fh.write("</PointData>\n<Points>\n" + _da("Points", points, 3) + "</Points>\n<Cells>\n")
        fh.write(_da("connectivity", np.arange(n), 1, "Int64"))
        fh.write(_da("offsets", np.arange(1, n + 1), 1, "Int64"))
        fh.write(_da("types", np.ones(n, np.int64), 1, "UInt8"))
        fh.write("</Cells>\n</Piece></UnstructuredGrid></VTKFile>\n")


def write_vtu_mesh(path, vertices, faces, cell_data: dict) -> None:
    nv, nf = len(vertices), len(faces)
    with open(path, "w") as fh:
        fh.write('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">\n'
                 f'<UnstructuredGrid><Piece NumberOfPoints="{nv}" NumberOfCells="{nf}">\n<CellData>\n')
        for k, v in cell_data.items():
            v = np.asarray(v)
            typ = "Int64" if v.dtype.kind in "iub" else "Float64"
            fh.write(_da(k, v, 1 if v.ndim == 1 else v.shape[1], typ))
        fh.write("</CellData>\n<Points>\n" + _da("Points", vertices, 3) + "</Points>\n<Cells>\n")
        fh.write(_da("connectivity", np.asarray(faces).reshape(-1), 1, "Int64"))
        fh.write(_da("offsets", 3 * np.arange(1, nf + 1), 1, "Int64"))
        fh.write(_da("types", np.full(nf, 5, np.int64), 1, "UInt8"))
        fh.write("</Cells>\n</Piece></UnstructuredGrid></VTKFile>\n")


class VtkWriter:
    """Sphere frames (particles_NNNNN.vtu) and wall meshes (meshes_NNNNN.vtu) plus .pvd series."""

    def __init__(self, out_dir):
        self.dir = Path(out_dir) / "vtk"
        self.dir.mkdir(parents=True, exist_ok=True)
        self.frames = []
        self.mesh_frames = []

    def frame(self, sim) -> None:
        k = len(self.frames)
        s_act = sim.active[sim.sbody]
        b = sim.sbody[s_act]
        name = f"particles_{k:05d}.vtu"
        write_vtu_points(self.dir / name, sim.spos[s_act],
                         {"radius": sim.srad[s_act], "body": sim.body_id[b], "velocity": sim.bvel[b],
                          "speed": np.linalg.norm(sim.bvel[b], axis=1), "omega": sim.bomega[b]})
        self.frames.append((sim.t, name))
        if sim.T:
            mname = f"meshes_{k:05d}.vtu"
            self.meshes(sim, mname)
            self.mesh_frames.append((sim.t, mname))
        self._write_pvd()

    def meshes(self, sim, name="meshes.vtu") -> None:
        if not sim.T:
            return
        tv = sim.tri_v.reshape(-1, 3)
        faces = np.arange(len(tv)).reshape(-1, 3)
        area = 0.5 * np.linalg.norm(np.cross(sim.tri_v[:, 1] - sim.tri_v[:, 0],
                                             sim.tri_v[:, 2] - sim.tri_v[:, 0]), axis=1)
        write_vtu_mesh(self.dir / name, tv, faces,
                       {"wall": sim.tri_wall, "wear_work_J": sim.tri_wear,
                        "wear_work_J_per_m2": sim.tri_wear / np.where(area > 0, area, 1.0)})

    def _write_pvd(self):
        for fname, frames in (("particles.pvd", self.frames), ("meshes.pvd", self.mesh_frames)):
            if not frames:
                continue
            lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1">', "<Collection>"]
            lines += [f'<DataSet timestep="{t:.9g}" group="" part="0" file="{n}"/>' for t, n in frames]
            lines += ["</Collection>", "</VTKFile>"]
            (self.dir / fname).write_text("\n".join(lines) + "\n")

    def close(self):
        self._write_pvd()
