"""DEM results: read and check ``ricedem`` run and sweep folders, or run the default mill.

I/O only (plus the straight-line fit of the rates over speed).  A run folder
holds the files of docs/contracts.md (``summary.json`` with ``format_version``,
``regions.csv``, ``porosity.csv``, ``timeseries.csv``, ``velocity_pdf.csv``,
``grain_wear.csv``; optional ``wear_profile.csv`` and
``grain_wear_convergence.csv``); a sweep folder holds ``sweep.json`` and one
run folder per speed.  :func:`check_dem_dirs` is the fast check that runs
before any long work; :func:`assess` says whether a DEM set can stand for the
experiment at all (a wiring check, a run off steady state or a speed without
a fit cannot).
"""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ricedem import contract
from ricedem.stats.fit import fit_line
from ricemill.version import package_version

from .errors import InputError

SUPPORTED_FORMAT_VERSIONS = (1,)
DEFAULT_SCENE = "vertical-mill"
# what a run folder without summary["constants"] used: the seed's K and breakage speed
K_SEED = 0.04
BREAKAGE_SPEED = 10.0
RUN_FILES = contract.RUN_FILES
OPTIONAL_FILES = {k: v for k, v in contract.OPTIONAL_FILES.items() if k != "regions_err.csv"}
# what a preset's numbers are for, for run folders whose summary.json has no `fidelity_purpose`
KNOWN_PURPOSES = {"paper": "reference", "warm": "numbers", "warm-fast": "numbers", "fast-dt": "numbers",
                  "quick": "trends", "small-hopper": "trends", "smoke": "wiring-check"}
ASSESSED_PURPOSES = ("reference", "numbers", None)
_FIX = "pass the --out folder of `ricedem simulate` or `ricedem sweep`"


@dataclass
class DemRun:
    path: Path
    summary: dict
    regions: pd.DataFrame
    porosity: pd.DataFrame
    timeseries: pd.DataFrame
    velocity_pdf: pd.DataFrame
    grain_wear: pd.DataFrame
    regions_err: pd.DataFrame | None = None   # optional regions_err.csv (one standard error per value)
    wear_profile: pd.DataFrame | None = None  # optional wear_profile.csv (wear per sphere of the clump)
    convergence: pd.DataFrame | None = None   # optional grain_wear_convergence.csv

    @property
    def fidelity(self) -> str | None:
        return self.summary.get("fidelity")

    @property
    def purpose(self) -> str | None:
        """What the run's numbers are for: reference, numbers, trends, wiring-check, or None (not stated)."""
        p = self.summary.get("fidelity_purpose")
        return p if p else KNOWN_PURPOSES.get(self.fidelity or "")

    @property
    def circulation(self) -> dict | None:
        c = self.summary.get("grain_wear_circulation")
        return c if isinstance(c, dict) and "autocov_m6" in c else None

    def profile(self):
        """The run's wear profile as a :class:`pipelines.wear.WearProfile`, or None."""
        if self.wear_profile is None or not len(self.wear_profile):
            return None
        from .wear import WearProfile
        t = self.wear_profile.sort_values("slot")
        return WearProfile(t[["segment_lo_rel", "segment_hi_rel"]].to_numpy(float),
                           t["total_m3_s"].to_numpy(float), source=str(self.path / "wear_profile.csv"))

    def describe(self) -> str:
        """One line: fidelity, grains, simulated and steady-state time, speed, cost."""
        s = self.summary
        fid = self.fidelity or "the scene as written"
        purpose = self.purpose or "not stated"
        acc = s.get("fidelity_accuracy")
        steady = s.get("steady_state_s")
        reached = s.get("steady_state_reached")
        av = s.get("averaging") or {}
        span = (av.get("t_to_s", 0) - av.get("t_from_s", 0)) if av else None
        wall, comp = s.get("wall_s"), s.get("compile_s")
        of_it = f", {comp:.0f} s of it compiling kernels" if _num(comp) and comp >= contract.COMPILE_SAY_S else ""
        return (f"fidelity '{fid}' ({purpose}{'; ' + acc if acc else ''}), {s.get('n_particles')} grains, "
                f"{_g(s.get('simulated_s'))} s simulated, steady state from {_g(steady)} s"
                f"{' (NOT reached)' if reached is False else ''}, averaged over {_g(span)} s, "
                f"{s.get('rpm'):g} rpm, cost {_wall(wall)}{of_it} on {s.get('threads', '?')} thread(s)")

    @property
    def rpm(self) -> float:
        return float(self.summary["rpm"])

    @property
    def rate(self) -> dict:
        return {k: float(v) for k, v in self.summary[contract.RATE].items() if _num(v)}

    @property
    def rate_err(self) -> dict:
        """One standard error per rate (total, pp, pr, ps)."""
        err = self.summary.get(contract.RATE_ERR) or {}
        return {k: float(v) for k, v in err.items() if _num(v)}

    def constant(self, key: str, default: float) -> float:
        """A physical constant the run used (summary.json `constants`), else `default`."""
        v = (self.summary.get(contract.CONSTANTS) or {}).get(key)
        return float(v) if _num(v) else default

    @property
    def k_archard(self) -> float:
        return self.constant(contract.ARCHARD_K, K_SEED)

    @property
    def breakage_speed(self) -> float:
        return self.constant(contract.BREAKAGE_SPEED_M_S, BREAKAGE_SPEED)

    def impact_counts(self) -> tuple[float | None, float | None, str]:
        """(share above the breakage speed, how many were counted, of what): the impacts (|vn|
        at each contact's first step, the seed's Fig. 4) where the run counted them, else the
        time-sampled contacts (which weight a contact by how long it lasts)."""
        s = self.summary
        share, n = s.get(contract.IMPACT_SHARE_ABOVE_BREAKAGE), s.get(contract.N_IMPACTS_SAMPLED)
        if _num(share) and _num(n) and n > 0:
            return float(share), float(n), "impacts"
        share, n = s.get(contract.SHARE_ABOVE_BREAKAGE), s.get(contract.N_CONTACTS_SAMPLED)
        return (float(share) if _num(share) else None), (float(n) if _num(n) else None), "contacts"


