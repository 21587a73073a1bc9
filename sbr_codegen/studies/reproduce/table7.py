"""Table 7, measured: every controller on the same plant and the same case, instead of the
paper's numbers quoted from other robots. Data only, nothing written.

One row per controller (ESMC, SMC, LQR, ELQR, ...): the metrics of its run on the case that
carries the paper's "Proposed Work" row (case 4: 200 kg, 3 m; ESMC at K_theta = 2, SMC at
K_theta = 50, as the case file sets them), the fraction of a payload grid over
M_R 0-250 kg x L_r 0-3 m where it stays upright, and the same with the wheel voltages
clipped at :data:`SATURATED_V_MAX`. The payload sweeps run in the compiled batches on every
core.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources

import numpy as np

from sbr_codegen.runtime import limits, sim
from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.scenario import Scenario
from sbr_codegen.studies.claims import paper_of
from sbr_codegen.studies.reproduce import boundary, cases
from sbr_codegen.studies.reproduce.cases import CaseResult

CASE = 4  # the case file with the paper's Table 7 numbers ([paper] table7_*)
#: V per wheel: the paper's ESMC needs at most 3.3 V of v_theta (Table 7), i.e. 1.65 V per
#: wheel; a clip at 3.3 V per wheel (6.6 V on v_theta) leaves that run untouched and limits
#: any controller that asks for more than twice what the paper's ESMC does.
SATURATED_V_MAX = 3.3
PAYLOAD_M_R = np.linspace(0.0, 250.0, 6)  # kg: the paper's range (Fig 29's sweep reaches 250)
PAYLOAD_L_R = np.linspace(0.0, 3.0, 4)    # m
PAYLOAD_DURATION = 10.0                   # s per payload run (the case's, if shorter)
#: (metric key of runtime.metrics, label); smaller magnitude is better for each.
METRICS = (("max_abs_theta_after_skip", "max deflection [rad]"),
           ("settling_time", "settling time [s]"),
           ("steady_state_error", "steady-state error [rad]"),
           ("v_theta_initial", "initial control [V]"),
           ("max_abs_v_theta", "maximum control [V]"),
           ("chattering", "chattering [V/s]"))
MODES = ("unsaturated", "saturated")
#: Two values within 5 % (or 1e-9 in their unit: a steady-state error of 1e-22 rad is zero
#: to rounding) are a tie when the report says where ESMC wins.
TIE, FLOOR = 0.05, 1e-9

def _quoted() -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...]]:
    """The paper's Table 7 rows of earlier techniques, as printed (``table7_quoted.tsv``)."""
    folder = resources.files("sbr_codegen.studies.reproduce")
    text = (folder / "table7_quoted.tsv").read_text("utf-8")
    rows = [tuple(line.split("\t")) for line in text.splitlines() if not line.startswith("#")]
    return rows[0], tuple(rows[1:])


#: Its columns and rows (quoted from other robots, other riders: not comparable).
QUOTED_COLUMNS, QUOTED = _quoted()


def _row(m: dict) -> dict:
    return {"fell": m["fell"], "fell_at": m["fell_at"], **{k: m[k] for k, _ in METRICS}}


def payload_held(sc: Scenario, threads: int, progress: Callable | None = None
                 ) -> tuple[dict[str, float], int]:
    """Per controller, the fraction of the payload grid where it stays up (the boundary
    located by bisection along M_R, :func:`~sbr_codegen.studies.reproduce.boundary.locate`),
    and the number of runs that took (``progress`` as :func:`boundary.locate`'s)."""
    short = sc.with_changes(duration=min(PAYLOAD_DURATION, sc.simulation.duration))
    res = boundary.locate(short, PAYLOAD_M_R, PAYLOAD_L_R, {}, threads=threads,
                          progress=progress)
    ctrls = sc.simulation.controllers
    return ({c: float(1.0 - res[f"{c}_fell"].mean()) for c in ctrls},
            sum(int(res[f"{c}_ran"].sum()) for c in ctrls))


def _better(a: float | bool | None, b: float | bool | None, higher: bool) -> bool:
    """``a`` better than ``b`` by more than :data:`TIE` (relative) and :data:`FLOOR`
    (absolute); None (the run fell) is never better."""
    if a is None:
        return False
    if b is None:
        return True
    a, b = (abs(b), abs(a)) if higher else (abs(a), abs(b))
    return b - a > max(TIE * b, FLOOR)


