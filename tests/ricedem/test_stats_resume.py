"""The contact statistics across a checkpoint: a checkpoint in the middle of a chunk must not
cut it short, and a restart from the saved state (ricedem.mill.state, the file `--resume`
reads) must continue every statistic, residence passes included, exactly."""
import numpy as np
import pytest

from ricedem.mill import state as state_file
from ricedem.stats import ContactStatistics, Regions

N_GRAINS = 4
N_SAMPLES = 240                      # 4.8 chunks of 50 samples


def _stats():
    return ContactStatistics(Regions(z0=0.0, dz=0.25, n=4, apothem=1.0), ["screen"], N_GRAINS, 1e-3,
                             particle_volume=1e-3, region_volume=[0.5] * 4)


def _sample(st, k):
    """Sample k of a scripted run: grain g rises through the chamber (z from -0.2 to 1.2) with
    period 40 + 7 g samples and always touches the screen and grain (g + 1) % 4."""
    g = np.arange(N_GRAINS)
    z = -0.2 + 1.4 * ((k / (40 + 7 * g)) % 1.0)
    pos = np.column_stack([np.zeros(N_GRAINS), np.zeros(N_GRAINS), z])
    fn = 0.01 * (1 + np.sin(0.1 * k + g))
    st.add_sample(1e-3 * k, np.r_[g, g], np.r_[(g + 1) % N_GRAINS, -np.ones(N_GRAINS, int)],
                  np.r_[-np.ones(N_GRAINS, int), np.zeros(N_GRAINS, int)], np.vstack([pos, pos]),
                  np.r_[fn, 2 * fn], np.full(2 * N_GRAINS, 0.1), np.full(2 * N_GRAINS, 0.05),
                  normal=np.tile([1.0, 0.0, 0.0], (2 * N_GRAINS, 1)), grain_pos=pos, grain_ids=g,
                  new=np.zeros(2 * N_GRAINS, bool))


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], dict):
            _same(a[k], b[k])
        else:
            np.testing.assert_array_equal(np.asarray(a[k]), np.asarray(b[k]), err_msg=k)


def _uninterrupted():
    st = _stats()
    for k in range(N_SAMPLES):
        _sample(st, k)
    return st


def test_a_checkpoint_inside_a_chunk_does_not_cut_it():
    whole = _uninterrupted()
    st = _stats()
    for k in range(N_SAMPLES):
        _sample(st, k)
        if k in (30, 75, 160):                  # checkpoints in the middle of chunks 0, 1 and 3
            st.state_dict()
    a, b = whole.result(n_blocks=4), st.result(n_blocks=4)
    assert b["grain_chunk_presence"].shape == (4, N_GRAINS)        # four full chunks of 50 samples
    _same(a, b)


def test_resume_from_the_state_file_continues_every_statistic(tmp_path):
    whole = _uninterrupted()
    first = _stats()
    for k in range(130):                        # the checkpoint falls inside the third chunk
        _sample(first, k)
    path = state_file.save(tmp_path / state_file.STATE_FILE, t=0.13, step=130, stats=first.state_dict(),
                           timeseries=[], next_ts=0.0, profile_exact=[])
    resumed = _stats()
    resumed.load_state_dict(state_file.load(path)["stats"])
    for k in range(130, N_SAMPLES):
        _sample(resumed, k)
    _same(whole.result(n_blocks=4), resumed.result(n_blocks=4))
    r, w = resumed.residence(), whole.residence()
    assert w["n_passes"] > 4 and r["n_passes"] == w["n_passes"]
    np.testing.assert_array_equal(r["times_s"], w["times_s"])
    assert r["n_returned_below"] == w["n_returned_below"]


def test_an_older_state_file_is_refused_with_its_version(tmp_path):
    st = _stats()
    for k in range(10):
        _sample(st, k)
    path = state_file.save(tmp_path / state_file.STATE_FILE, t=0.01, step=10, stats=st.state_dict(),
                           timeseries=[], next_ts=0.0, profile_exact=[])
    import json
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    meta["version"] = 2
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    with pytest.raises(state_file.StateFileError, match="state format version 2, this ricedem reads 3"):
        state_file.load(path)
