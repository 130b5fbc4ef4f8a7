"""What a run reports of its compilation: `Simulation.compile_clock` (summary.json `compile_s`),
the throughput without it, a resumed run's own steps, and the progress bar's ETA without it."""
import io
import time

import numba
import pytest
from click.testing import CliRunner

from ricedem import Simulation
from ricedem import cli as ricedem_cli
from ricedem.output.summary import run_summary
from ricedem.scene import load_scene
from ricemill.progress import LineProgress, exclude_time, say_on
from tests.ricedem.test_scene_load import MIN, write


def _sim(tmp_path):
    return Simulation(load_scene(write(tmp_path, MIN), overrides={"simulation.dt": "2e-6"}), threads=1)


def test_a_compilation_inside_run_counts_as_compile_time(tmp_path):
    sim = _sim(tmp_path)
    sim.run(20 * sim.dt)                  # the kernels compiled or loaded
    before = sim.compile_clock
    spent = []

    def compile_something(_sim):          # a fresh function: Numba compiles it here
        if spent:
            return
        t0 = time.perf_counter()
        f = numba.njit(lambda x: x * 2.0 + 1.0)
        assert f(1.0) == 3.0
        spent.append(time.perf_counter() - t0)

    sim.add_callback(compile_something, every=5)
    sim.run(50 * sim.dt)
    got = sim.compile_clock - before
    assert spent and got > 0.0
    # the event brackets the compilation inside the call: at most the call's time, most of it
    assert 0.5 * spent[0] <= got <= spent[0] + 1e-3
    assert sim.compile_clock <= sim.wall_clock
    s = run_summary(sim)
    assert s["compile_s"] == pytest.approx(sim.compile_clock)
    assert s["particle_steps_per_s_without_compile"] > s["particle_steps_per_s"] > 0.0


def test_a_run_with_nothing_to_compile_counts_none(tmp_path):
    sim = _sim(tmp_path)
    sim.run(20 * sim.dt)
    before = sim.compile_clock
    sim.run(20 * sim.dt)
    assert sim.compile_clock == before


def test_the_waits_for_the_compile_helper_count_as_compile_time(tmp_path):
    sim = _sim(tmp_path)
    sim.run(5 * sim.dt)

    class SlowHelper:                     # stands in for warmup.Helper: its kernels take 0.2 s
        def wait(self):
            time.sleep(0.2)

    before = sim.compile_clock
    sim.compile_helper = SlowHelper()
    sim.run(5 * sim.dt)
    assert sim.compile_helper is None
    assert 0.2 <= sim.compile_clock - before < 0.2 + 0.1 * sim.wall_clock + 0.05


def test_a_resumed_run_divides_its_own_steps_by_its_own_time(tmp_path):
    sim = _sim(tmp_path)
    sim.step_count = 100_000              # as restored from a checkpoint
    sim.run(40 * sim.dt)
    s = run_summary(sim)
    assert sim.steps_run == 40 and s["steps"] == 100_040 and s["steps_run"] == 40
    assert s["particle_steps_per_s"] == pytest.approx(sim.n_active * 40 / sim.wall_clock)


def test_the_eta_of_a_plain_progress_line_leaves_the_compilation_out():
    now = [0.0]
    out = io.StringIO()
    bar = LineProgress(100, desc="ricedem", unit="steps", every=0.0, stream=out, clock=lambda: now[0])
    now[0] = 30.0                         # the first step: 29.9 s of compiling
    exclude_time(bar, 29.9)
    bar.update(1)
    now[0] = 30.9                         # nine more steps in 0.9 s: 10 in 1.0 s of stepping
    bar.update(9)
    last = out.getvalue().strip().splitlines()[-1]
    assert "10/100 steps, 1 s elapsed, ETA 9 s" in last, last
    slow = LineProgress(100, unit="steps", every=10.0, stream=out, clock=lambda: now[0])
    n_lines = len(out.getvalue().splitlines())
    now[0] += 30.0                        # 30 s of compiling, then a step: no line yet
    exclude_time(slow, 30.0)
    slow.update(1)
    assert len(out.getvalue().splitlines()) == n_lines
    now[0] += 10.0                        # 10 s of stepping: the next line
    slow.update(1)
    assert len(out.getvalue().splitlines()) == n_lines + 1


def test_a_tqdm_bar_leaves_the_compilation_out():
    from tqdm import tqdm
    bar = tqdm(total=100, file=io.StringIO(), mininterval=0.0)
    t0 = bar.start_t
    bar.update(1)
    exclude_time(bar, 29.9)
    assert bar.start_t == pytest.approx(t0 + 29.9)
    assert bar.format_dict["elapsed"] < 0.0   # the bar has run less than the 29.9 s left out
    bar.close()


@pytest.mark.parametrize("compile_s, named", [(31.4, True), (0.4, False)])
def test_the_closing_line_names_a_long_compilation(tmp_path, monkeypatch, compile_s, named):
    def fake_run(sc, out, **kw):
        return {"steps": 20000, "simulated_s": 0.6, "wall_s": 131.9, "compile_s": compile_s,
                "particle_steps_per_s": 9.1e5, "particle_steps_per_s_without_compile": 1.2e6}
    monkeypatch.setattr("ricedem.run.simulate_scene", fake_run)
    res = CliRunner().invoke(ricedem_cli.main, ["simulate", str(write(tmp_path, MIN)), "--out", str(tmp_path / "o"),
                                                "--no-progress"])
    assert res.exit_code == 0, res.output
    if named:
        assert ("in 131.9 s, 31.4 s of it compiling kernels (9.1e+05 particle-steps/s, 1.2e+06 without "
                "the compiling)") in res.output
    else:
        assert "in 131.9 s (9.1e+05 particle-steps/s); results in" in res.output


def test_the_progress_of_a_run_says_when_it_compiled(tmp_path, capsys, monkeypatch):
    import ricedem.engine.progress as engine_progress
    import ricedem.engine.simulation as engine_sim
    monkeypatch.setattr(engine_sim, "COMPILE_NOTE_S", 0.0)      # any compilation is noted
    sim = _sim(tmp_path)
    sim.run(20 * sim.dt)
    state = {"sleep": True, "compile": False}

    def pause(_sim):
        if state["sleep"]:                # a pause that is not compilation: not noted
            state["sleep"] = False
            time.sleep(0.3)
        if state["compile"]:
            state["compile"] = False
            numba.njit(lambda x: x + 1.0)(1.0)

    sim.add_callback(pause, every=5)
    sim.run(30 * sim.dt, progress=True)
    assert "compiling kernels so far" not in capsys.readouterr().err
    left_out = []
    real_exclude = engine_progress.exclude_time

    def exclude(bar, seconds):
        left_out.append(seconds)
        real_exclude(bar, seconds)

    monkeypatch.setattr(engine_progress, "exclude_time", exclude)
    state["compile"] = True
    sim.run(30 * sim.dt, progress=True)
    out = capsys.readouterr()
    assert "s compiling kernels so far (once per effect set with an empty Numba cache); the rate and ETA " \
           "leave it out" in out.err, out.err
    assert "compiling" not in out.out      # on the bar's stream only
    assert len(left_out) == 1 and 0.0 < left_out[0] <= sim.compile_clock


def test_the_note_goes_to_a_tqdm_bars_own_stream(capsys):
    from tqdm import tqdm
    stream = io.StringIO()
    bar = tqdm(total=10, file=stream)
    say_on(bar, "ricedem: 30.0 s compiling kernels so far")
    bar.close()
    assert "30.0 s compiling" in stream.getvalue() and "compiling" not in capsys.readouterr().out