@dataclass
class DemSet:
    runs: list
    sweep: dict | None = None
    source: str = ""
    notes: list = field(default_factory=list)

    @property
    def rpms(self) -> np.ndarray:
        return np.array([r.rpm for r in self.runs])

    def nearest(self, rpm: float) -> DemRun:
        return self.runs[int(np.argmin(np.abs(self.rpms - rpm)))]

    def fit(self, key: str = "total"):
        """Eq. (7) fitted to the runs (ricedem.stats.fit_line), or None with < 2 speeds."""
        x = self.rpms
        if len(np.unique(x)) < 2:
            return None
        y = np.array([r.rate.get(key, np.nan) for r in self.runs])
        err = np.array([r.rate_err.get(key, np.nan) for r in self.runs])
        return fit_line(x, y, err if np.all(np.isfinite(err) & (err > 0)) else None)

    def rate_at(self, rpm: float) -> tuple[float, float | None, str]:
        """DEM total abrasion rate at ``rpm`` (g/s), its standard error and how it was obtained."""
        near = self.nearest(rpm)
        if abs(near.rpm - rpm) < 0.5:
            return near.rate["total"], near.rate_err.get("total"), f"DEM run at {near.rpm:g} rpm"
        f = self.fit()
        if f is not None:
            var = f.cov[0][0] * rpm ** 2 + 2 * f.cov[0][1] * rpm + f.cov[1][1]
            sd = math.sqrt(var) if math.isfinite(var) and var >= 0 else None
            return float(f.predict(rpm)), sd, f"Eq. (7) fitted to {len(self.runs)} runs, at {rpm:g} rpm"
        return near.rate["total"], near.rate_err.get("total"), \
            f"only DEM run, at {near.rpm:g} rpm (the experiment ran at {rpm:g} rpm)"


def _wall(v) -> str:
    if not _num(v):
        return "unknown wall time"
    return f"{v:.0f} s wall" + (f" ({v / 60:.1f} min)" if v >= 120 else "")


def _g(v) -> str:
    return f"{v:.3g}" if _num(v) else "?"


