"""``bench``'s replay entries (issue 23's targets): a 60 s log at 1 kHz (60,000 rows of
case 1 with the robot's sensors, written by the simulated robot), read, one EKF pass, and
a batch fit of four constants; CPU seconds (``time.process_time``), best of a few."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from sbr_codegen.runtime import logfile, sim
from sbr_codegen.runtime.replay import ekf_pass
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies import identify
from sbr_codegen.timing import best_of

#: The targets [s]: the EKF pass and the fit of four constants over 60,000 rows.
TARGETS = {"replay_ekf_seconds": 2.0, "replay_fit4_seconds": 30.0}
FIT = ("M_R", "L_r", "K_m", "J_v")


def _cpu(fn, reps: int) -> float:
    return best_of(fn, reps, time.process_time)


def measure(quick: bool = False) -> dict:
    """The replay's speed (module docstring).

    Parameters
    ----------
    quick : bool, optional
        A 5 s log and one repetition (for tests): not the targets' size.

    Returns
    -------
    dict
        rows, read / EKF pass / fit CPU seconds, the fit's passes, ratios to the targets.
    """
    sc = load_case(1).with_changes(None, duration=5.0 if quick else 60.0,
                                   sensor_set="imu_encoders")
    run = sim.simulate(sc, "ESMC")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "log.csv"
        path.write_text(logfile.rows_text(*logfile.recorded(run, sc), "imu_encoders"))
        read_s = _cpu(lambda: logfile.read(path, sc), 1 if quick else 3)
        log = logfile.read(path, sc)
    ekf_s = _cpu(lambda: ekf_pass(log, sc), 1 if quick else 5)
    passes: list[int] = []
    fit_s = _cpu(lambda: passes.append(identify.fit(log, sc, FIT).passes), 1)
    out = {"rows": len(log.t), "read_seconds": read_s, "replay_ekf_seconds": ekf_s,
           "replay_fit4_seconds": fit_s, "fit_passes": passes[0]}
    out["ratio_to_target"] = {k: out[k] / v for k, v in TARGETS.items()}
    return out
