"""`ricedem sweep`'s progress (runs done, running, left, ETA) in a log, and the shared progress helpers.

No simulation runs here: the sweep's job is replaced by a fake that writes a
summary.json, run in this process by `ricemill.jobs.run_jobs`'s serial backend.
"""
import io
import json
import os
import re
import time

import pytest

import ricedem.mill.sweep as sweep_mod
from ricemill.progress import JobsProgress, duration, track


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def lines(stream):
    return stream.getvalue().splitlines()


def test_jobs_progress_lines_count_done_running_left_and_eta():
    clock, log, frac = Clock(), io.StringIO(), {}
    p = JobsProgress(4, workers=2, desc="sweep", unit="runs", every=30, stream=log, clock=clock,
                     fraction=frac.get)
    p.reused([0])
    p.start(background=False)
    # nothing visible yet: two running (the workers), ETA unknown
    assert lines(log) == ["sweep: 1/4 runs done (1 reused), 2 running, 1 left, 0 s elapsed, ETA ?"]
    clock.t = 60.0
    frac.update({1: 0.5, 2: 0.25})
    p.tick()
    # 0.75 of the 3 runs to do in 60 s: 2.25 runs left take 180 s
    assert lines(log)[-1] == "sweep: 1/4 runs done (1 reused), 2 running, 1 left, 1 min 00 s elapsed, ETA 3 min 00 s"
    clock.t = 100.0
    del frac[1]
    frac.update({2: 0.5, 3: 0.0})
    p.finished(1)                    # a line at once when a run ends
    assert lines(log)[-1] == "sweep: 2/4 runs done (1 reused), 2 running, 0 left, 1 min 40 s elapsed, ETA 1 min 40 s"
    clock.t = 110.0
    p.tick()                         # under 30 s since the last line: none
    assert len(lines(log)) == 3
    clock.t = 200.0
    frac.clear()
    p.finished(2, ok=False)
    p.finished(2)                    # reported twice: counted once
    p.finished(3)
    assert lines(log)[-1] == "sweep: 4/4 runs done (1 reused, 1 failed), 0 running, 0 left, 3 min 20 s elapsed, ETA 0 s"
    p.close()
    p.close()
    assert lines(log)[-1] == "sweep: 4/4 runs done (1 reused, 1 failed) in 3 min 20 s"
    assert len(lines(log)) == 6
    assert "\r" not in log.getvalue()


def test_without_fractions_the_workers_count_as_running():
    clock, log = Clock(), io.StringIO()
    p = JobsProgress(5, workers=2, desc="x", every=30, stream=log, clock=clock)
    assert p.counts()["running"] == 2 and p.counts()["left"] == 3
    clock.t = 50.0
    p.finished(0)
    p.finished(1)
    c = p.counts()
    assert (c["done"], c["running"], c["left"]) == (2, 2, 1)
    assert c["eta_s"] == pytest.approx(75.0)      # 2 runs in 50 s, 3 to go


def _fake_job(fail_rpm=None):
    calls = []

    def job(a):
        settings, out_dir, *_ = a
        calls.append(settings["rpm"])
        if settings["rpm"] == fail_rpm:
            raise RuntimeError("ricedem simulate failed (exit 1)")
        out_dir.mkdir(parents=True, exist_ok=True)
        rate = 2e-4 * settings["rpm"] - 0.1
        s = {"abrasion_rate_g_s": {"total": rate, "pp": rate / 2, "pr": rate / 4, "ps": rate / 4},
             "abrasion_rate_err_g_s": {"total": 0.01}, "steady_state_s": 0.5, "steady_state_reached": True}
        (out_dir / "summary.json").write_text(json.dumps(s))
        return s

    return job, calls