def assess(ds: DemSet, rpm: float) -> tuple[bool, str]:
    """Can this DEM set stand for the experiment at ``rpm``?  (ok, reason when not).

    Not when a run is a wiring check or shows trends only (its preset's
    ``purpose``), when the run that gives the rate did not reach steady state,
    or when the experiment's speed is not among the runs and one speed gives no
    Eq. (7) fit.
    """
    used = [ds.nearest(rpm)]
    if abs(used[0].rpm - rpm) >= 0.5:
        if len(np.unique(ds.rpms)) < 2:
            return False, (f"the only DEM speed is {used[0].rpm:g} rpm and the experiment ran at {rpm:g} rpm; "
                           "one speed gives no Eq. (7) fit: run the experiment's speed or a sweep")
        used = list(ds.runs)
    for r in used:
        if r.purpose == "wiring-check":
            return False, (f"the DEM run {r.path} is a wiring check (fidelity '{r.fidelity}': "
                           f"{r.summary.get('n_particles')} grains, {_g(r.summary.get('simulated_s'))} s), "
                           "not a prediction; run the default fidelity or pass a sweep with --dem")
        if r.purpose == "trends":
            return False, (f"the DEM run {r.path} (fidelity '{r.fidelity}') shows trends, not rates"
                           + (f" ({r.summary['fidelity_accuracy']})" if r.summary.get("fidelity_accuracy") else "")
                           + "; run a fidelity meant for numbers")
        if r.summary.get("steady_state_reached") is False:
            return False, (f"the DEM run {r.path} at {r.rpm:g} rpm did not reach steady state; run it longer "
                           "(--duration, or --resume with a longer --duration)")
    return True, ""


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _read_json(path: Path, what: str) -> dict:
    try:
        d = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{what} {path}: not valid JSON ({str(exc).splitlines()[0]}); {_FIX}") from None
    if not isinstance(d, dict):
        raise InputError(f"{what} {path}: not a JSON object; {_FIX}")
    return d


def check_run_dir(path: Path, what: str = "--dem") -> dict:
    """Check one run folder's files, version and keys; returns its summary."""
    summ = path / "summary.json"
    if not summ.is_file():
        raise InputError(f"{what} {path}: not a ricedem run folder (no summary.json); {_FIX}")
    s = _read_json(summ, what)
    fv = s.get("format_version")
    if fv is None:
        raise InputError(f"{what} {summ}: no format_version, so not written by a compatible ricedem "
                         f"(this ricemill reads format {', '.join(map(str, SUPPORTED_FORMAT_VERSIONS))}); "
                         "rerun `ricedem simulate`")
    if fv not in SUPPORTED_FORMAT_VERSIONS:
        raise InputError(f"{what} {summ}: format_version {fv} is not supported (this ricemill reads "
                         f"{', '.join(map(str, SUPPORTED_FORMAT_VERSIONS))}); rerun it with a matching "
                         "ricedem or upgrade ricemill")
    status = s.get("status", "ok")
    if status != "ok":
        why = str(s.get("error") or "").splitlines()[0][:160] if s.get("error") else ""
        raise InputError(f"{what} {summ}: the run did not finish (status {status}{': ' + why if why else ''}); "
                         "rerun it (a smaller --set simulation.dt helps an unstable run)")
    rate = s.get(contract.RATE)
    if not isinstance(rate, dict) or not _num(rate.get("total")):
        raise InputError(f"{what} {summ}: no abrasion_rate_g_s.total, so not a mill run; "
                         "simulate the vertical-mill scene")
    if not _num(s.get("rpm")):
        raise InputError(f"{what} {summ}: no rpm; {_FIX}")
    missing = [f for f in RUN_FILES if not (path / f).is_file()]
    if missing:
        raise InputError(f"{what} {path}: missing {', '.join(missing)}; the run is incomplete, rerun it")
    files = dict(RUN_FILES)
    files.update({k: v for k, v in OPTIONAL_FILES.items() if (path / k).is_file()})
    for name, cols in files.items():
        try:
            header = pd.read_csv(path / name, nrows=0).columns
        except Exception:
            raise InputError(f"{what} {path / name}: not a readable CSV; rerun the simulation") from None
        lack = [c for c in cols if c not in header]
        if lack:
            raise InputError(f"{what} {path / name}: missing column(s) {', '.join(lack)}; "
                             "written by an incompatible ricedem, rerun it")
    return s


