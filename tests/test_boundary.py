"""The boundary by bisection (studies/reproduce/boundary.py): the bracketing itself on every
map it assumes, and agreement with the full grid on the grids `reproduce` locates it on."""

import itertools
import math

import numpy as np
import pytest

from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.claims import FIG29, paper_of
from sbr_codegen.studies.reproduce import boundary, sweep, table7


def _one_change_lines(n: int) -> list[np.ndarray]:
    """Every line of n outcomes that changes at most once (both directions)."""
    steps = [np.arange(n) >= k for k in range(n + 1)]
    return [*steps, *(~s for s in steps[1:-1])]


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 12])
def test_bisection_finds_every_map_with_one_change_per_line(n, monkeypatch):
    """A fake batch (the outcome read off a known map) for every combination of lines:
    the located map is the map, each run is one of the map's points, at most max_runs."""
    mr, lr = np.linspace(0.0, 250.0, n), np.array([0.0, 1.5, 3.0])
    sc = load_case(1).with_changes(duration=0.01, controllers=["SMC", "ESMC"])
    lines, rng = _one_change_lines(n), np.random.default_rng(n)  # seeded
    combos = [*itertools.product(range(len(lines)), repeat=len(lr))] if n <= 3 else \
        rng.integers(len(lines), size=(150, len(lr)))  # every map, or 150 at random
    for combo in combos:
        truth = np.column_stack([lines[i] for i in combo])
        calls, seen, shared = [], [], []

        def fake(scenario, runs, k_theta, threads, signals=None, truth=truth, calls=calls,
                 shared=shared):
            assert scenario is sc and k_theta == {"SMC": 3.0} and threads == 5
            assert signals is not None
            shared.append(signals)
            calls.extend(runs)
            fell = np.array([truth[np.flatnonzero(mr == m)[0], np.flatnonzero(lr == l)[0]]
                             ^ (c == "ESMC") for c, m, l in runs])  # ESMC: the opposite
            return {k: fell if k == "fell" else np.where(fell, 1.0, 2.0) for k in sweep.KEYS}

        monkeypatch.setattr(boundary, "run_runs", fake)
        res = boundary.locate(sc, mr, lr, {"SMC": 3.0}, threads=5,
                              progress=lambda *a, seen=seen: seen.append(a))
        assert np.array_equal(res["SMC_fell"], truth) and np.array_equal(res["ESMC_fell"], ~truth)
        assert [d for d, _ in seen] == sorted({d for d, _ in seen}) and seen[-1][0] == len(calls)
        assert {m for _, m in seen} == {2 * boundary.max_runs(n, len(lr))}  # two controllers
        assert len(seen) <= 1 + math.ceil(math.log2(max(n - 1, 1)))  # rounds: ends, halvings
        assert all(s is shared[0] for s in shared)  # one copy of the input signals
        assert res["SMC_fell"].dtype == bool and res["SMC_ran"].dtype == bool
        assert len(calls) == len(set(calls)) == res["SMC_ran"].sum() + res["ESMC_ran"].sum()
        for c, fell in (("SMC", truth), ("ESMC", ~truth)):  # no point run twice, at most
            ran = res[f"{c}_ran"]
            assert ran.sum() <= boundary.max_runs(n, len(lr))
            assert np.array_equal(res[f"{c}_fell_at"][ran], np.where(fell[ran], 1.0, 2.0))
            assert np.isnan(res[f"{c}_fell_at"][~ran]).all()  # known only where run


def test_max_runs_is_fewer_than_the_grid_beyond_four_points():
    assert boundary.max_runs(12, 8) == 8 * 6  # both ends + ceil(log2(11)) = 4 steps
    assert boundary.max_runs(9, 1) == 5 and boundary.max_runs(10, 1) == 6  # log2(8), log2(9)
    assert [boundary.max_runs(n, 1) for n in range(1, 6)] == [1, 2, 3, 4, 4]
    assert boundary.max_runs(2, 5) == 10 and boundary.max_runs(1, 3) == 3


def _agrees_with_the_full_grid(sc, mr, lr, k_theta) -> dict:
    full = sweep.sweep(sc, mr, lr, k_theta)
    located = boundary.locate(sc, mr, lr, k_theta, threads=2)
    for c in sc.simulation.controllers:
        assert np.array_equal(located[f"{c}_fell"], full[f"{c}_fell"]), c
        ran = located[f"{c}_ran"]
        for key in sweep.KEYS:  # the runs made are the grid's runs, to the bit
            np.testing.assert_array_equal(located[f"{c}_{key}"][ran], full[f"{c}_{key}"][ran])
    return located


def test_fig29_boundary_equals_the_full_grid():
    """The assumption (one change along each M_R line) holds on Fig 29's grid at its
    duration: the bisection gives the full grid's map with a third of its runs."""
    sc = load_case(FIG29.case).with_changes(duration=FIG29.duration)
    mr, lr = FIG29.axes(paper_of(sc))
    k = {c: float(sc.gains[c][0]) for c in sc.simulation.controllers}
    located = _agrees_with_the_full_grid(sc, mr, lr, k)
    assert located["SMC_fell"].any() and not located["SMC_fell"].all()  # a boundary to find
    assert located["SMC_ran"].sum() + located["ESMC_ran"].sum() <= 2 * mr.size * lr.size / 3


@pytest.mark.parametrize("saturated", [False, True])
def test_table7_payload_boundary_equals_the_full_grid(saturated):
    sc = load_case(table7.CASE)
    sc = sc.with_changes(controllers=[c for c, k in REGISTRY.items()
                                      if k.designed or c in sc.gains],
                         duration=table7.PAYLOAD_DURATION)
    if saturated:
        sc = sc.with_changes(saturation=True, v_max=table7.SATURATED_V_MAX)
    _agrees_with_the_full_grid(sc, table7.PAYLOAD_M_R, table7.PAYLOAD_L_R, {})
