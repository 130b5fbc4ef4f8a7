"""Small scene builders for tests and quick checks (spheres, planes, default rice/steel)."""
import numpy as np

from .scene import scene_from_dict

RICE = {"name": "rice", "density": 1550.0, "shear_modulus": 1.0e6, "poisson": 0.25}
STEEL = {"name": "steel", "density": 7800.0, "shear_modulus": 7.0e8, "poisson": 0.3}
EFF = ["hertz_mindlin", "coulomb_friction", "gravity"]


def make_scene(particles=(), walls=(), effects=EFF, dt=1e-5, e=0.68, mu=0.15, mur=0.01,
               gravity=(0, 0, -9.81), templates=(), factories=(), extra_sim=None, mats=None):
    mats = mats or [RICE, STEEL]
    names = [m["name"] for m in mats]
    inters = []
    for i, a in enumerate(names):
        for b in names[i:]:
            inters.append({"pair": [a, b], "restitution": e, "static_friction": mu,
                           "rolling_friction": mur})
    sim = {"dt": dt, "effects": list(effects), "gravity": list(gravity)}
    sim.update(extra_sim or {})
    raw = {"simulation": sim, "materials": mats, "interactions": inters,
           "particles": list(particles), "walls": list(walls), "templates": list(templates),
           "factories": list(factories)}
    return scene_from_dict(raw, name="test")


def floor(material="steel", z=0.0, name="floor"):
    return {"type": "plane", "name": name, "material": material, "point": [0, 0, z], "normal": [0, 0, 1]}


def sphere(pos, vel=(0, 0, 0), r=1.1e-3, w=(0, 0, 0), material="rice"):
    return {"material": material, "radius": r, "position": list(pos), "velocity": list(vel),
            "angular_velocity": list(w)}


def lattice_bed():
    """A small random bed of rice spheres in a box of planes (for determinism tests)."""
    rng = np.random.default_rng(3)
    parts = []
    for i in range(5):
        for j in range(5):
            for k in range(4):
                p = [i * 2.4e-3 + rng.uniform(-1e-4, 1e-4), j * 2.4e-3 + rng.uniform(-1e-4, 1e-4),
                     1.2e-3 + k * 2.3e-3]
                parts.append(sphere(p, vel=list(rng.normal(0, 0.05, 3))))
    walls = [floor(), {"type": "plane", "material": "steel", "point": [-1.2e-3, 0, 0], "normal": [1, 0, 0]},
             {"type": "plane", "material": "steel", "point": [0.0108, 0, 0], "normal": [-1, 0, 0]},
             {"type": "plane", "material": "steel", "point": [0, -1.2e-3, 0], "normal": [0, 1, 0]},
             {"type": "plane", "material": "steel", "point": [0, 0.0108, 0], "normal": [0, -1, 0]}]
    return parts, walls