def check_dem_dirs(paths) -> list[Path]:
    """Expand sweep folders and check every run folder; returns the run folders."""
    runs: list[Path] = []
    for p in map(Path, paths):
        if not p.is_dir():
            raise InputError(f"--dem {p}: no such folder; {_FIX}")
        if (p / "sweep.json").is_file() and not (p / "summary.json").is_file():
            sw = _read_json(p / "sweep.json", "--dem")
            fv = sw.get("format_version", 1)
            if fv not in SUPPORTED_FORMAT_VERSIONS:
                raise InputError(f"--dem {p / 'sweep.json'}: format_version {fv} is not supported (this ricemill "
                                 f"reads {', '.join(map(str, SUPPORTED_FORMAT_VERSIONS))}); rerun `ricedem sweep`")
            sub = sorted(d for d in p.iterdir() if d.is_dir() and (d / "summary.json").is_file())
            if not sub:
                raise InputError(f"--dem {p}: sweep.json but no run folders with summary.json inside; "
                                 "rerun `ricedem sweep`")
            rpm = sw.get("rpm")
            if isinstance(rpm, list) and len(rpm) != len(sub):
                raise InputError(f"--dem {p}: sweep.json lists {len(rpm)} speeds but {len(sub)} run folders "
                                 "are inside; rerun `ricedem sweep`")
            for d in sub:
                check_run_dir(d)
            runs += sub
        else:
            check_run_dir(p)
            runs.append(p)
    return runs


def load_run(path: Path) -> DemRun:
    s = check_run_dir(path)
    t = {name: pd.read_csv(path / name) for name in RUN_FILES}
    err = None
    if (path / "regions_err.csv").is_file():
        try:
            err = pd.read_csv(path / "regions_err.csv")
        except Exception:
            err = None
    opt = {k: pd.read_csv(path / k) if (path / k).is_file() else None for k in OPTIONAL_FILES
           if k != "screen_pressure.csv"}
    return DemRun(path, s, t["regions.csv"], t["porosity.csv"], t["timeseries.csv"], t["velocity_pdf.csv"],
                  t["grain_wear.csv"], err, opt["wear_profile.csv"], opt["grain_wear_convergence.csv"])


def load_dem(paths, source: str | None = None) -> DemSet:
    source = source or "--dem " + " ".join(map(str, paths))
    run_dirs = check_dem_dirs(paths)
    runs = sorted((load_run(d) for d in run_dirs), key=lambda r: r.rpm)
    sweep = None
    for p in map(Path, paths):
        if (p / "sweep.json").is_file():
            sweep = _read_json(p / "sweep.json", "--dem")
    return DemSet(runs, sweep, source)


# ------------------------------------------------------------ default run

def _scene_fingerprint(scene: str, fidelity: str | None = None) -> str:
    """The scene's own fingerprint (resolved values and the files it names)."""
    from ricedem.scene import load_scene
    return load_scene(scene, fidelity=fidelity).fingerprint()


def ricemill_version() -> str:
    return package_version()


