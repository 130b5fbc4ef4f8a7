"""Photo batches: results stored per photo, re-runs skip finished photos, Dask with a worker killed."""
import os
import signal
import time

import pandas as pd
import pytest

import ricepsd
import ricepsd.api as api
from ricepsd.synth import make_photo, write_photo


@pytest.fixture(scope="module")
def photos(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    for i in range(4):
        ph = make_photo(px_per_mm=10.0, seed=40 + i, size=(900, 700), n_kernels=12, noise_sd=2.0)
        write_photo(ph, d / f"p{i}.png")
    return d


def test_rerun_measures_only_missing_photos(photos, tmp_path, monkeypatch):
    out = tmp_path / "o"
    first = ricepsd.measure_images([photos], out_dir=out, overlays=False)
    parts = sorted((out / "parts").glob("*.pkl"))
    assert len(parts) == 4
    parts[1].unlink()
    stamp = {p.name: p.stat().st_mtime_ns for p in parts if p.exists()}
    calls = []
    real = api._one
    monkeypatch.setattr(api, "_one", lambda t: calls.append(t[0]) or real(t))
    again = ricepsd.measure_images([photos], out_dir=out, overlays=False)
    assert [p.name for p in calls] == ["p1.png"]
    pd.testing.assert_frame_equal(first.kernels, again.kernels)
    for p in (out / "parts").glob("*.pkl"):
        if p.name in stamp:
            assert p.stat().st_mtime_ns == stamp[p.name]  # untouched, not rewritten
    # other options never reuse a stored result
    calls.clear()
    ricepsd.measure_images([photos], out_dir=out, overlays=False, bin_mm=0.5)  # binning only: reused
    assert calls == []
    ricepsd.measure_images([photos], out_dir=out, overlays=False, min_area_mm2=2.0)
    assert len(calls) == 4
    calls.clear()
    ricepsd.measure_images([photos], out_dir=out, overlays=False, resume=False)
    assert len(calls) == 4


def test_a_changed_photo_is_measured_again(photos, tmp_path, monkeypatch):
    import shutil
    src = tmp_path / "in"
    shutil.copytree(photos, src)
    out = tmp_path / "o"
    ricepsd.measure_images([src], out_dir=out, overlays=False)
    time.sleep(0.01)
    ph = make_photo(px_per_mm=10.0, seed=99, size=(900, 700), n_kernels=5, noise_sd=2.0)
    write_photo(ph, src / "p0.png")
    calls = []
    real = api._one
    monkeypatch.setattr(api, "_one", lambda t: calls.append(t[0].name) or real(t))
    res = ricepsd.measure_images([src], out_dir=out, overlays=False)
    assert calls == ["p0.png"]
    assert (res.images.set_index("image").loc[str(src / "p0.png"), "n_kernels"]) == 5


def test_process_pool_matches_serial(photos, tmp_path):
    a = ricepsd.measure_images([photos])
    b = ricepsd.measure_images([photos], jobs=2, backend="process")
    pd.testing.assert_frame_equal(a.kernels, b.kernels)


distributed = pytest.importorskip("distributed", reason="dask.distributed not installed (pip install 'ricemill[dask]')")


@pytest.fixture(scope="module")
def cluster():
    from pipelines.jobs import dask_client
    with dask_client(2) as client:
        yield client


def test_dask_local_cluster_matches_serial(photos, tmp_path):
    a = ricepsd.measure_images([photos])
    b = ricepsd.measure_images([photos], jobs=2, backend="dask", out_dir=tmp_path / "o", overlays=False)
    pd.testing.assert_frame_equal(a.kernels, b.kernels)
    assert len(list((tmp_path / "o" / "parts").glob("*.pkl"))) == 4


def _slow_measure(task):
    time.sleep(1.0)
    return api._one(task)


def test_a_worker_killed_mid_batch_loses_nothing(photos, cluster):
    from pipelines.jobs import run_jobs
    images = sorted(photos.glob("*.png"))
    tasks = [(p, api.MeasureOptions(), False) for p in images] * 2  # 8 jobs of about a second
    workers = cluster.cluster.workers
    pids = [w.process.pid for w in workers.values()]
    got = {}
    for i, res, exc in run_jobs(_slow_measure, tasks, client=cluster):
        assert exc is None
        got[i] = res
        if len(got) == 1:
            os.kill(pids[0], signal.SIGKILL)  # one worker dies with a job in flight
    assert sorted(got) == list(range(8))
    assert all(r[0]["status"] == "ok" for r in got.values())
    n = {str(p): r[0]["n_kernels"] for p, r in zip([t[0] for t in tasks], got.values())}
    assert len(n) == 4


def test_bad_backend_options():
    from pipelines.jobs import choose_backend
    with pytest.raises(ValueError, match="unknown backend"):
        choose_backend("mpi", 2, None)
    with pytest.raises(ValueError, match="needs the dask backend"):
        choose_backend("process", 2, "tcp://127.0.0.1:1")
