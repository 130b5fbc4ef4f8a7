"""Analytical benchmark cases, each run through the full engine (scene -> Simulation -> steps).

Chung & Ooi (2011), Granular Matter 13:643-656, tests 1-8. Materials and set-ups follow the
paper (cross-checked against the public Yade and PySPH scripts of these tests); the expected
values are closed forms, never fitted numbers:

* tests 1-2: elastic Hertz impact, d_max = (15 m* v^2 / (16 E* sqrt(R*)))^(2/5),
  F_max = 4/3 E* sqrt(R*) d_max^(3/2), t_c = 2.9432 d_max / v (Johnson 1985);
* test 3: the coefficient of restitution returned equals the requested e;
* tests 4-8: oblique impacts in the gross-sliding regime, where the rigid-body impulse result is
  exact: tangential impulse = mu x normal impulse = mu m* (1+e) v_n. These runs use
  `normal_attraction = false` (with the calibrated damping) so that the normal impulse is exactly
  m* (1+e) v_n (with attraction the friction cap |F_n| integrates to slightly more).
  A "rigid" wall is a material with E = 1e30 Pa.

Set-ups (materials E, nu, rho as published): 1 glass / limestone R = 10 mm, +/-10 m/s;
2 Al alloy / Mg alloy R = 0.1 m onto a rigid plane at 0.2 m/s; 3 Al oxide / cast iron
R = 2.5 mm at 3.9 m/s, e = 0.2 ... 1; 4 Al oxide R = 2.5 mm, 3.9 m/s at 45/60/80 deg, mu = 0.092,
e = 0.98; 5 steel / polyethylene, v_n = 5 m/s, v_t/(mu v_n) = 10 and 14, mu = 0.3, e = 1
(R = 10 mm is our choice: the gross-sliding result does not depend on it); 6 Al alloy / nylon
R = 0.1 m, v_n = 0.2 m/s, spin 10 and 20 rad/s, mu = 0.4, e = 0.5; 7 two identical Al alloy /
copper spheres R = 0.1 m at +/-0.2 m/s spinning 10 and 20 rad/s, mu = 0.4, e = 0.5; 8 a sphere
R = 0.1 m at 0.2 m/s spinning 20 rad/s onto a fixed sphere R = 0.5 m (density x 1e6), Al alloy /
nylon, mu = 0.4, e = 0.5. Only gross-sliding speeds are checked in 4-8 (where a closed form
exists); the stick-slip region depends on the tangential compliance model.
Spin changes are compared with a tolerance that includes 0.5 d_max/R: the torque arm is R - d/2
while the rigid-body formula uses R.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..contact.params import effective_E, hertz_contact_time
from ..engine import Simulation
from ..scene import scene_from_dict

RIGID = {"name": "rigid", "density": 1.0, "youngs_modulus": 1e30, "poisson": 0.25}
TC_FACTOR = 2.0 * 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)   # 2.9432


@dataclass
class Row:
    case: str
    quantity: str
    expected: float
    got: float
    tol: float            # relative (or absolute when expected == 0)

    @property
    def error(self) -> float:
        if self.expected == 0:
            return abs(self.got)
        return abs(self.got - self.expected) / abs(self.expected)

    @property
    def ok(self) -> bool:
        return bool(np.isfinite(self.got)) and self.error <= self.tol

    def as_dict(self):
        return {"case": self.case, "quantity": self.quantity, "expected": float(self.expected),
                "got": float(self.got), "error": float(self.error), "tolerance": float(self.tol),
                "pass": bool(self.ok)}


def _mat(name, E, nu, rho):
    return {"name": name, "density": rho, "youngs_modulus": E, "poisson": nu}


def _scene(mats, inters, particles, walls=(), effects=("hertz_mindlin", "coulomb_friction"),
           dt=1e-7, gravity=(0, 0, 0), attract=True, domain=None, templates=()):
    eff = list(effects)
    if any(g != 0 for g in gravity):
        eff.append("gravity")
    sim = {"dt": dt, "effects": eff, "gravity": list(gravity), "normal_attraction": attract,
           "max_overlap_fraction": 1.9}
    if domain is not None:
        sim["domain"] = domain
    inters = list(inters)
    have = {tuple(sorted(i["pair"])) for i in inters}
    for p in particles:                      # single-particle cases: add the unused self pair
        mname = p["material"]
        if (mname, mname) not in have:
            inters.append(_inter(mname, mname, 1.0))
            have.add((mname, mname))
    raw = {"simulation": sim, "materials": list(mats), "interactions": inters,
           "particles": list(particles), "walls": list(walls), "templates": list(templates)}
    return scene_from_dict(raw, name="verify")


def _inter(a, b, e, mu=0.0, mur=0.0):
    return {"pair": [a, b], "restitution": e, "static_friction": mu, "rolling_friction": mur}


def _mass(rho, R):
    return rho * 4.0 / 3.0 * math.pi * R ** 3


def _hertz(Es, Rs, ms, v):
    dmax = (15 * ms * v * v / (16 * Es * math.sqrt(Rs))) ** 0.4
    return dmax, 4.0 / 3.0 * Es * math.sqrt(Rs) * dmax ** 1.5, TC_FACTOR * dmax / v


def _track(sim, overlap_fn, nmax):
    """Step until the contact has been made and broken; return dmax, Fmax, contact time."""
    dt = sim.dt
    prev = overlap_fn(sim)
    t_on = t_off = None
    dmax = fmax = 0.0
    for _ in range(nmax):
        sim.step()
        o = overlap_fn(sim)
        if o > 0:
            dmax = max(dmax, o)
            fmax = max(fmax, float(np.linalg.norm(sim.bF[0])))
        if t_on is None and prev <= 0 < o:
            t_on = sim.t - dt + dt * (-prev) / (o - prev)
        elif t_on is not None and prev > 0 >= o:
            t_off = sim.t - dt + dt * prev / (prev - o)
            break
        prev = o
    tc = (t_off - t_on) if (t_on is not None and t_off is not None) else float("nan")
    # let the bodies separate fully
    for _ in range(5):
        sim.step()
    return dmax, fmax, tc


# ---------------------------------------------------------------------------------------- 1, 2
def test1_two_spheres():
    rows = []
    for name, E, nu, rho in (("glass", 4.8e10, 0.20, 2800.0), ("limestone", 2.0e10, 0.25, 2500.0)):
        R, v = 0.010, 10.0
        Es = effective_E(E, nu, E, nu)
        m = _mass(rho, R)
        ms, Rs = m / 2, R / 2
        dmax, fmax, tc = _hertz(Es, Rs, ms, 2 * v)
        dt = tc / 400
        gap = 3 * 2 * v * dt
        sc = _scene([_mat(name, E, nu, rho)], [_inter(name, name, 1.0)],
                    [{"material": name, "radius": R, "position": [0, 0, -R - gap / 2], "velocity": [0, 0, v]},
                     {"material": name, "radius": R, "position": [0, 0, R + gap / 2], "velocity": [0, 0, -v]}],
                    dt=dt)
        sim = Simulation(sc)
        got = _track(sim, lambda s: 2 * R - (s.bpos[1, 2] - s.bpos[0, 2]), 2000)
        c = f"C&O 1 {name} sphere-sphere +/-{v:g} m/s"
        rows += [Row(c, "max overlap (m)", dmax, got[0], 0.002),
                 Row(c, "max force (N)", fmax, got[1], 0.003),
                 Row(c, "contact time (s)", tc, got[2], 0.005),
                 Row(c, "rebound speed / v", 1.0, -sim.bvel[0, 2] / v, 1e-3)]
    return rows


def test2_sphere_wall():
    rows = []
    for name, E, nu, rho in (("Al alloy", 7.0e10, 0.33, 2700.0), ("Mg alloy", 4.0e10, 0.35, 1800.0)):
        R, v = 0.10, 0.2
        Es = effective_E(E, nu, 1e30, 0.25)
        m = _mass(rho, R)
        dmax, fmax, tc = _hertz(Es, R, m, v)
        dt = tc / 400
        sc = _scene([_mat("s", E, nu, rho), RIGID], [_inter("s", "rigid", 1.0)],
                    [{"material": "s", "radius": R, "position": [0, 0, R + 3 * v * dt], "velocity": [0, 0, -v]}],
                    walls=[{"type": "plane", "material": "rigid", "point": [0, 0, 0], "normal": [0, 0, 1]}],
                    dt=dt)
        sim = Simulation(sc)
        got = _track(sim, lambda s: R - s.bpos[0, 2], 2000)
        c = f"C&O 2 {name} sphere-wall {v:g} m/s"
        rows += [Row(c, "max overlap (m)", dmax, got[0], 0.002),
                 Row(c, "max force (N)", fmax, got[1], 0.003),
                 Row(c, "contact time (s)", tc, got[2], 0.005)]
    return rows


# ---------------------------------------------------------------------------------------- 3
def _arm_tol(Es, Rs, ms, v, R):
    """Tolerance on spin changes: the torque arm is R - d/2, the rigid-body formula uses R."""
    dmax = (15 * ms * v * v / (16 * Es * math.sqrt(Rs))) ** 0.4
    return 2e-3 + 0.5 * dmax / R


def _wall_impact(E, nu, rho, R, v, e, attract, vt=0.0, w=0.0, mu=0.0, steps_per_contact=300):
    Es = effective_E(E, nu, 1e30, 0.25)
    tc = hertz_contact_time(Es, R, _mass(rho, R), v)
    dt = tc / steps_per_contact
    sc = _scene([_mat("s", E, nu, rho), RIGID], [_inter("s", "rigid", e, mu)],
                [{"material": "s", "radius": R, "position": [0, 0, R + 3 * v * dt],
                  "velocity": [vt, 0, -v], "angular_velocity": [0, w, 0]}],
                walls=[{"type": "plane", "material": "rigid", "point": [0, 0, 0], "normal": [0, 0, 1]}],
                dt=dt, attract=attract)
    sim = Simulation(sc)
    n = int(3 * tc / dt) + 20
    for _ in range(n):
        sim.step()
    return sim


def test3_restitution():
    rows = []
    for name, E, nu, rho in (("Al oxide", 3.8e11, 0.23, 4000.0), ("cast iron", 1.0e11, 0.25, 7000.0)):
        for e in (0.2, 0.4, 0.6, 0.8, 1.0):
            for attract in (True, False):
                sim = _wall_impact(E, nu, rho, 0.0025, 3.9, e, attract, steps_per_contact=1000)
                lab = "with attraction" if attract else "no attraction"
                rows.append(Row(f"C&O 3 {name} e={e:g} ({lab})", "restitution", e,
                                sim.bvel[0, 2] / 3.9, 2e-3))
    return rows


# ---------------------------------------------------------------------------------------- 4-6
def _gross_sliding_wall(m, I, R, e, mu, vn, vt_c_sign):
    """Post-impact changes for a sphere sliding on a rigid wall throughout the contact."""
    Jn = m * (1 + e) * vn
    Jt = mu * Jn
    return -vt_c_sign * Jt / m, vt_c_sign * Jt * R / I     # dv_t, d(omega_y) sign for +x slip


def test4_oblique_angles():
    rows = []
    E, nu, rho, R, mu, e, V = 3.8e11, 0.23, 4000.0, 0.0025, 0.092, 0.98, 3.9
    m = _mass(rho, R)
    I = 0.4 * m * R * R
    for ang in (45.0, 60.0, 80.0):
        vn, vt = V * math.cos(math.radians(ang)), V * math.sin(math.radians(ang))
        assert vt > 3.5 * mu * (1 + e) * vn
        sim = _wall_impact(E, nu, rho, R, vn, e, False, vt=vt, mu=mu)
        dv, dw = _gross_sliding_wall(m, I, R, e, mu, vn, 1.0)
        c = f"C&O 4 Al oxide {ang:g} deg"
        rows += [Row(c, "tangential restitution v_t'/v_t", (vt + dv) / vt, sim.bvel[0, 0] / vt, 2e-3),
                 Row(c, "omega' (rad/s)", dw, sim.bomega[0, 1],
                     _arm_tol(effective_E(E, nu, 1e30, .25), R, m, vn, R))]
    return rows


def test5_tangential_speeds():
    rows = []
    mu, e, vn, R = 0.3, 1.0, 5.0, 0.01
    for name, E, nu, rho in (("steel", 2.08e11, 0.30, 7850.0), ("polyethylene", 1.0e9, 0.40, 1400.0)):
        m = _mass(rho, R)
        I = 0.4 * m * R * R
        for ratio in (10.0, 14.0):
            vt = ratio * mu * vn
            sim = _wall_impact(E, nu, rho, R, vn, e, False, vt=vt, mu=mu)
            dv, dw = _gross_sliding_wall(m, I, R, e, mu, vn, 1.0)
            c = f"C&O 5 {name} v_t/(mu v_n)={ratio:g}"
            rows += [Row(c, "recoil v_t'/(mu v_n')", (vt + dv) / (mu * vn * e),
                         sim.bvel[0, 0] / (mu * sim.bvel[0, 2]), 2e-3),
                     Row(c, "omega' R/(mu v_n)", dw * R / (mu * vn), sim.bomega[0, 1] * R / (mu * vn),
                         _arm_tol(effective_E(E, nu, 1e30, .25), R, m, vn, R))]
    return rows


def test6_spin_wall():
    rows = []
    mu, e, vn, R = 0.4, 0.5, 0.2, 0.1
    for name, E, nu, rho in (("Al alloy", 7.0e10, 0.33, 2700.0), ("nylon", 2.5e9, 0.40, 1000.0)):
        m = _mass(rho, R)
        I = 0.4 * m * R * R
        for w in (10.0, 20.0):
            # spin +y: the contact point (r = -R z) moves at -wR x; gross sliding when wR > 3.5 mu (1+e) v_n
            sim = _wall_impact(E, nu, rho, R, vn, e, False, w=w, mu=mu)
            dv, dw = _gross_sliding_wall(m, I, R, e, mu, vn, -1.0)
            c = f"C&O 6 {name} omega={w:g} rad/s"
            rows += [Row(c, "v_t' (m/s)", dv, sim.bvel[0, 0], 2e-3),
                     Row(c, "omega' (rad/s)", w + dw, sim.bomega[0, 1],
                         _arm_tol(effective_E(E, nu, 1e30, .25), R, m, vn, R))]
    return rows


# ---------------------------------------------------------------------------------------- 7, 8
def _two_sphere(mat, R1, R2, rho1, rho2, v, w, e, mu, steps_per_contact=300):
    E, nu = mat
    m1, m2 = _mass(rho1, R1), _mass(rho2, R2)
    Es = effective_E(E, nu, E, nu)
    ms = m1 * m2 / (m1 + m2)
    Rs = R1 * R2 / (R1 + R2)
    tc = hertz_contact_time(Es, Rs, ms, v)
    dt = tc / steps_per_contact
    gap = 3 * v * dt
    mats = [_mat("a", E, nu, rho1), _mat("b", E, nu, rho2)]
    inters = [_inter("a", "a", e, mu), _inter("a", "b", e, mu), _inter("b", "b", e, mu)]
    parts = [{"material": "a", "radius": R1, "position": [0, 0, -R1 - gap / 2], "velocity": [0, 0, v / 2 if rho2 < 1e5 else v],
              "angular_velocity": [0, w, 0]},
             {"material": "b", "radius": R2, "position": [0, 0, R2 + gap / 2], "velocity": [0, 0, -v / 2 if rho2 < 1e5 else 0.0],
              "angular_velocity": [0, w if rho2 < 1e5 else 0.0, 0]}]
    sim = Simulation(_scene(mats, inters, parts, dt=dt, attract=False))
    for _ in range(int(3 * tc / dt) + 20):
        sim.step()
    return sim, m1, m2, ms


def test7_two_spheres_spin():
    rows = []
    mu, e, v, R = 0.4, 0.5, 0.4, 0.1
    for name, E, nu, rho in (("Al alloy", 7.0e10, 0.33, 2700.0), ("copper", 1.2e11, 0.35, 8900.0)):
        for w in (10.0, 20.0):
            sim, m1, m2, ms = _two_sphere((E, nu), R, R, rho, rho, v, w, e, mu)
            I = 0.4 * m1 * R * R
            # both spin +y: the contact point of sphere 1 (its top) moves +wR x, that of sphere 2
            # (its bottom) -wR x: relative slip 2 w R, gross sliding when 2wR > 3.5 mu (1+e) v
            Jt = mu * ms * (1 + e) * v
            c = f"C&O 7 {name} omega=+/-{w:g} rad/s"
            rows += [Row(c, "v_t' sphere 1 (m/s)", -Jt / m1, sim.bvel[0, 0], 2e-3),
                     Row(c, "omega' sphere 1 (rad/s)", w - Jt * R / I, sim.bomega[0, 1],
                         _arm_tol(effective_E(E, nu, E, nu), R / 2, ms, v, R))]
    return rows


def test8_different_sizes():
    rows = []
    mu, e, v = 0.4, 0.5, 0.2
    R1, R2 = 0.1, 0.5
    for name, E, nu, rho in (("Al alloy", 7.0e10, 0.33, 2700.0), ("nylon", 2.5e9, 0.40, 1000.0)):
        w = 20.0
        sim, m1, m2, ms = _two_sphere((E, nu), R1, R2, rho, rho * 1e6, v, w, e, mu)
        I = 0.4 * m1 * R1 * R1
        Jn = ms * (1 + e) * v
        Jt = mu * Jn
        c = f"C&O 8 {name} R=0.1 on R=0.5, omega={w:g}"
        rows += [Row(c, "v_t' small sphere (m/s)", -Jt / m1, sim.bvel[0, 0], 2e-3),
                 Row(c, "omega' small sphere (rad/s)", w - Jt * R1 / I, sim.bomega[0, 1],
                     _arm_tol(effective_E(E, nu, E, nu), R1 * R2 / (R1 + R2), ms, v, R1))]
    return rows


# ---------------------------------------------------------------------------------------- extra
def energy_bounces():
    """Elastic sphere bouncing on a plane under gravity: the apex height must not drift."""
    E, nu, rho, R, h0 = 1e6, 0.3, 1000.0, 0.005, 0.005
    Es = effective_E(E, nu, 1e30, 0.25)
    v = math.sqrt(2 * 9.81 * h0)
    tc = hertz_contact_time(Es, R, _mass(rho, R), v)
    dt = tc / 50
    sc = _scene([_mat("s", E, nu, rho), RIGID], [_inter("s", "rigid", 1.0)],
                [{"material": "s", "radius": R, "position": [0, 0, R + h0], "velocity": [0, 0, 0]}],
                walls=[{"type": "plane", "material": "rigid", "point": [0, 0, 0], "normal": [0, 0, 1]}],
                dt=dt, gravity=(0, 0, -9.81), effects=("hertz",))
    sim = Simulation(sc)
    period = 2 * v / 9.81
    nb = 20
    n = int(nb * period / dt)
    zmax_last = 0.0
    prev_vz = 0.0
    apex = []
    for k in range(n):
        sim.step()
        vz = sim.bvel[0, 2]
        if prev_vz > 0 >= vz:
            apex.append(sim.bpos[0, 2])
        prev_vz = vz
    zmax_last = apex[-1] if apex else float("nan")
    m = _mass(rho, R)
    e_tot = 0.5 * m * float(sim.bvel[0] @ sim.bvel[0]) + m * 9.81 * (sim.bpos[0, 2] - R)
    return [Row(f"energy: {len(apex)} elastic bounces (dt = t_c/50)", "apex height (m)", R + h0, zmax_last, 2e-3),
            Row(f"energy: {len(apex)} elastic bounces (dt = t_c/50)", "total energy (J)", m * 9.81 * h0,
                e_tot, 5e-3)]


def free_clump():
    """Torque-free asymmetric clump: L is conserved, and omega(t) follows Euler's equations."""
    from scipy.integrate import solve_ivp
    from scipy.spatial.transform import Rotation
    spheres = [[0, 0, 0, 0.002], [0.003, 0, 0, 0.0015], [0, 0.0025, 0.001, 0.001], [-0.001, -0.001, 0.002, 0.0012]]
    w0 = [3.0, 40.0, 5.0]
    dt = 1e-5
    tend = 0.3
    sc = _scene([_mat("s", 1e7, 0.3, 1000.0)], [_inter("s", "s", 0.5)],
                [{"material": "s", "template": "c", "position": [0, 0, 0], "velocity": [0, 0, 0],
                  "angular_velocity": w0}],
                templates=[{"name": "c", "type": "spheres", "spheres": spheres}], dt=dt, effects=("hertz",))
    sim = Simulation(sc)
    L0 = sim.bL[0].copy()
    I = sim.binert[0].copy()
    q0 = sim.bquat[0].copy()
    R0 = Rotation.from_quat([q0[1], q0[2], q0[3], q0[0]])
    wb0 = R0.inv().apply(w0)
    n = int(round(tend / dt))
    sim.step(n)

    def euler(t, y):
        w = y[:3]
        q = y[3:]
        dw = [((I[1] - I[2]) * w[1] * w[2]) / I[0], ((I[2] - I[0]) * w[2] * w[0]) / I[1],
              ((I[0] - I[1]) * w[0] * w[1]) / I[2]]
        qw, qx, qy, qz = q
        wx, wy, wz = w
        dq = 0.5 * np.array([-qx * wx - qy * wy - qz * wz, qw * wx + qy * wz - qz * wy,
                             qw * wy - qx * wz + qz * wx, qw * wz + qx * wy - qy * wx])
        return np.concatenate([dw, dq])
    sol = solve_ivp(euler, [0, n * dt], np.concatenate([wb0, q0]), rtol=1e-11, atol=1e-12)
    wb, qe = sol.y[:3, -1], sol.y[3:, -1]
    w_ref = Rotation.from_quat([qe[1], qe[2], qe[3], qe[0]]).apply(wb)
    ke0 = 0.5 * float(np.dot(wb0 * I, wb0))
    w_now = sim.bomega[0]
    ke = 0.5 * float(w_now @ sim.bL[0])
    err_w = float(np.linalg.norm(w_now - w_ref) / np.linalg.norm(w_ref))
    c = f"free asymmetric clump, {n} steps"
    return [Row(c, "|L| (kg m^2/s)", float(np.linalg.norm(L0)), float(np.linalg.norm(sim.bL[0])), 1e-12),
            Row(c, "rotational energy (J)", ke0, ke, 1e-4),
            Row(c, "|omega - omega_Euler|/|omega|", 0.0, err_w, 2e-3)]