def default_cache_root() -> Path:
    env = os.environ.get("RICEMILL_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "ricemill"


# The default run is a prediction: `warm-fast` at the experiment's speed (within 3 % of `paper` at
# 1400 rpm, docs/mill.md), about 4 minutes on an idle 2-core machine with a cold Numba cache, then
# reused from the cache.  `smoke` (a wiring check) stays for tests: its DEM findings are reported
# as not assessed.
DEFAULT_FIDELITY = "warm-fast"
DEFAULT_TIMEOUT_S = 1800.0


def cache_dir_for(cache_root: Path, scene: str = DEFAULT_SCENE, fidelity: str | None = DEFAULT_FIDELITY,
                  rpm: float | None = None) -> Path:
    tag = (f"-{fidelity}" if fidelity else "") + (f"-{rpm:g}rpm" if rpm is not None else "")
    return Path(cache_root) / "dem" / f"{scene}{tag}-v{ricemill_version()}-{_scene_fingerprint(scene, fidelity)}"


def ricedem_command() -> list[str]:
    exe = shutil.which("ricedem", path=str(Path(sys.executable).parent)) or shutil.which("ricedem")
    if exe:
        return [exe]
    return [sys.executable, "-c", "import sys; from ricedem.cli import main; sys.exit(main())"]


def _run_streaming(cmd, timeout_s, log, log_file, every_s: float = 15.0):
    """Run ``cmd``; its output goes to ``log_file`` and, at most every ``every_s``, to ``log``.

    Progress bars that redraw with carriage returns are split into lines too.
    Returns (exit status or None if it could not start, output lines, timed out).
    """
    import re
    import threading
    try:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    except OSError as exc:
        return None, [str(exc)], False
    fired = threading.Event()

    def _kill():  # the process group we started, nothing else
        fired.set()
        try:
            os.killpg(proc.pid, 9)
        except OSError:
            pass

    timer = threading.Timer(timeout_s, _kill)
    timer.start()
    lines: list[str] = []
    fh = open(log_file, "w") if log_file is not None else None
    last_log = 0.0
    buf = b""
    try:
        if fh:
            fh.write(f"$ {' '.join(cmd)}\n")
        while True:
            chunk = os.read(proc.stdout.fileno(), 4096)
            if not chunk:
                break
            buf += chunk
            parts = re.split(rb"[\r\n]", buf)
            buf = parts.pop()
            for raw in parts:
                line = raw.decode("utf-8", "replace").rstrip()
                if not line:
                    continue
                lines.append(line)
                if fh:
                    fh.write(line + "\n")
                    fh.flush()
                if time.time() - last_log >= every_s:
                    log(f"  ricedem: {line.strip()[:160]}")
                    last_log = time.time()
        if buf.strip():
            lines.append(buf.decode("utf-8", "replace").rstrip())
            if fh:
                fh.write(lines[-1] + "\n")
        rc = proc.wait()
    finally:
        timer.cancel()
        timed_out = fired.is_set()
        if fh:
            fh.write(f"# exit {proc.returncode}\n")
            fh.close()
        proc.stdout.close()
    if lines and not timed_out and time.time() - last_log < every_s and rc != 0:
        log(f"  ricedem: {lines[-1].strip()[:160]}")
    return rc, lines, timed_out


def run_default(cache_root: Path, *, fidelity: str | None = DEFAULT_FIDELITY, timeout_s: float = DEFAULT_TIMEOUT_S,
                log=print, log_file: Path | None = None, rpm: float | None = None):
    """The default mill run, reused from the cache when the scene and version match.

    Returns ``(DemSet | None, reason)``; the reason says why it is missing.
    """
    target = cache_dir_for(cache_root, DEFAULT_SCENE, fidelity, rpm)
    if (target / "summary.json").is_file():
        try:
            ds = load_dem([target], source=f"cached default run {target}, {_fidelity_note(fidelity)}")
            return ds, ""
        except InputError as exc:
            log(f"ricemill: cached DEM run unusable ({exc}); running it again")
            shutil.rmtree(target, ignore_errors=True)
    tmp = target.with_name(target.name + f".tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    cmd = ricedem_command() + ["simulate", "--out", str(tmp)] + (["--fidelity", fidelity] if fidelity else []) \
        + (["--rpm", f"{rpm:g}"] if rpm is not None else [])
    log(f"ricemill: running the DEM (ricedem simulate{' --fidelity ' + fidelity if fidelity else ''}"
        f"{f' --rpm {rpm:g}' if rpm is not None else ''}), cached afterwards in {target}; its output goes to "
        f"{log_file or 'nowhere'}")
    t0 = time.time()
    rc, lines, timed_out = _run_streaming(cmd, timeout_s, log, log_file)
    if timed_out:
        shutil.rmtree(tmp, ignore_errors=True)
        return None, f"`ricedem simulate` ran past {timeout_s:g} s (--dem-timeout)"
    if rc is None:
        return None, f"`ricedem` could not start ({lines[-1] if lines else 'unknown error'})"
    if rc != 0:
        shutil.rmtree(tmp, ignore_errors=True)
        last = [ln for ln in lines if ln.strip()]
        why = (last[-1].strip() if last else f"exit {rc}")[:200].rstrip(".")
        return None, f"`ricedem simulate` failed: {why}"
    try:
        check_run_dir(tmp, "ricedem simulate --out")
    except InputError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        return None, f"`ricedem simulate` wrote an unusable run ({exc})"
    if target.exists():
        shutil.rmtree(target, ignore_errors=True)
    os.replace(tmp, target)
    return load_dem([target], source=f"default run {target} ({time.time() - t0:.0f} s), "
                              f"{_fidelity_note(fidelity)}"), ""


def _fidelity_note(fidelity: str | None) -> str:
    return f"fidelity '{fidelity}'" if fidelity else "the scene's default fidelity"
