"""Substeps of the paper_inductance plant: ``[inductance] step_per_tau`` and ``min_substeps``.

The currents relax in tau = L_i / r, so a plant substep must resolve tau when the
inductance is small (the step_per_tau rule) and the mechanics with the currents when it is
large (the min_substeps floor). For each case (the upper limit, cases 1-4), controller and
inductance of :data:`TAU_OVER_TS` (tau from a tenth of Ts to a hundred Ts), the run at each
pair (step_per_tau, min_substeps) of the grid is compared with the same run at
:data:`REFERENCE` by the errors and the tolerance of :mod:`sbr_codegen.bench.convergence`
(theta_P within 1e-9 rad all along the run, the estimates within 1e-9 of the nominal
rider at its end, the same fall). ``defaults.toml`` uses the pair within tolerance on
every run with the fewest substeps summed over the inductances (its comment gives the
measurement; ``tests/test_inductance_plant.py`` runs a small grid of it).

Nothing is written here; the result is plain data (strict JSON).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from itertools import product

from sbr_codegen.bench.convergence import ERROR_KEYS, run_errors, within_tolerance
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.manifest import PARAM_NAMES
from sbr_codegen.runtime.plants import inductance
from sbr_codegen.runtime.scenario import Scenario, load_case

MODEL = inductance.MODEL
STEPS_PER_TAU = (0.5, 0.25, 0.125, 0.0625)
MIN_SUBSTEPS = (1, 2, 4, 8)
#: The reference runs: a substep of at most tau / 64 and at least 64 per Ts.
REFERENCE = {"step_per_tau": 1 / 64, "min_substeps": 64}
#: tau / Ts of the inductances compared: L_i = r Ts times these.
TAU_OVER_TS = (0.1, 1.0, 10.0, 100.0)
CASES = (1, 2, 3, 4)
CONTROLLERS = ("ESMC", "SMC", "LQR", "ELQR")
_R = PARAM_NAMES.index("r")


def inductances(sc: Scenario, tau_over_ts=TAU_OVER_TS) -> list[float]:
    """The L_i [H] whose tau = L_i / r is each multiple of the scenario's Ts."""
    return [float(k * sc.simulation.Ts * sc.plant_params()[_R]) for k in tau_over_ts]


def _pairs(steps_per_tau, min_substeps) -> list[tuple[float, int]]:
    return list(product(steps_per_tau, min_substeps))


def convergence_study(scenarios: list[Scenario] | None = None, controllers=CONTROLLERS,
                      tau_over_ts=TAU_OVER_TS, steps_per_tau=STEPS_PER_TAU,
                      min_substeps=MIN_SUBSTEPS, n_threads: int | None = None) -> dict:
    """The inductance plant's substep table over ``scenarios`` (default: cases 1-4).

    Parameters
    ----------
    scenarios : list of Scenario, optional
        The scenarios (each run on the paper_inductance plant).
    controllers : tuple of str, optional
        The controllers run in each.
    tau_over_ts : tuple of float, optional
        The inductances, as tau / Ts.
    steps_per_tau, min_substeps : tuple, optional
        The grid of the two settings.
    n_threads : int, optional
        Threads (default: every core; ctypes releases the GIL during a rollout).

    Returns
    -------
    dict
        ``rows`` (one per run and pair), ``worst`` (per pair: the largest errors, whether
        all pass, the substeps per Ts at each inductance) and ``fewest_within_tolerance``.
    """
    scenarios = scenarios or [load_case(n) for n in CASES]
    groups = [(sc, c, L) for sc in scenarios for c in controllers
              for L in inductances(sc, tau_over_ts)]
    pairs = _pairs(steps_per_tau, min_substeps)

    def group_rows(group) -> list[dict]:  # one reference run, then each pair against it
        sc, controller, L_i = group
        base = sc.with_changes(model=MODEL).with_robot(L_i=L_i)
        ref = sim.simulate(base.with_changes(**REFERENCE), controller)
        rows = []
        for k, n in pairs:
            run_sc = base.with_changes(step_per_tau=k, min_substeps=n)
            rows.append({"case": sc.case.number, "scenario": sc.name, "controller": controller,
                         "L_i": L_i, "step_per_tau": k, "min_substeps": n,
                         "substeps": inductance.steps_per_period(run_sc),
                         **run_errors(sim.simulate(run_sc, controller), ref)})
        return rows

    with ThreadPoolExecutor(n_threads or os.cpu_count() or 1) as pool:
        rows = [row for part in pool.map(group_rows, groups) for row in part]
    worst = {}
    for k, n in pairs:
        mine = [r for r in rows if (r["step_per_tau"], r["min_substeps"]) == (k, n)]
        by_L = {str(r["L_i"]): r["substeps"] for r in mine}
        worst[f"{k:g}/{n}"] = {
            "step_per_tau": k, "min_substeps": n,
            **{key: max(r[key] for r in mine) for key in ERROR_KEYS},
            "same_fall": all(r["same_fall"] for r in mine),
            "within_tolerance": all(within_tolerance(r) for r in mine),
            "substeps_by_L_i": by_L, "substeps_total": sum(by_L.values())}
    passing = [w for w in worst.values() if w["within_tolerance"]]
    best = min(passing, key=lambda w: (w["substeps_total"], -w["step_per_tau"]), default=None)
    return {"reference": REFERENCE, "tau_over_ts": list(tau_over_ts),
            "controllers": list(controllers), "worst": worst,
            "fewest_within_tolerance": None if best is None else
            {"step_per_tau": best["step_per_tau"], "min_substeps": best["min_substeps"]},
            "rows": rows}