def test_sweep_progress_lines_with_a_fake_job(tmp_path, monkeypatch):
    job, calls = _fake_job(fail_rpm=1050.0)
    monkeypatch.setattr(sweep_mod, "_job", job)
    out = tmp_path / "sw"
    (out / "rpm700").mkdir(parents=True)         # finished by an earlier sweep
    job(({"rpm": 700.0}, out / "rpm700"))
    calls.clear()
    log, msgs = io.StringIO(), []
    res = sweep_mod.run_sweep([700, 1050, 1400, 1750], out, jobs=1, backend="serial", log=msgs.append,
                              progress=True, progress_stream=log)
    # the fastest shaft first (submission_order); the reused run is still handed to the job (it
    # returns at once)
    assert calls == [1750.0, 1400.0, 1050.0, 700.0]
    got = [re.sub(r", \d+ s elapsed, ETA (\d+ s|\?)$", "", ln) for ln in lines(log)]   # the times vary
    assert got == [
        "ricedem sweep: 1/4 runs done (1 reused), 1 running, 2 left",
        "ricedem sweep: 2/4 runs done (1 reused), 1 running, 1 left",
        "ricedem sweep: 3/4 runs done (1 reused), 1 running, 0 left",
        "ricedem sweep: 4/4 runs done (1 reused, 1 failed), 0 running, 0 left",
        "ricedem sweep: 4/4 runs done (1 reused, 1 failed) in 0 s",
    ]
    assert lines(log)[0].endswith("ETA ?") and lines(log)[-2].endswith("ETA 0 s")
    assert any(m.startswith("failed: rpm=1050") for m in msgs)
    assert [r["ok"] for r in res["runs"]] == [True, False, True, True]
    assert res["rpm"] == [700.0, 1400.0, 1750.0]


def test_sweep_without_progress_prints_none(tmp_path, monkeypatch):
    job, _ = _fake_job()
    monkeypatch.setattr(sweep_mod, "_job", job)
    log = io.StringIO()
    sweep_mod.run_sweep([700, 1400], tmp_path / "sw", jobs=1, backend="serial", log=None, progress_stream=log)
    assert log.getvalue() == ""


def test_run_fraction_reads_the_running_log(tmp_path):
    since = time.time() - 1.0
    run = tmp_path / "rpm700"
    assert sweep_mod.run_fraction(run, since) is None            # not started
    old = tmp_path / "rpm700.partial-old"
    old.mkdir()
    (old / "simulate.log").write_text("ricedem:  90.0 % 900/1000 steps, 50 s elapsed, ETA 5 s\n")
    os.utime(old / "simulate.log", (since - 100, since - 100))     # a run stopped before this sweep
    assert sweep_mod.run_fraction(run, since) is None
    new = tmp_path / "rpm700.partial-new"
    new.mkdir()
    (new / "simulate.log").write_text("compiling\n")
    assert sweep_mod.run_fraction(run, since) == 0.0              # started, no step line yet
    with open(new / "simulate.log", "a") as fh:
        fh.write("ricedem:  10.0 % 100/1000 steps, 5 s elapsed, ETA 45 s\n"
                 "ricedem:  42.0 % 420/1000 steps, 21 s elapsed, ETA 29 s, t=0.42s\n")
    assert sweep_mod.run_fraction(run, since) == pytest.approx(0.42)
    assert sweep_mod.run_fraction(tmp_path / "rpm1400", since) is None


def test_track_prints_plain_lines_off_a_terminal():
    log = io.StringIO()
    assert list(track(range(3), desc="bench", unit="cases", every=0, stream=log)) == [0, 1, 2]
    out = lines(log)
    assert out[0].startswith("bench:  33.3 % 1/3 cases, 0 s elapsed, ETA ")
    assert out[2].startswith("bench: 100.0 % 3/3 cases") and len(out) == 4   # one per item and the last
    assert "\r" not in log.getvalue()


def test_duration():
    assert [duration(x) for x in (0.4, 59.6, 61, 3599, 7380, float("nan"))] == \
        ["0 s", "1 min 00 s", "1 min 01 s", "59 min 59 s", "2 h 03 min", "?"]
