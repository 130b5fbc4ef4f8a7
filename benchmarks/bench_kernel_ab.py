"""One step kernel of the mill in two (or more) source trees: its compile time and its cost per
call, measured in alternating processes from the same state, and whether the trees' kernels
give the same numbers; or, with one tree and several thread counts, how each kernel alone
scales with the threads.

    python benchmarks/bench_kernel_ab.py --trees /tmp/base . [--kernels first_half sphere_forces]
        [--threads 2] [--repeat 2] [--calls 50] [--flush] [--json out.json]
    python benchmarks/bench_kernel_ab.py --trees . --kernels all --threads 1 2 --repeat 1

A tree is a checkout of this repository (`git worktree add /tmp/base <commit>` makes one).
Each (repeat, tree) runs a child process with that tree first on PYTHONPATH and its own
NUMBA_CACHE_DIR (filled by the first child of the tree). The child builds the `warm-fast`
`vertical-mill` from its shipped state, runs --spinup steps, and records the arguments of one
call of each step kernel (`kernels.call`: first_half, pair_forces, sphere_forces, second_half);
every child then calls the kernels on the arguments the first tree's first child recorded
(where a kernel's argument count differs, on its own), so the trees see the same inputs.
For each kernel asked for it then compiles a fresh, uncached copy of the kernel
(`numba.njit(**targetoptions, cache=False)` of its Python function): the first call's time
is the compile time of that kernel alone (the functions it calls or inlines included; Numba's
start-up is paid before). It times --calls calls of the compiled copy, seven times (median
and spread, ms per call), on copies of the recorded arguments, and writes the arrays after one
call from those inputs, which the parent compares between trees (bitwise, or the largest
difference relative to the array's largest value).

Besides the step kernels, the rule's (touch.cube_pass, touch.pair_pass) and the rebuild's
largest (neighbors.scan_pairs, wall_candidates, transfer_pairs, bin_triangles) can be asked
for; the child steps until each was called once (at most 80 steps). With several --threads
the child times each kernel at each count in turn (seven rounds), in the one thread pool, and
the table gives each count's time against the first's (the kernel alone, on inputs it has just
read: compare with its scaling inside a step, `bench_mill_step.py`). --flush writes a 64 MB
array from the main thread before every timed call (not timed): the shared L3 and that core's
L2 are then cold for the kernel's data, the other core's L2 not.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import cpu_name  # noqa: E402

STEP_KERNELS = ("first_half", "pair_forces", "sphere_forces", "second_half")     # through kernels.call
MODULE_KERNELS = {"cube_pass": "touch", "pair_pass": "touch", "scan_pairs": "neighbors",
                  "wall_candidates": "neighbors", "transfer_pairs": "neighbors", "bin_triangles": "neighbors"}
KERNELS = STEP_KERNELS + tuple(MODULE_KERNELS)


def save_inputs(path, seen):
    """The recorded arguments of each kernel, for the other trees' children."""
    out = {}
    for name, (_k, args) in seen.items():
        for i, a in enumerate(args):
            if isinstance(a, np.ndarray):
                tag = "a"
            elif isinstance(a, (bool, np.bool_)):
                tag = "bool"
            elif isinstance(a, (int, np.integer)):
                tag = "int"
            else:
                tag = "float"
            out[f"{name}|{i}|{tag}"] = np.asarray(a)
    np.savez(path, **out)


def load_inputs(path):
    """{kernel name: argument list} as save_inputs wrote them (Python scalars back as such, so
    that the literal flags dispatch as they do in the engine)."""
    f = np.load(path)
    got: dict = {}
    for key in f.files:
        name, i, tag = key.split("|")
        v = f[key]
        v = {"a": lambda x: x, "bool": lambda x: bool(x), "int": lambda x: int(x),
             "float": lambda x: float(x)}[tag](v)
        got.setdefault(name, {})[int(i)] = v
    return {n: [d[i] for i in range(len(d))] for n, d in got.items()}


def _copy(args):
    return [a.copy() if isinstance(a, np.ndarray) else a for a in args]


