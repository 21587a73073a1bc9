"""Benchmark figures per controller (`sbr-codegen bench`): µs per closed-loop step of the
compiled rollout and sweep throughput, for every controller of the manifest.

Timed on case 4 (200 kg, 3 m), where every controller stays up, so every run has the same
number of steps; each loop runs the plant RK4 substeps, the controller's generated law and
the EKF (the EKF runs for every controller; only the E-variants use its estimate). The
designs (LQR's gain, ELQR's table) are made before timing: they are per process, not per
step.
"""

from __future__ import annotations

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.timing import best_of

CASE = 4


def controller_figures(reps: int, quick: bool) -> dict:
    """``us_per_step_by_controller`` and ``sweep_runs_per_second_by_controller`` (2 threads,
    10 s runs over random riders in 0-250 kg, 0-3 m; 2 s runs when ``quick``)."""
    sc = load_case(CASE)
    long = sc.with_changes(duration=5.0 if quick else 20.0)
    short = sc.with_changes(duration=2.0 if quick else 10.0)
    shared = sim.run_signals(short)
    rng = np.random.default_rng(0)
    riders = list(zip(rng.uniform(0, 250, 40 if quick else 200), rng.uniform(0, 3, 40 if quick
                                                                        else 200), strict=True))
    us, rps = {}, {}
    for c in REGISTRY:
        sim.simulate(long.with_changes(duration=0.01), c)  # designs (cached) and warm-up
        us[c] = best_of(lambda c=c: sim.simulate(long, c), reps) / long.n_steps * 1e6
        preps = [sim.prepare(short, c, p_plant=g.params(M_R=m, L_r=l), signals=shared)
                 for m, l in riders]
        rps[c] = len(preps) / best_of(lambda p=preps: sim.simulate_batch(p, 2), reps)
    return {"us_per_step_by_controller": us, "sweep_runs_per_second_by_controller": rps,
            "controllers_case": CASE}