def esmc_standing(rows: dict[str, dict]) -> list[dict]:
    """Per mode and metric (payload included): who beats ESMC, and whether ESMC is best."""
    out = []
    for mode in MODES:
        for key, label in (("payload_held", "payload range held"), *METRICS):
            values = {c: r[mode][key] for c, r in rows.items()}
            better = [c for c, v in values.items()
                      if c != "ESMC" and _better(v, values["ESMC"], key == "payload_held")]
            out.append({"mode": mode, "metric": key, "label": label, "ESMC": values["ESMC"],
                        "better": {c: values[c] for c in better}, "esmc_wins": not better})
    return out


def work(scenarios: dict[int, Scenario]) -> limits.Work:
    """What :func:`measure` runs, estimated before anything runs: each controller's
    saturated run of the carrying case and its two payload sweeps."""
    if CASE not in scenarios:
        return limits.NOTHING
    sc = scenarios[CASE]
    short = sc.with_changes(duration=min(PAYLOAD_DURATION, sc.simulation.duration))
    payload = limits.grid(short, PAYLOAD_M_R.size * PAYLOAD_L_R.size, "a payload sweep")
    return limits.combine("Table 7", limits.runs(sc, len(sc.simulation.controllers), kept=1),
                          payload, payload)


@dataclass
class Runs:
    """What Table 7 runs beyond the case itself: per mode (:data:`MODES`) and controller
    the fraction of the payload grid held, the number of payload runs that took, and each
    controller's metrics on the case with saturated voltages."""

    held: dict[str, dict[str, float]]
    payload_runs: int
    saturated: dict[str, dict]


def run(scenarios: dict[int, Scenario], threads: int | None = None,
        progress: Callable | None = None) -> Runs | None:
    """The payload ranges and the saturated runs (they need no case result, so they can
    run beside the cases); None when the carrying case is not in ``scenarios``.
    ``progress(runs_done, runs_at_most)`` is called after each round of a payload sweep
    (:func:`boundary.locate`'s counts) and after each saturated run (counted over the
    controllers); it may raise to stop."""
    if CASE not in scenarios:
        return None
    sc = scenarios[CASE]
    threads = threads or os.cpu_count() or 1
    saturated = sc.with_changes(saturation=True, v_max=SATURATED_V_MAX)
    located = {"unsaturated": payload_held(sc, threads, progress),
               "saturated": payload_held(saturated, threads, progress)}
    metrics = {}
    ctrls = sc.simulation.controllers
    for done, c in enumerate(ctrls, 1):
        metrics[c] = cases.controller_metrics(sim.simulate(saturated, c), saturated)
        if progress:
            progress(done, len(ctrls))
    return Runs({mode: fractions for mode, (fractions, _) in located.items()},
                sum(n for _, n in located.values()), metrics)


def measure(scenarios: dict[int, Scenario], results: dict[int, CaseResult],
            threads: int | None = None, runs: Runs | None = None) -> dict | None:
    """Table 7 from the case runs already in ``results`` (unsaturated) plus the saturated
    runs and the payload sweeps (``runs``, or :func:`run` now); None when the carrying
    case did not run."""
    if CASE not in scenarios:
        return None
    sc = scenarios[CASE]
    runs = runs or run(scenarios, threads)
    rows = {c: {"unsaturated": {**_row(results[CASE].metrics[c]),
                                "payload_held": runs.held["unsaturated"][c]},
                "saturated": {**_row(runs.saturated[c]),
                              "payload_held": runs.held["saturated"][c]}}
            for c in sc.simulation.controllers}
    return {"case": CASE, "rider": {"M_R": sc.rider.M_R, "L_r": sc.rider.L_r},
            "K_theta": {c: float(g[REGISTRY[c].gain_names.index("K_theta")])
                        for c, g in sc.gains.items() if "K_theta" in REGISTRY[c].gain_names},
            "v_max_saturated": SATURATED_V_MAX,
            "payload_grid": {"M_R": PAYLOAD_M_R.tolist(), "L_r": PAYLOAD_L_R.tolist(),
                             "duration": min(PAYLOAD_DURATION, sc.simulation.duration),
                             "runs": runs.payload_runs},
            "rows": rows, "esmc_standing": esmc_standing(rows) if "ESMC" in rows else [],
            "paper_proposed": {**{name: p for name, p, _ in cases.table7_row(sc, results[CASE])},
                               "undershoot [rad]": paper_of(sc).table7_undershoot},
            "quoted": QUOTED}
