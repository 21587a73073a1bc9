"""The robot's sensors in `sbr-codegen bench`: µs of CPU per controller period of the
compiled rollout with each sensor set beside the paper's full state (issue 22's target:
``imu_encoders`` within 1.5x of ``full_state``).

Timing: CPU time of whole compiled runs (ESMC, case 1, the scenario's sensor settings:
noise, bias states, counts), best of ``reps``, the sets alternating in the same process.
With a set of real sensors a period also computes the plant's reading (``sense``, at the
plant's own x_dot), the set's masked channel-by-channel update and, with bias states, the
longer prediction.
"""

from __future__ import annotations

from sbr_codegen.bench.mujoco import cpu_us_per_period
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.runtime.sensors import REGISTRY

#: The issue's target for a set of real sensors: its period over the full state's.
TARGET_RATIO = 1.5


def sensor_figures(reps: int, quick: bool) -> dict:
    """``us_per_period_by_sensor_set`` and each set's ``period_ratio_to_full_state``.

    Parameters
    ----------
    reps : int
        Repetitions (the best is kept).
    quick : bool
        5 s runs instead of 20 s.

    Returns
    -------
    dict
        The figures, strict JSON.
    """
    sc = load_case(1).with_changes(duration=5.0 if quick else 20.0)
    runs = {name: sc.with_changes(sensor_set=name) for name in REGISTRY}
    for s in runs.values():
        sim.simulate(s.with_changes(duration=s.simulation.Ts), "ESMC")  # warm up
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(reps):  # alternate, so every set sees the same machine load
        for name, s in runs.items():
            best[name] = min(best[name], cpu_us_per_period(s, 1))
    return {"us_per_period_by_sensor_set": best,
            "period_ratio_to_full_state": {n: v / best["full_state"] for n, v in best.items()},
            "case": 1, "controller": "ESMC"}
