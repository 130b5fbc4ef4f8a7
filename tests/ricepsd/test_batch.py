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
    parts = sorted((out / "parts").glob("*.npz"))
    assert len(parts) == 4
    parts[1].unlink()
    stamp = {p.name: p.stat().st_mtime_ns for p in parts if p.exists()}
    calls = []
    real = api._one
    monkeypatch.setattr(api, "_one", lambda t: calls.append(t[0]) or real(t))
    again = ricepsd.measure_images([photos], out_dir=out, overlays=False)
    assert [p.name for p in calls] == ["p1.png"]
    pd.testing.assert_frame_equal(first.kernels, again.kernels)
    for p in (out / "parts").glob("*.npz"):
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


def _need_dask():
    # only the Dask tests need it: the skip stays with them, so the tests above run without it
    pytest.importorskip("distributed", reason="dask.distributed not installed (pip install 'ricemill[dask]')")


@pytest.fixture(scope="module")
def cluster():
    _need_dask()
    from ricemill.jobs import dask_client
    with dask_client(2) as client:
        yield client


def test_dask_local_cluster_matches_serial(photos, tmp_path):
    _need_dask()
    a = ricepsd.measure_images([photos])
    b = ricepsd.measure_images([photos], jobs=2, backend="dask", out_dir=tmp_path / "o", overlays=False)
    pd.testing.assert_frame_equal(a.kernels, b.kernels)
    assert len(list((tmp_path / "o" / "parts").glob("*.npz"))) == 4


def _slow_measure(task):
    time.sleep(1.0)
    return api._one(task)


def test_a_worker_killed_mid_batch_loses_nothing(photos, cluster):
    from ricemill.jobs import run_jobs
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
    from ricemill.jobs import choose_backend
    with pytest.raises(ValueError, match="unknown backend"):
        choose_backend("mpi", 2, None)
    with pytest.raises(ValueError, match="needs the dask backend"):
        choose_backend("process", 2, "tcp://127.0.0.1:1")


class _Planted:
    """Unpickling this creates a file: what a crafted parts/ folder could do with pickle."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_planted_pickles_in_parts_are_never_loaded(photos, tmp_path, monkeypatch):
    import pickle

    import numpy as np

    out = tmp_path / "o"
    first = ricepsd.measure_images([photos], out_dir=out, overlays=False)
    parts = {p.name.split("-")[0]: p for p in (out / "parts").glob("*.npz")}
    assert sorted(parts) == ["p0", "p1", "p2", "p3"]
    made = [tmp_path / f"pwned{i}" for i in range(4)]
    # a pickle under the name a part file has, and one under the old .pkl naming
    parts["p0"].write_bytes(pickle.dumps(("ident", _Planted(made[0]))))
    (out / "parts" / "p1-0123456789abcdef.pkl").write_bytes(pickle.dumps(_Planted(made[1])))
    # an npz with an object array (pickled inside)
    good = dict(np.load(parts["p2"], allow_pickle=False))
    with open(parts["p2"], "wb") as fh:
        np.savez(fh, **{**good, "meta": np.array([_Planted(made[2])], dtype=object)})
    # a real part file edited by hand: the checksum no longer fits
    z = dict(np.load(parts["p3"], allow_pickle=False))
    z["meta"] = np.frombuffer(z["meta"].tobytes().replace(b'"n_kernels": 12', b'"n_kernels": 99'), np.uint8)
    with open(parts["p3"], "wb") as fh:
        np.savez(fh, **z)
    calls, lines = [], []
    real = api._one
    monkeypatch.setattr(api, "_one", lambda t: calls.append(t[0].name) or real(t))
    again = ricepsd.measure_images([photos], out_dir=out, overlays=False, log=lines.append)
    assert not any(p.exists() for p in made)
    assert calls == ["p0.png", "p2.png", "p3.png"]  # p1's own part file is intact and reused
    assert lines == [
        f"{parts['p0']}: stored result ignored (holds pickled data, which is never loaded); "
        f"measuring {photos / 'p0.png'} again",
        f"{parts['p2']}: stored result ignored (holds pickled data, which is never loaded); "
        f"measuring {photos / 'p2.png'} again",
        f"{parts['p3']}: stored result ignored (SHA-256 check failed (edited or damaged)); "
        f"measuring {photos / 'p3.png'} again",
    ]
    pd.testing.assert_frame_equal(first.kernels, again.kernels)
    assert (again.images.n_kernels == first.images.n_kernels).all()
    # the re-measured photos were stored again as valid part files
    for name in ("p0", "p2", "p3"):
        api.decode_part(parts[name])


def test_part_files_round_trip_outlines(photos, tmp_path):
    p = sorted(photos.glob("*.png"))[0]
    res = api._one((p, api.MeasureOptions(), True))
    arrays = api.encode_part("id", res)
    assert all(a.dtype != object for a in arrays.values())
    import numpy as np
    np.savez(tmp_path / "x.npz", **arrays)
    ident, (row, ks, (polys, refs)) = api.decode_part(tmp_path / "x.npz")
    assert ident == "id" and row["n_kernels"] == res[0]["n_kernels"] and len(ks) == len(res[1])
    assert len(polys) == len(res[2][0]) and all(np.array_equal(a, b) for a, b in zip(polys, res[2][0]))
    assert len(refs) == len(res[2][1]) == 1 and np.array_equal(refs[0], res[2][1][0])