def rolling_stop():
    """Sphere rolling on a plane under EDEM type A rolling friction: s = 7 v0^2 / (10 mu_r g)."""
    rows = []
    E, nu, rho, R, v0, mur, g = 1e7, 0.25, 1000.0, 0.01, 0.3, 0.05, 9.81
    m = _mass(rho, R)
    Es = effective_E(E, nu, 1e30, 0.25)
    d_static = (m * g / (4.0 / 3.0 * Es * math.sqrt(R))) ** (2.0 / 3.0)
    dt = 5e-5
    sc = _scene([_mat("s", E, nu, rho), RIGID], [_inter("s", "rigid", 0.5, 0.5, mur)],
                [{"material": "s", "radius": R, "position": [0, 0, R - d_static], "velocity": [v0, 0, 0],
                  "angular_velocity": [0, v0 / (R - d_static / 2), 0]}],
                walls=[{"type": "plane", "material": "rigid", "point": [0, 0, 0], "normal": [0, 0, 1]}],
                dt=dt, gravity=(0, 0, -g), effects=("hertz_mindlin", "coulomb_friction", "rolling_friction"),
                domain={"min": [-1, -1, -1], "max": [2, 1, 1]})
    sim = Simulation(sc)
    t_stop = v0 / (5.0 / 7.0 * mur * g)
    n = int(1.3 * t_stop / dt)
    x_stop = None
    for k in range(n):
        sim.step()
        if sim.bvel[0, 0] <= 0.0:
            x_stop = sim.bpos[0, 0]
            break
    if x_stop is None:
        x_stop = float("nan")
    s_ref = 7 * v0 * v0 / (10 * mur * g)
    rows.append(Row("rolling friction (EDEM A) stopping distance", "distance (m)", s_ref, x_stop, 0.01))
    return rows


