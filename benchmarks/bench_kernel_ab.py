"""One step kernel of the mill in two (or more) source trees: its compile time and its cost per
call, measured in alternating processes from the same state, and whether the trees' kernels
give the same numbers.

    python benchmarks/bench_kernel_ab.py --trees /tmp/base . [--kernels first_half sphere_forces]
        [--threads 2] [--repeat 2] [--calls 50] [--json out.json]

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

KERNELS = ("first_half", "pair_forces", "sphere_forces", "second_half")


def save_inputs(path, seen):
    """The recorded arguments of each kernel, for the other trees' children."""
    out = {}
    for name, (_k, args) in seen.items():
        for i, a in enumerate(args):
            tag = "a" if isinstance(a, np.ndarray) else type(a).__name__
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


def child(kernels, threads, spinup, calls, out_npz, inputs):
    import numba

    from ricedem import Simulation
    from ricedem.engine import kernels as K
    from ricedem.scene import load_scene

    sim = Simulation(load_scene("vertical-mill", fidelity="warm-fast"), threads=threads)
    sim.step(spinup)
    seen = {}
    plain = K.call

    def record(kernel, nflags, *args):
        name = kernel.py_func.__name__
        if name not in seen:
            seen[name] = (kernel, [a.copy() if isinstance(a, np.ndarray) else a for a in args])
        return plain(kernel, nflags, *args)

    K.call = record
    sim.step(1)
    K.call = plain
    numba.set_num_threads(threads)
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
        work = [a.copy() if isinstance(a, np.ndarray) else a for a in args]
        t0 = time.perf_counter()
        fresh(*work)
        compile_s = time.perf_counter() - t0
        for i, a in enumerate(work):
            if isinstance(a, np.ndarray) and a.size:
                arrays[f"{name}.{i}"] = a
        entry = next(iter(fresh.overloads.values())).entry_point
        per_call = []
        for _ in range(7):
            t0 = time.perf_counter()
            for _ in range(calls):
                entry(*work)
            per_call.append((time.perf_counter() - t0) / calls * 1e3)
        rows[name] = {"compile_s": compile_s, "ms_per_call": float(np.median(per_call)),
                      "ms_min": float(min(per_call)), "ms_max": float(max(per_call)), "shared_inputs": shared}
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
    ap.add_argument("--kernels", nargs="+", default=["first_half", "sphere_forces"], choices=KERNELS)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--spinup", type=int, default=200)
    ap.add_argument("--calls", type=int, default=50)
    ap.add_argument("--json", default=None)
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--inputs", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(child(a.kernels, a.threads, a.spinup, a.calls, a.child, a.inputs)))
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
            cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(npz), "--threads", str(a.threads),
                   "--spinup", str(a.spinup), "--calls", str(a.calls), "--kernels", *a.kernels, "--trees", tree,
                   "--inputs", str(tmp / "inputs.npz")]
            p = subprocess.run(cmd, env=env, cwd=tree, capture_output=True, text=True)
            if p.returncode != 0:
                sys.exit(f"bench_kernel_ab: the child for {tree} failed:\n{p.stderr[-2000:]}")
            results.append({"repeat": rep, "tree": tree, "kernels": json.loads(p.stdout.strip().splitlines()[-1])})
    same = {}
    for k in range(1, len(trees)):
        shared = all(r["kernels"][n]["shared_inputs"] for r in results if r["tree"] == trees[k] for n in a.kernels)
        same[trees[k]] = compare(tmp / "out0_0.npz", tmp / f"out{k}_0.npz") + (
            "" if shared else " (from its own state: the kernels' arguments differ)")
    print(f"mill warm-fast kernels, {a.threads} thread(s), {a.calls} calls x 7 per figure; CPU {cpu_name()}")
    print(f"{'kernel':14s} {'tree':40s} {'repeat':>6s} {'compile s':>10s} {'ms/call':>9s} {'min-max':>15s}")
    for name in a.kernels:
        for r in results:
            v = r["kernels"][name]
            print(f"{name:14s} {r['tree'][-40:]:40s} {r['repeat']:6d} {v['compile_s']:10.2f} {v['ms_per_call']:9.3f} "
                  f"{v['ms_min']:7.3f}-{v['ms_max']:.3f}")
    for t, verdict in same.items():
        print(f"outputs of {t} against {trees[0]}: {verdict}")
    if a.json:
        Path(a.json).write_text(json.dumps({"cpu": cpu_name(), "threads": a.threads, "runs": results,
                                            "same_outputs": same}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
