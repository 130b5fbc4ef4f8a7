"""Fixtures: kernel tables and DEM folders built from known numbers (pipelines.synthetic)."""
from __future__ import annotations

import pytest

from pipelines import synthetic as S


@pytest.fixture(scope="session")
def whole():
    return S.whole_kernels(400, seed=0)


@pytest.fixture
def folders(tmp_path, whole):
    """before (whole kernels), abraded, fragmented, small after sets and a DEM sweep."""
    d = {
        "before": S.write_kernel_folder(tmp_path / "before", whole),
        "abraded": S.write_kernel_folder(tmp_path / "abraded", S.abraded(whole, 0.4)),
        "fragmented": S.write_kernel_folder(tmp_path / "fragmented", S.fragmented(whole, 0.25)),
        "small": S.write_kernel_folder(tmp_path / "small", S.abraded(S.whole_kernels(30, seed=5), 0.4)),
        "sweep": S.write_dem_sweep(tmp_path / "sweep"),
        "tmp": tmp_path,
    }
    return d
