"""Wall geometry: triangle meshes (STL in and out, by meshio) and small helpers.

A `TriMesh` holds welded vertices (shared between faces), so the contact code can tell a
shared edge or vertex from two different ones (needed to avoid double-counting contacts).
"""
from __future__ import annotations

import math
import tempfile
import warnings
from pathlib import Path

import meshio
import numpy as np

__all__ = ["TriMesh", "rotation_matrix"]


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """Rotation matrix for a right-handed rotation by `angle` (rad) about `axis` (Rodrigues).
    Scalar math throughout: the engine calls it for every rotating wall at every step."""
    x, y, z = (float(v) for v in axis)
    n = math.sqrt(x * x + y * y + z * z)
    x, y, z = x / n, y / n, z / n
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return np.array([
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ])


class TriMesh:
    """Triangle mesh: `vertices` (V,3) float64, `faces` (T,3) int64 (counter-clockwise seen
    from the side the normal points to)."""

    def __init__(self, vertices, faces, name: str = ""):
        v = np.ascontiguousarray(vertices, dtype=np.float64)
        f = np.ascontiguousarray(faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"TriMesh {name!r}: vertices must be (V,3), got {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise ValueError(f"TriMesh {name!r}: faces must be (T,3), got {f.shape}")
        if f.size and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError(f"TriMesh {name!r}: face index out of range")
        self.vertices = v
        self.faces = f
        self.name = name

    # ----------------------------------------------------------------- properties
    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @property
    def normals(self) -> np.ndarray:
        p = self.vertices[self.faces]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        ln = np.linalg.norm(n, axis=1)
        ln[ln == 0] = 1.0
        return n / ln[:, None]

    @property
    def areas(self) -> np.ndarray:
        p = self.vertices[self.faces]
        return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)

    def bounds(self):
        return self.vertices.min(axis=0), self.vertices.max(axis=0)

    def __repr__(self):
        return f"TriMesh(name={self.name!r}, vertices={len(self.vertices)}, faces={len(self.faces)})"

    # ----------------------------------------------------------------- transforms
    def rotated(self, axis, angle, point=(0.0, 0.0, 0.0)) -> "TriMesh":
        R = rotation_matrix(axis, angle)
        p = np.asarray(point, float)
        return TriMesh((self.vertices - p) @ R.T + p, self.faces.copy(), self.name)

    def scaled(self, s: float) -> "TriMesh":
        return TriMesh(self.vertices * float(s), self.faces.copy(), self.name)

    @staticmethod
    def concat(meshes, name: str = "") -> "TriMesh":
        vs, fs, off = [], [], 0
        for m in meshes:
            vs.append(m.vertices)
            fs.append(m.faces + off)
            off += len(m.vertices)
        if not vs:
            return TriMesh(np.zeros((0, 3)), np.zeros((0, 3), np.int64), name)
        return TriMesh(np.vstack(vs), np.vstack(fs), name).welded()

    def welded(self, tol: float | None = None) -> "TriMesh":
        """Merge vertices closer than `tol` (default 1e-9 x mesh size) and drop degenerate faces."""
        v = self.vertices
        if len(v) == 0:
            return self
        if tol is None:
            ext = float(np.max(v.max(0) - v.min(0))) or 1.0
            tol = 1e-9 * ext
        key = np.round(v / tol).astype(np.int64)
        _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
        inv = inv.reshape(-1)
        nv = v[first]
        f = inv[self.faces]
        good = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
        f = f[good]
        # drop unused vertices
        used = np.unique(f)
        remap = -np.ones(len(nv), np.int64)
        remap[used] = np.arange(len(used))
        return TriMesh(nv[used], remap[f], self.name)

    # ----------------------------------------------------------------- STL I/O (meshio)
    def to_stl(self, path, binary: bool = False) -> None:
        """Write an STL file (ASCII by default: LIGGGHTS reads that; `binary=True` for the
        little-endian binary form, float32). Facet normals from the counter-clockwise winding.
        ASCII coordinates carry 13 significant digits (%.12e): a grid built by np.linspace
        reads back on its decimal values (0.005, not 0.005000000000000001), so a point on a
        shared edge stays exactly on it."""
        v = self.vertices if binary else np.char.mod("%.12e", self.vertices).astype(np.float64)
        mesh = meshio.Mesh(v, [meshio.CellBlock("triangle", self.faces)],
                           cell_data={"facet_normals": [self.normals]})
        meshio.write(path, mesh, file_format="stl", binary=bool(binary))

    @classmethod
    def from_stl(cls, path, name: str | None = None) -> "TriMesh":
        """Read an ASCII or binary STL file; duplicate vertices are welded."""
        path = Path(path)
        if name is None:
            name = path.stem
        try:
            mesh = _read_stl(path)
        except OSError:
            raise
        except Exception as exc:        # meshio raises ReadError, ValueError, IndexError... on a bad file
            raise ValueError(f"{path}: not an ASCII or binary STL file ({exc})") from None
        tri = mesh.cells_dict.get("triangle")
        if tri is None or len(tri) == 0:
            raise ValueError(f"{path}: STL has no complete triangles")
        return cls(np.asarray(mesh.points, dtype=np.float64), tri, name).welded()


def _read_stl(path: Path):
    with warnings.catch_warnings(), np.errstate(over="ignore"):
        # meshio tests the binary form first by the header's triangle count; on an ASCII file
        # that count is text and may overflow
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            return meshio.read(path, file_format="stl")
        except ValueError:
            data = path.read_bytes()
            lines = data.splitlines()
            kept = [ln for ln in lines if ln.strip()]
            if len(kept) == len(lines) or b"\0" in data:
                raise
        # meshio's ASCII reader takes a trailing blank line for a data row: read it without
        with tempfile.TemporaryDirectory() as tmp:
            clean = Path(tmp) / "mesh.stl"
            clean.write_bytes(b"\n".join(kept) + b"\n")
            return meshio.read(clean, file_format="stl")