def record_calls(sim, kernels):
    """{name: (dispatcher, copied arguments)} of one call of each kernel asked for: the step
    kernels through kernels.call, the others through their module's attribute."""
    import importlib

    from ricedem.engine import kernels as K
    seen = {}
    plain = K.call

    def record(kernel, nflags, *args):
        name = kernel.py_func.__name__
        if name not in seen:
            seen[name] = (kernel, _copy(args))
        return plain(kernel, nflags, *args)

    def recorder(name, fn):
        def wrapped(*args):
            if name not in seen:
                seen[name] = (fn, _copy(args))
            return fn(*args)
        return wrapped

    wrapped = []
    for name in kernels:
        if name in MODULE_KERNELS:
            mod = importlib.import_module(f"ricedem.engine.{MODULE_KERNELS[name]}")
            wrapped.append((mod, name, getattr(mod, name)))
            setattr(mod, name, recorder(name, getattr(mod, name)))
    K.call = record
    try:
        for _ in range(80):
            sim.step(1)
            if all(n in seen for n in kernels):
                break
    finally:
        K.call = plain
        for mod, name, fn in wrapped:
            setattr(mod, name, fn)
    missing = [n for n in kernels if n not in seen]
    if missing:
        raise RuntimeError(f"bench_kernel_ab: not called in 80 steps: {', '.join(missing)}")
    return seen


def time_calls(entry, work, threads, calls, flush):
    """{thread count: [ms per call] x 7}, the counts taken in turn in each round."""
    import numba
    sink = np.zeros(8 << 20) if flush else None         # 64 MB
    per = {t: [] for t in threads}
    for _ in range(7):
        for t in threads:
            numba.set_num_threads(t)
            spent = 0.0
            for _ in range(calls):
                if flush:
                    sink += 1.0
                t0 = time.perf_counter()
                entry(*work)
                spent += time.perf_counter() - t0
            per[t].append(spent / calls * 1e3)
    return per


def child(kernels, threads, spinup, calls, out_npz, inputs, flush=False):
    import numba

    from ricedem import Simulation
    from ricedem.scene import load_scene

    sim = Simulation(load_scene("vertical-mill", fidelity="warm-fast"), threads=max(threads))
    sim.step(spinup)
    seen = record_calls(sim, kernels)
    numba.set_num_threads(max(threads))
    given = {}
    if inputs and Path(inputs).exists():
        given = load_inputs(inputs)
    elif inputs:                         # the first child: its inputs are the ones all use
        save_inputs(inputs, seen)
        given = {n: a for n, (_k, a) in seen.items()}
    rows, arrays = {}, {}
    for name in kernels:
        kernel, args = seen[name]
        shared = name in given and len(given[name]) == len(args)
        if shared:                       # the first tree's state, where the signatures agree
            args = given[name]
        fresh = numba.njit(**dict(kernel.targetoptions, cache=False))(kernel.py_func)
        work = _copy(args)
        numba.set_num_threads(max(threads))
        t0 = time.perf_counter()
        fresh(*work)
        compile_s = time.perf_counter() - t0
        for i, a in enumerate(work):
            if isinstance(a, np.ndarray) and a.size:
                arrays[f"{name}.{i}"] = a.copy()      # after the one call, not after the timed ones
        entry = next(iter(fresh.overloads.values())).entry_point
        per = time_calls(entry, work, threads, calls, flush)
        rows[name] = {"compile_s": compile_s, "shared_inputs": shared,
                      "by_threads": {str(t): {"ms_per_call": float(np.median(v)), "ms_min": float(min(v)),
                                              "ms_max": float(max(v))} for t, v in per.items()}}
    np.savez(out_npz, **arrays)
    return rows