# ---------------------------------------------------------------------------------------- multi-sphere
def linear_parallel_restitution(e: float, n: int) -> float:
    """Restitution of n identical spring-dashpot contacts in parallel, each damped for the whole
    mass (the usual multi-sphere convention): the damping ratio zeta of one contact (from
    e = exp(-pi zeta / sqrt(1 - zeta^2))) becomes sqrt(n) zeta. Linear-spring estimate."""
    le = -math.log(e)
    zeta = le / math.sqrt(math.pi ** 2 + le ** 2)
    z = math.sqrt(n) * zeta
    return math.exp(-math.pi * z / math.sqrt(1.0 - z * z))


def dumbbell_drop(shared: bool, n_spheres: int = 2, v: float = 0.2, e: float = 0.68):
    """Rebound speed / impact speed of a rice grain of `n_spheres` spheres (R = 1.1 mm, 2 mm
    apart along x) dropped flat, without gravity, on a steel plane: the seed's rice (G = 1 MPa,
    nu = 0.25, 1550 kg/m3) and mill steel (G = 0.7 GPa, nu = 0.3), e = 0.68."""
    R = 1.1e-3
    xs = [(k - (n_spheres - 1) / 2) * 4e-3 / max(n_spheres - 1, 1) for k in range(n_spheres)]
    rice = _mat("rice", 2 * 1.0e6 * 1.25, 0.25, 1550.0)
    steel = _mat("steel", 2 * 7.0e8 * 1.3, 0.3, 7800.0)
    m = 1550.0 * n_spheres * 4 / 3 * math.pi * R ** 3
    Es = effective_E(rice["youngs_modulus"], 0.25, steel["youngs_modulus"], 0.3)
    tc = hertz_contact_time(Es, R, m / n_spheres, v)
    dt = tc / 400
    eff = ["hertz_mindlin", "coulomb_friction"] + (["shared_damping"] if shared else [])
    sc = _scene([rice, steel], [_inter("rice", "steel", e, 0.1), _inter("rice", "rice", e)],
                [{"material": "rice", "template": "g", "position": [0, 0, R + 3 * v * dt],
                  "velocity": [0, 0, -v]}],
                walls=[{"type": "plane", "material": "steel", "point": [0, 0, 0], "normal": [0, 0, 1]}],
                templates=[{"name": "g", "type": "spheres", "spheres": [[x, 0, 0, R] for x in xs]}],
                dt=dt, effects=eff)
    sim = Simulation(sc)
    sim.step(int(3 * tc / dt) + 20)
    return float(sim.bvel[0, 2] / v), sim


