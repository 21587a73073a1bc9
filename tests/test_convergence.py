"""The substep convergence study measures discretisation error, and the defaults pass it."""

import json

import numpy as np

from sbr_codegen.bench.convergence import SETTINGS, convergence_study
from sbr_codegen.runtime.scenario import load_case


def test_plant_error_falls_with_the_fourth_power_of_the_step():
    """At a coarse Ts (8 ms) RK4's order shows: halving the step divides the error by ~16.
    (At 4 ms the EKF's error at 4 substeps, 1e-16 rad, is at the closed loop's rounding
    floor, 1.4e-16 rad between the same run at 64 and 128 substeps, so that ratio measured
    rounding; at 8 ms every error compared is at least 10x the floor: 3e-13, 2e-14,
    1.4e-15 rad for the EKF, ratios 16 and 14.)"""
    sc = load_case(1).with_changes(duration=2.0, Ts=0.008)
    res = convergence_study([sc], counts=(1, 2, 4))
    for setting in SETTINGS:
        err = [res["worst"][setting][n]["theta_p_error_max"] for n in ("1", "2", "4")]
        ratios = np.array(err[:-1]) / np.array(err[1:])
        assert ((10 < ratios) & (ratios < 25)).all(), (setting, err)
    json.dumps(res, allow_nan=False)  # strict JSON


def test_defaults_are_the_smallest_counts_within_tolerance():
    """defaults.toml's counts pass on all seven cases (case 1 over 8 s: its SMC falls at
    6.9 s; the others over 2 s; `bench` runs the full 60 s)."""
    scenarios = [load_case(n).with_changes(duration=8.0 if n == 1 else 2.0) for n in range(1, 8)]
    defaults = {s: getattr(scenarios[0].simulation, s) for s in SETTINGS}
    res = convergence_study(scenarios, counts=tuple(range(1, max(defaults.values()) + 1)))
    assert res["smallest_within_tolerance"] == defaults
    assert any(r["theta_p_error_max"] > 0 for r in res["rows"])  # runs differ from references
    assert any(r["fell_at"] is not None for r in res["rows"])      # a fall is compared too
