"""Cost of the ParaView frames (vtk/particles_NNNNN.vtu, meshes_NNNNN.vtu, .pvd) in a mill run.

Runs `ricedem simulate` (the built-in vertical mill by default) with the frame writer's calls
timed, then prints, for a list of frame intervals, the share of the run that writing frames
would cost: (seconds per frame) / (interval x wall seconds per simulated second), and the disk
it takes per simulated second. The wall seconds per simulated second are the stepping rate
between frames inside the run (frames themselves excluded; from the second frame on, so the
Numba compilation of a first run does not count); with fewer frames, the whole run's.

    python benchmarks/bench_vtk_frames.py --fidelity warm-fast --duration 0.15 --vtk-every 0.05
    python benchmarks/bench_vtk_frames.py --out /tmp/frames --json /tmp/frames.json

The run folder goes to --out (default: a temporary folder, removed afterwards).
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_name  # noqa: E402


def measure(scene="vertical-mill", fidelity="warm-fast", duration=0.15, vtk_every=0.05, rpm=None,
            out=None, threads=None) -> dict:
    from ricedem.output import vtk as V
    from ricedem.run import simulate_scene
    from ricedem.scene import load_scene

    times = {"frame": [], "meshes": [], "in_run": [], "start_step": None, "at": []}
    orig_frame, orig_meshes = V.VtkWriter.frame, V.VtkWriter.meshes

    def frame(self, sim):
        t0 = time.perf_counter()
        times["at"].append((t0, sim.t))
        orig_frame(self, sim)
        times["frame"].append(time.perf_counter() - t0)     # includes the frame's mesh file
        # frames written inside the run loop are in summary's wall_s; the one at the start is not
        times["in_run"].append(sim.step_count != times["start_step"])

    def meshes(self, sim, name="meshes.vtu"):
        t0 = time.perf_counter()
        if name == "meshes.vtu":                            # the start, before the run loop
            times["start_step"] = sim.step_count
        orig_meshes(self, sim, name)
        times["meshes"].append(time.perf_counter() - t0)

    tmp = None
    if out is None:
        tmp = out = tempfile.mkdtemp(prefix="bench_vtk_")
    V.VtkWriter.frame, V.VtkWriter.meshes = frame, meshes
    try:
        sc = load_scene(scene, fidelity=fidelity)
        summ = simulate_scene(sc, out, duration=duration, rpm=rpm, vtk_every=vtk_every, progress=False,
                              threads=threads)
        vtk = Path(out) / "vtk"
        part = sorted(vtk.glob("particles_*.vtu"))
        mesh = sorted(vtk.glob("meshes_*.vtu"))
        size_frame = sum(p.stat().st_size for p in part + mesh) / max(len(part), 1)
    finally:
        V.VtkWriter.frame, V.VtkWriter.meshes = orig_frame, orig_meshes
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    fr = times["frame"]
    in_run = sum(t for t, inside in zip(fr, times["in_run"]) if inside)
    wall_per_sim_run = (summ["wall_s"] - in_run) / summ["simulated_s"]
    # the steady stepping rate: wall time between frames inside the run, less the frame itself,
    # from the second frame in the run on (the first interval holds the JIT compilation, if any)
    inside = [(at, dur) for at, dur, ok in zip(times["at"], fr, times["in_run"]) if ok]
    gaps = [((a1 - a0 - d0), (t1 - t0)) for ((a0, t0), d0), ((a1, t1), _) in zip(inside, inside[1:])]
    wall_per_sim = sum(g for g, _ in gaps) / sum(dt for _, dt in gaps) if gaps else wall_per_sim_run
    per_frame = statistics.mean(fr)
    return {"scene": scene, "fidelity": fidelity, "duration_s": duration, "vtk_every_s": vtk_every,
            "n_particles": summ["n_particles"], "n_spheres": summ["n_spheres"], "frames": len(fr),
            "frame_s": fr, "frame_mean_s": per_frame, "frame_max_s": max(fr),
            "frame_bytes": size_frame, "wall_s": summ["wall_s"], "simulated_s": summ["simulated_s"],
            "wall_per_simulated_s_without_frames": wall_per_sim,
            "wall_per_simulated_s_whole_run": wall_per_sim_run, "steady_intervals": len(gaps),
            "cost_share_measured": in_run / (summ["wall_s"] - in_run), "cpu": cpu_name()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", nargs="?", default="vertical-mill")
    ap.add_argument("--fidelity", default="warm-fast")
    ap.add_argument("--duration", type=float, default=0.15)
    ap.add_argument("--vtk-every", type=float, default=0.05)
    ap.add_argument("--rpm", type=float, default=None)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--out", default=None, help="run folder (default: a temporary one, removed)")
    ap.add_argument("--intervals", type=float, nargs="+", default=[0.005, 0.01, 0.02, 0.05, 0.1])
    ap.add_argument("--json", default=None, help="also write the numbers to this file")
    a = ap.parse_args(argv)
    r = measure(a.scene, a.fidelity, a.duration, a.vtk_every, a.rpm, a.out, a.threads)
    print(f"{r['scene']} --fidelity {r['fidelity']}: {r['n_particles']} grains, {r['n_spheres']} spheres; "
          f"CPU {r['cpu']}")
    print(f"{r['frames']} frames, {r['frame_mean_s']:.3f} s each (max {r['frame_max_s']:.3f} s), "
          f"{r['frame_bytes'] / 1e6:.2f} MB each")
    print(f"stepping: {r['wall_per_simulated_s_without_frames']:.1f} s wall per simulated s between frames "
          f"({r['steady_intervals']} intervals; whole run {r['wall_per_simulated_s_whole_run']:.1f}, "
          f"compilation included); frames' share of this run: {100 * r['cost_share_measured']:.2f} %")
    print(f"{'vtk_every_s':>11}  {'cost_%':>7}  {'MB_per_simulated_s':>18}")
    rows = []
    for iv in a.intervals:
        cost = r["frame_mean_s"] / (iv * r["wall_per_simulated_s_without_frames"])
        mb = r["frame_bytes"] / iv / 1e6
        rows.append({"vtk_every_s": iv, "cost_share": cost, "mb_per_simulated_s": mb})
        print(f"{iv:>11g}  {100 * cost:>7.2f}  {mb:>18.1f}")
    r["table"] = rows
    if a.json:
        Path(a.json).write_text(json.dumps(r, indent=2))


if __name__ == "__main__":
    main()