def dumbbell_pair(shared: bool, v: float = 0.2, e: float = 0.68):
    """Relative rebound / impact speed of two flat two-sphere rice grains (as in
    `dumbbell_drop`) that meet side by side at +-v/2, without gravity: two sphere pairs touch."""
    R = 1.1e-3
    rice = _mat("rice", 2 * 1.0e6 * 1.25, 0.25, 1550.0)
    m = 1550.0 * 2 * 4 / 3 * math.pi * R ** 3
    Es = effective_E(rice["youngs_modulus"], 0.25, rice["youngs_modulus"], 0.25)
    tc = hertz_contact_time(Es, R / 2, m / 4, v)
    dt = tc / 400
    gap = R + 1.5 * v * dt
    eff = ["hertz_mindlin", "coulomb_friction"] + (["shared_damping"] if shared else [])
    tpl = [{"name": "g", "type": "spheres", "spheres": [[-2e-3, 0, 0, R], [2e-3, 0, 0, R]]}]
    parts = [{"material": "rice", "template": "g", "position": [0, -gap, 0], "velocity": [0, v / 2, 0]},
             {"material": "rice", "template": "g", "position": [0, gap, 0], "velocity": [0, -v / 2, 0]}]
    sc = _scene([rice], [_inter("rice", "rice", e, 0.15)], parts, templates=tpl, dt=dt, effects=eff)
    sim = Simulation(sc)
    sim.step(int(3 * tc / dt) + 20)
    return float((sim.bvel[1, 1] - sim.bvel[0, 1]) / v), sim


