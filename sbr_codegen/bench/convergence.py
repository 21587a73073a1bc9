"""Substep convergence: how many RK4 substeps per Ts the plant and the EKF prediction need.

For each case and controller, the closed-loop run with n substeps of one setting
(``substeps``: the plant; ``ekf_substeps``: the EKF prediction; the other at its
default) is compared with the same run at REFERENCE_SUBSTEPS: the theta_P error at the
end of the run (60 s, or the step it fell at) and the largest along it, the largest
state error at the end, the errors of the estimates (M_R, L_r) at the end relative to
the nominal rider (80 kg, 1.8 m; the true M_R may be 0), and whether both runs fall at
the same step. A count is *within tolerance* when, on every case and controller, the
falls agree, the theta_P error stays below TOLERANCE_THETA_P all along the run and the
estimates end within TOLERANCE_ESTIMATE of the reference's. ``defaults.toml`` uses the
smallest such count (``tests/test_convergence.py`` checks it; ``bench`` prints the table).

Nothing is written here; the result is plain data (strict JSON: floats, ints, bools).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import Scenario, case_numbers, load_case

COUNTS = (1, 2, 4, 8)
REFERENCE_SUBSTEPS = 64
SETTINGS = ("substeps", "ekf_substeps")
TOLERANCE_THETA_P = 1e-9   # rad: 5e-6 of the paper's peak deflection (1.9e-4 rad, Table 7)
TOLERANCE_ESTIMATE = 1e-9  # of the nominal M_R, L_r: far below any digit the report prints
ERROR_KEYS = ("theta_p_error_end", "theta_p_error_max", "state_error_end",
              "M_R_hat_error_end", "L_r_hat_error_end")
_NOMINAL_RIDER = g.NOMINAL[list(g.ESTIMATED_INDEX)]


def run_errors(run: sim.Run, ref: sim.Run) -> dict:
    """Errors of ``run`` against ``ref`` (the same run with finer substeps)."""
    n = min(len(run.x), len(ref.x))
    est = np.abs(run.estimate[n - 1] - ref.estimate[n - 1]) / _NOMINAL_RIDER
    return {"theta_p_error_end": float(abs(run.x[n - 1, 0] - ref.x[n - 1, 0])),
            "theta_p_error_max": float(np.abs(run.x[:n, 0] - ref.x[:n, 0]).max()),
            "state_error_end": float(np.abs(run.x[n - 1] - ref.x[n - 1]).max()),
            "M_R_hat_error_end": float(est[0]), "L_r_hat_error_end": float(est[1]),
            "same_fall": run.fell_at == ref.fell_at, "fell_at": ref.fell_at}


def within_tolerance(row: dict) -> bool:
    return (row["same_fall"] and row["theta_p_error_max"] <= TOLERANCE_THETA_P
            and max(row["M_R_hat_error_end"], row["L_r_hat_error_end"]) <= TOLERANCE_ESTIMATE)


def _worst(rows: list[dict]) -> dict:
    """The largest of each error over ``rows``, and whether all of them pass."""
    return {**{k: max(r[k] for r in rows) for k in ERROR_KEYS},
            "same_fall": all(r["same_fall"] for r in rows),
            "within_tolerance": all(within_tolerance(r) for r in rows)}


def convergence_study(scenarios: list[Scenario] | None = None, counts=COUNTS,
                      n_threads: int | None = None) -> dict:
    """The convergence table of both settings over ``scenarios`` (default: cases 1-7).

    The runs go through the compiled rollout on ``n_threads`` threads (default: every
    core; ctypes releases the GIL during the rollout).
    """
    scenarios = scenarios or [load_case(n) for n in case_numbers()]
    groups = [(setting, i, c) for setting in SETTINGS for i in range(len(scenarios))
              for c in scenarios[i].simulation.controllers]

    def group_rows(group) -> list[dict]:  # one reference run, then each count against it
        setting, i, controller = group
        sc = scenarios[i]
        ref = sim.simulate(sc.with_changes(**{setting: REFERENCE_SUBSTEPS}), controller)
        return [{"setting": setting, "case": sc.case.number, "scenario": sc.name,
                 "controller": controller, "substeps": n, "duration": sc.simulation.duration,
                 **run_errors(sim.simulate(sc.with_changes(**{setting: n}), controller), ref)}
                for n in counts]

    with ThreadPoolExecutor(n_threads or os.cpu_count() or 1) as pool:
        rows = [row for part in pool.map(group_rows, groups) for row in part]
    worst = {s: {str(n): _worst([r for r in rows if (r["setting"], r["substeps"]) == (s, n)])
                 for n in counts} for s in SETTINGS}
    smallest = {s: next((n for n in counts if worst[s][str(n)]["within_tolerance"]), None)
                for s in SETTINGS}
    return {"reference_substeps": REFERENCE_SUBSTEPS, "counts": list(counts),
            "tolerance": {"theta_p_rad": TOLERANCE_THETA_P,
                          "estimate_of_nominal": TOLERANCE_ESTIMATE},
            "worst": worst, "smallest_within_tolerance": smallest, "rows": rows}
