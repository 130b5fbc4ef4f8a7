"""Wall geometry: triangle meshes (STL in and out) and small helpers.

A `TriMesh` holds welded vertices (shared between faces), so the contact code can tell a
shared edge or vertex from two different ones (needed to avoid double-counting contacts).
"""
from __future__ import annotations

import math
import struct
from pathlib import Path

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
    def translated(self, v) -> "TriMesh":
        return TriMesh(self.vertices + np.asarray(v, float), self.faces.copy(), self.name)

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

    # ----------------------------------------------------------------- STL I/O
    def to_stl(self, path, binary: bool = False) -> None:
        path = Path(path)
        n = self.normals
        p = self.vertices[self.faces]
        if binary:
            with open(path, "wb") as fh:
                fh.write(b"ricedem".ljust(80, b" "))
                fh.write(struct.pack("<I", len(self.faces)))
                rec = np.zeros(len(self.faces), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
                rec["n"] = n
                rec["v"] = p
                fh.write(rec.tobytes())
            return
        name = self.name or "mesh"
        lines = [f"solid {name}"]
        for k in range(len(self.faces)):
            lines.append(" facet normal %.9e %.9e %.9e" % tuple(n[k]))
            lines.append("  outer loop")
            for q in range(3):
                lines.append("   vertex %.12e %.12e %.12e" % tuple(p[k, q]))
            lines.append("  endloop")
            lines.append(" endfacet")
        lines.append(f"endsolid {name}")
        path.write_text("\n".join(lines) + "\n")

    @classmethod
    def from_stl(cls, path, name: str | None = None) -> "TriMesh":
        path = Path(path)
        data = path.read_bytes()
        if name is None:
            name = path.stem
        tris = None
        if len(data) >= 84:
            n = struct.unpack("<I", data[80:84])[0]
            if 84 + 50 * n == len(data):
                rec = np.frombuffer(data, dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")],
                                    count=n, offset=84)
                tris = rec["v"].astype(np.float64)
        if tris is None:
            try:
                text = data.decode("ascii", errors="strict")
            except UnicodeDecodeError as exc:
                raise ValueError(f"{path}: not an ASCII or binary STL file") from exc
            vals = []
            for line in text.splitlines():
                s = line.strip()
                if s.startswith("vertex"):
                    parts = s.split()
                    if len(parts) != 4:
                        raise ValueError(f"{path}: bad vertex line {s!r}")
                    vals.append([float(parts[1]), float(parts[2]), float(parts[3])])
            if len(vals) % 3 != 0 or not vals:
                raise ValueError(f"{path}: STL has no complete triangles")
            tris = np.asarray(vals, dtype=np.float64).reshape(-1, 3, 3)
        v = tris.reshape(-1, 3)
        f = np.arange(len(v), dtype=np.int64).reshape(-1, 3)
        return cls(v, f, name).welded()
