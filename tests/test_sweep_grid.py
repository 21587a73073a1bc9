"""The grid of a sweep (``studies/sweep.py``): maps come back [M_R][L_r] whatever the
batching, progress is reported per batch, the size is refused before anything runs, and
the stability boundary is read off a map (constructed here, so the answer is known)."""

import re

import numpy as np
import pytest

from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import ScenarioError, load_case
from sbr_codegen.studies.reproduce import sweep


def test_boundary_is_the_smallest_fallen_mass_per_length():
    mr, lr = np.array([0.0, 100.0, 200.0]), np.array([0.5, 1.5, 3.0])
    fell = np.array([[False, False, False],
                     [False, False, True],
                     [False, True, True]])
    assert sweep.stability_boundary(mr, lr, fell) == {"0.5": None, "1.5": 200.0, "3": 100.0}


def test_maps_are_indexed_m_r_then_l_r_across_batches():
    """17 x 16 = 272 points: two batches of at most 256. Each point's final estimates are
    those of its own run (at 10 ms the EKF has barely moved, but every point differs)."""
    sc = load_case(4).with_changes(duration=0.01)
    mr, lr = np.linspace(0.0, 250.0, 17), np.linspace(0.5, 3.0, 16)
    calls = []
    res = sweep.sweep(sc, mr, lr, {"ESMC": 2.0}, threads=2,
                      progress=lambda done, total: calls.append((done, total)))
    assert sweep.BATCH == 256 and calls == [(256, 272), (272, 272)]
    assert res["ESMC_M_R_hat"].shape == res["SMC_fell"].shape == (17, 16)
    gains = sc.gains["ESMC"].copy()
    gains[0] = 2.0
    for i, j in ((0, 0), (16, 15), (3, 11), (15, 2)):  # first, last, each batch
        (s,) = sim.simulate_batch([sim.prepare(sc.with_changes(M_R=mr[i], L_r=lr[j]), "ESMC",
                                               gains=gains)], 1)
        assert res["ESMC_M_R_hat"][i, j] == s["M_R_hat"], (i, j)
        assert res["ESMC_L_r_hat"][i, j] == s["L_r_hat"], (i, j)
    assert not res["SMC_fell"].any() and np.isnan(res["SMC_fell_at"]).all()


def test_a_grid_beyond_the_limit_is_refused_before_it_runs():
    """Case 1 runs 60 s at 1 kHz (6e4 periods), both controllers at every point."""
    sc = load_case(1).with_changes(max_grid_points=5)
    with pytest.raises(ScenarioError, match=re.escape(
            f"{sc.source}: a 2 x 3 grid (6 points x 2 controllers, 6e+04 periods each) would "
            "take 6 grid points (limit 5, [limits] max_grid_points); use a smaller grid")):
        sweep.sweep(sc, np.array([0.0, 1.0]), np.array([1.0, 2.0, 3.0]), {})


def test_no_scheduler_and_no_workers_is_no_client():
    with sweep.dask_client(None, None) as client:
        assert client is None