def multisphere_damping():
    """A flat two-sphere grain on a plane: per-contact dashpots give the parallel-contact value
    (linear estimate), "shared_damping" gives back the requested e; one sphere is the control.
    The same for two such grains meeting side by side (two sphere pairs). Tolerances: 1 % for
    Hertz's nonlinear spring against the linear estimate; 0.2 % for e, the share being counted
    from the previous step on a contact's first step (kernels/share.py)."""
    e = 0.68
    one, _ = dumbbell_drop(False, n_spheres=1, e=e)
    two, _ = dumbbell_drop(False, n_spheres=2, e=e)
    shared, _ = dumbbell_drop(True, n_spheres=2, e=e)
    ptwo, _ = dumbbell_pair(False, e=e)
    pshared, _ = dumbbell_pair(True, e=e)
    c = "rice grain of 2 spheres dropped flat on steel at 0.2 m/s, e = 0.68"
    c2 = "two rice grains of 2 spheres meeting side by side at 0.2 m/s, e = 0.68"
    return [Row("one rice sphere on steel at 0.2 m/s, e = 0.68", "restitution", e, one, 1e-2),
            Row(c + ", dashpot per contact", "restitution (linear estimate of 2 contacts in parallel)",
                linear_parallel_restitution(e, 2), two, 1e-2),
            Row(c + ", shared_damping", "restitution", e, shared, 2e-3),
            Row(c2 + ", dashpot per contact", "restitution (linear estimate of 2 contacts in parallel)",
                linear_parallel_restitution(e, 2), ptwo, 1e-2),
            Row(c2 + ", shared_damping", "restitution", e, pshared, 2e-3)]


CASES = {
    "chung_ooi_1": test1_two_spheres,
    "chung_ooi_2": test2_sphere_wall,
    "chung_ooi_3": test3_restitution,
    "chung_ooi_4": test4_oblique_angles,
    "chung_ooi_5": test5_tangential_speeds,
    "chung_ooi_6": test6_spin_wall,
    "chung_ooi_7": test7_two_spheres_spin,
    "chung_ooi_8": test8_different_sizes,
    "energy_bounces": energy_bounces,
    "free_clump": free_clump,
    "rolling_stop": rolling_stop,
    "multisphere_damping": multisphere_damping,
}


def run_all(names=None):
    rows = []
    for k, fn in CASES.items():
        if names and k not in names:
            continue
        rows += fn()
    return rows
