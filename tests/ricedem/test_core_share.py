"""Runs that share the cores: the fair share, stale markers, and a thread change mid-run."""
import os
import subprocess
import sys

import numba
import numpy as np
import pytest

from ricemill.cores import CoreShare


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_fair_share_counts_live_runs_only(tmp_path):
    (tmp_path / f"{os.getppid()}.run").write_text("")          # another live run
    (tmp_path / f"{_dead_pid()}.run").write_text("")           # a run killed without cleaning up
    with CoreShare(cores=2, folder=tmp_path, every_s=0.0) as share:
        assert share.running() == 2
        assert share.threads() == 1
        assert len(list(tmp_path.glob("*.run"))) == 2          # the stale marker is gone
        (tmp_path / f"{os.getppid()}.run").unlink()            # the other run ends
        assert share.threads() == 2
    assert not list(tmp_path.glob("*.run"))                    # ours is removed on exit


def test_unwritable_folder_runs_as_if_alone(tmp_path):
    f = tmp_path / "a-file"
    f.write_text("")
    with CoreShare(cores=4, folder=f / "sub") as share:
        assert share.threads() == 4


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 threads")
def test_thread_change_mid_run_changes_no_number():
    from ricedem import Simulation
    from ricedem.testing import EFF
    from tests.ricedem.test_engine_core import _bed
    a = Simulation(_bed(EFF), threads=2)
    a.step(120)
    b = Simulation(_bed(EFF), threads=2)
    b.step(60)
    b.set_threads(1)
    assert numba.get_num_threads() == 1
    b.step(60)
    assert np.array_equal(a.bpos, b.bpos) and np.array_equal(a.bomega, b.bomega)
