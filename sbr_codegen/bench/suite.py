"""Speed and memory, measured side by side in one process (`sbr-codegen bench`).

Everything is timed here, on this machine, now (best of a few repetitions); targets are
returned as ratios (measured / target), never asserted. Baselines: the plain-NumPy closed
loop (:mod:`sbr_codegen.baselines.numpy_loop`) and the per-step Python loop over the
generated functions (:mod:`sbr_codegen.baselines.per_step`).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from datetime import date

import numpy as np

from sbr_codegen.baselines import numpy_loop, per_step
from sbr_codegen.bench import call_costs, face_costs, firmware
from sbr_codegen.bench.controllers import controller_figures
from sbr_codegen.bench.convergence import convergence_study
from sbr_codegen.bench.mujoco import mujoco_figures
from sbr_codegen.bench.sensors import TARGET_RATIO, sensor_figures
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import case_numbers, load_case
from sbr_codegen.timing import best_of, machine

TARGETS = {"rollout_us_per_step": 1.0, "reproduce_seconds": 2.0, "reproduce_wall_seconds": 5.0,
           "speedup_vs_baseline": 100.0, "sweep_10000x10s_seconds": 120.0,
           "regenerate_seconds": 30.0, "derive_and_check_seconds": 20.0,
           "mujoco_us_per_period": 10.0, "imu_encoders_period_ratio": TARGET_RATIO}


def _subprocess_seconds(code: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    return time.perf_counter() - t0


#: Wall and CPU seconds of a whole command in a fresh process and its seconds per part,
#: given ``quick`` (the command line provides it: the bench does not run the command line).
CommandTimer = Callable[[bool], tuple[float, float, dict[str, float]]]


def run_bench(quick: bool = False, reproduce_wall: CommandTimer | None = None) -> dict:
    """Every figure of the benchmark.

    Parameters
    ----------
    quick : bool
        Fewer repetitions and shorter runs (for tests); the regenerate and derivation
        timings are then None.
    reproduce_wall : callable, optional
        Times the whole `sbr-codegen reproduce` in a fresh process (``quick``: 1 s cases);
        without it ``reproduce_wall_seconds`` is None.

    Returns
    -------
    dict
        Every figure (strict JSON), with ``ratio_to_target`` (measured / target).
    """
    reps = 1 if quick else 3
    res: dict = {"date": date.today().isoformat(), "machine": machine()}
    sc = load_case(1)
    steps = 500 if quick else 2000
    short = sc.with_changes(duration=steps * sc.simulation.Ts)
    base = numpy_loop.closed_loop()
    t_base = best_of(lambda: base.run(short, "ESMC"), reps) / steps
    t_step = best_of(lambda: per_step.run(short, "ESMC"), reps) / steps
    long = sc.with_changes(duration=5.0 if quick else 20.0)
    t_roll = best_of(lambda: sim.simulate(long, "ESMC"), reps) / long.n_steps
    # The same run keeping only its online summary (as a sweep does): the rollout less the
    # series it returns (written, and new memory to fault in, at every period).
    t_summary = best_of(lambda: sim.summarize(long, "ESMC"), reps) / long.n_steps
    res["us_per_step"] = {"baseline": t_base * 1e6, "per_step_calls": t_step * 1e6,
                          "rollout": t_roll * 1e6, "summary_only": t_summary * 1e6}
    # Beside the rollout's period, the C cost of each generated call it makes per period
    # (the law, the plant's step and the prediction in their hoisted forms,
    # codegen/hoisting.py) and their sum over the period: a slower machine shows in both.
    ns = call_costs.c_ns_per_call()
    R = sc.ekf.R
    update = "ekf_update_diagonal" if np.array_equal(R, np.diag(np.diag(R))) else "ekf_update"
    calls = {update: 1, "smc_hoisted": 1, "rk4_step_hoisted": sc.simulation.substeps,
             "ekf_predict_hoisted": sc.simulation.ekf_substeps}
    res["rollout_kernels_ns_per_call"] = {**{k: ns[k] for k in calls},
                                          "sum": sum(n * ns[k] for k, n in calls.items())}
    res["substeps"] = {k: getattr(sc.simulation, k) for k in ("substeps", "ekf_substeps")}
    res["speedup_vs_baseline"] = t_base / t_roll
    res["speedup_vs_per_step_calls"] = t_step / t_roll
    cases = [load_case(n) for n in case_numbers()]
    if quick:
        cases = [c.with_changes(duration=5.0) for c in cases]
    res["reproduce_seconds"] = best_of(
        lambda: [sim.simulate(c, ctrl) for c in cases for ctrl in c.simulation.controllers], reps)
    res["load_average"] = os.getloadavg()[0]  # the machine is shared: what else ran
    walls = [reproduce_wall(quick) for _ in range(reps)] if reproduce_wall else \
        [(None, None, None)]
    res["reproduce_wall_seconds"], res["reproduce_cpu_seconds"], \
        res["reproduce_profile_seconds"] = min(walls, key=lambda w: w[0] or 0.0)
    sweep_sc = sc.with_changes(duration=2.0 if quick else 10.0)
    shared = sim.run_signals(sweep_sc)
    rng = np.random.default_rng(0)
    n_runs = 40 if quick else 200
    preps = [sim.prepare(sweep_sc, "ESMC", p_plant=g.params(M_R=m, L_r=l),
                          signals=shared)
             for m, l in zip(rng.uniform(0, 250, n_runs), rng.uniform(0, 3, n_runs), strict=True)]
    rps = {str(t): n_runs / best_of(lambda t=t: sim.simulate_batch(preps, t), reps) for t in (1, 2)}
    res["sweep_runs_per_second"] = rps
    res["sweep_steps_per_second"] = {t: r * sweep_sc.n_steps for t, r in rps.items()}
    res["sweep_10000x10s_seconds_projected"] = \
        10000 * (10.0 / sweep_sc.simulation.duration) / rps["2"]
    res.update(controller_figures(reps, quick))
    # Fresh processes, SymPy included (skipped by --quick: the tests regenerate and derive).
    res["regenerate_seconds"] = None if quick else _subprocess_seconds(
        "import tempfile, pathlib\nfrom sbr_codegen.codegen import emit\n"
        "emit.emit_all(pathlib.Path(tempfile.mkdtemp()))")
    res["derive_and_check_seconds"] = None if quick else _subprocess_seconds(
        "from derivation import check; check.verdict(check.compare())")
    res["c_ns_per_call"] = ns
    res["python_us_per_call"] = call_costs.python_us_per_call(reps)
    res["export"] = firmware.run_export_bench(quick)
    res["python_face"] = face_costs.python_face(reps, res["c_ns_per_call"])
    res["convergence"] = convergence_study(
        [cases[0].with_changes(duration=1.0)] if quick else None)
    res["mujoco"] = mujoco_figures(reps, quick)
    res["sensors"] = sensor_figures(reps, quick)
    res["peak_memory_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    measured = {"rollout_us_per_step": res["us_per_step"]["rollout"],
                "reproduce_seconds": res["reproduce_seconds"],
                "reproduce_wall_seconds": res["reproduce_wall_seconds"],
                "speedup_vs_baseline": res["speedup_vs_baseline"],
                "sweep_10000x10s_seconds": res["sweep_10000x10s_seconds_projected"],
                "regenerate_seconds": res["regenerate_seconds"],
                "derive_and_check_seconds": res["derive_and_check_seconds"],
                "mujoco_us_per_period": res["mujoco"].get("us_per_period", {}).get("mujoco"),
                "imu_encoders_period_ratio":
                    res["sensors"]["period_ratio_to_full_state"]["imu_encoders"]}
    res["ratio_to_target"] = {k: None if v is None else v / TARGETS[k]
                              for k, v in measured.items()}
    return res
