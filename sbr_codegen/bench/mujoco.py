"""The MuJoCo twin in `sbr-codegen bench`: µs per controller period beside the generated
plant, and the timestep study that gives the reason for ``[mujoco] timestep``.

Timing: CPU time of whole compiled runs (ESMC, case 1), best of ``reps``, the generated
plant and MuJoCo alternating in the same process. The timestep study runs case 1's ESMC
and SMC at each candidate step against a reference (:data:`REFERENCE`) and sets the error
beside the difference the crosscheck measures (MuJoCo against the Lagrangian-relative
model, at the reference step): a step is fine enough when its error is well below it.
"""

from __future__ import annotations

import time

import numpy as np

from sbr_codegen.runtime import sim
from sbr_codegen.runtime.plants import engine_missing
from sbr_codegen.runtime.scenario import Scenario, load_case

#: The reference: MuJoCo's RK4 at a quarter of the default step (RK4 at 1 ms already agrees
#: with implicitfast at 1/8 ms to within the latter's own error).
REFERENCE = ("RK4", 0.00025)  # integrator, s
CANDIDATES = (("implicitfast", 0.001), ("implicitfast", 0.0005), ("implicitfast", 0.00025),
              ("RK4", 0.001), ("Euler", 0.001))


def cpu_us_per_period(sc: Scenario, reps: int) -> float:
    """µs of CPU per controller period of a whole compiled ESMC run of ``sc``, best of
    ``reps``."""
    best = float("inf")
    for _ in range(reps):
        t0 = time.process_time()
        sim.simulate(sc, "ESMC")
        best = min(best, time.process_time() - t0)
    return best / sc.n_steps * 1e6


def us_per_period(reps: int, duration: float) -> dict[str, float]:
    """µs of CPU per controller period (ESMC with the EKF, case 1) on each plant."""
    sc = load_case(1).with_changes(duration=duration)
    plants = {"generated_paper": sc, "mujoco": sc.with_changes(model="mujoco")}
    for s in plants.values():
        sim.simulate(s.with_changes(duration=s.simulation.Ts), "ESMC")  # build, warm up
    best = dict.fromkeys(plants, float("inf"))
    for _ in range(reps):  # alternate, so both see the same machine load
        for name, s in plants.items():
            best[name] = min(best[name], cpu_us_per_period(s, 1))
    return best


def _error(run: sim.Run, ref: sim.Run) -> dict:
    n = min(len(run.x), len(ref.x))
    return {"theta_p_error_max": float(np.abs(run.x[:n, 0] - ref.x[:n, 0]).max()),
            "fell_at": run.fell_at, "reference_fell_at": ref.fell_at,
            "estimate_error_end": np.abs(run.estimate[-1] - ref.estimate[-1]).tolist()}


def timestep_study(duration: float, reps: int = 1) -> dict:
    """Errors of each candidate (integrator, step) against the reference step, case 1."""
    sc = load_case(1).with_changes(model="mujoco", duration=duration)
    ref_sc = sc.with_changes(integrator=REFERENCE[0], timestep=REFERENCE[1])
    pair = sc.simulation.controllers  # case 1's: ESMC and SMC
    ref = {c: sim.simulate(ref_sc, c) for c in pair}
    planar = sim.simulate(sc.with_changes(model="lagrangian_relative"), "ESMC")
    n = min(len(planar.x), len(ref["ESMC"].x))
    model_difference = float(np.abs(planar.x[:n, 0] - ref["ESMC"].x[:n, 0]).max())
    rows = []
    for integrator, step in CANDIDATES:
        s = sc.with_changes(integrator=integrator, timestep=step)
        row = {"integrator": integrator, "timestep": step,
               "us_per_period": cpu_us_per_period(s, reps)}
        row.update({c: _error(sim.simulate(s, c), ref[c]) for c in pair})
        row["ESMC_error_over_model_difference"] = \
            row["ESMC"]["theta_p_error_max"] / model_difference
        rows.append(row)
    default = load_case(1).mujoco
    return {"case": 1, "duration": duration, "reference": list(REFERENCE),
            "model_difference_theta_p": model_difference,
            "default": {"integrator": default.integrator, "timestep": default.timestep},
            "candidates": rows}


def mujoco_figures(reps: int, quick: bool) -> dict | None:
    """The ``"mujoco"`` entry of the bench, or None (with the reason) without the extra."""
    why = engine_missing("mujoco")
    if why:
        return {"missing": why}
    return {"us_per_period": us_per_period(reps, 2.0 if quick else 20.0),
            "timestep_study": timestep_study(1.0 if quick else 10.0)}