def compare(a_npz, b_npz):
    """'bitwise' when every array is the same, else the largest relative difference."""
    a, b = np.load(a_npz), np.load(b_npz)
    worst = 0.0
    for k in a.files:
        if k not in b.files or a[k].shape != b[k].shape:
            return "different arrays"
        if not np.array_equal(a[k], b[k]):
            scale = float(np.max(np.abs(a[k]))) or 1.0
            worst = max(worst, float(np.max(np.abs(a[k].astype(float) - b[k].astype(float)))) / scale)
    return "bitwise" if worst == 0.0 else f"{worst:.1e} of the largest"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trees", nargs="+", required=True, help="source trees (checkouts) to compare")
    ap.add_argument("--kernels", nargs="+", default=["first_half", "sphere_forces"], choices=KERNELS + ("all",))
    ap.add_argument("--threads", type=int, nargs="+", default=[2])
    ap.add_argument("--flush", action="store_true", help="a 64 MB write (main thread) before every timed call")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--spinup", type=int, default=200)
    ap.add_argument("--calls", type=int, default=50)
    ap.add_argument("--json", default=None)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--inputs", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if "all" in a.kernels:
        a.kernels = list(KERNELS)
    if a.child:
        print(json.dumps(child(a.kernels, a.threads, a.spinup, a.calls, a.child, a.inputs, a.flush)))
        return 0
    trees = [str(Path(t).resolve()) for t in a.trees]
    for t in trees:
        if not (Path(t) / "ricedem" / "__init__.py").exists():
            sys.exit(f"bench_kernel_ab: {t} holds no ricedem package (a checkout of this repository?)")
    tmp = Path(tempfile.mkdtemp(prefix="kernel-ab-"))
    results = []
    for rep in range(a.repeat):
        for k, tree in enumerate(trees):
            npz = tmp / f"out{k}_{rep}.npz"
            env = dict(os.environ, PYTHONPATH=tree, NUMBA_CACHE_DIR=str(tmp / f"cache{k}"))
            cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(npz),
                   "--threads", *map(str, a.threads), "--spinup", str(a.spinup), "--calls", str(a.calls),
                   "--kernels", *a.kernels, "--trees", tree, "--inputs", str(tmp / "inputs.npz")]
            if a.flush:
                cmd.append("--flush")
            p = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True)
            if p.returncode != 0:
                sys.exit(f"bench_kernel_ab: the child for {tree} failed:\n{p.stderr[-2000:]}")
            results.append({"repeat": rep, "tree": tree, "kernels": json.loads(p.stdout.strip().splitlines()[-1])})
    same = {}
    for k in range(1, len(trees)):
        shared = all(r["kernels"][n]["shared_inputs"] for r in results if r["tree"] == trees[k] for n in a.kernels)
        same[trees[k]] = compare(tmp / "out0_0.npz", tmp / f"out{k}_0.npz") + (
            "" if shared else " (from its own state: the kernels' arguments differ)")
    cache = "a 64 MB write before each call" if a.flush else "calls back to back"
    print(f"mill warm-fast kernels, thread counts {' '.join(map(str, a.threads))} in turn, {a.calls} calls x 7 "
          f"per figure, {cache}; CPU {cpu_name()}")
    first = str(a.threads[0])
    print(f"{'kernel':16s} {'tree':32s} {'repeat':>6s} {'compile s':>10s} {'threads':>7s} {'ms/call':>9s} "
          f"{'min-max':>15s} {'x ' + first + 'T':>6s}")
    for name in a.kernels:
        for r in results:
            v = r["kernels"][name]
            base = v["by_threads"][first]["ms_per_call"]
            for t in a.threads:
                w = v["by_threads"][str(t)]
                print(f"{name:16s} {r['tree'][-32:]:32s} {r['repeat']:6d} {v['compile_s']:10.2f} {t:7d} "
                      f"{w['ms_per_call']:9.3f} {w['ms_min']:7.3f}-{w['ms_max']:.3f} {base / w['ms_per_call']:6.2f}")
    for t, verdict in same.items():
        print(f"outputs of {t} against {trees[0]}: {verdict}")
    if a.json:
        Path(a.json).write_text(json.dumps({"cpu": cpu_name(), "threads": a.threads, "flush": a.flush,
                                            "runs": results, "same_outputs": same}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
