"""The log format (runtime/logfile.py) on small hand-written logs: what its header refusals
name, the wheels' voltages turned into the paper's inputs (Eqs 50-51), the log's size
checked against [limits] by its rows, and what a full-state run records."""

from __future__ import annotations

import numpy as np
import pytest

from sbr_codegen.runtime import logfile, sim
from sbr_codegen.runtime.logfile import LogError
from sbr_codegen.runtime.manifest import STATE_NAMES
from sbr_codegen.runtime.scenario import ScenarioError, load_case
from sbr_codegen.runtime.sensors import sensor_set
from sbr_codegen.runtime.textfile import show

SC = load_case(1)
STATES = ",".join(STATE_NAMES)


def _read(tmp_path, text: str, sc=SC, sensors=None):
    path = tmp_path / "log.csv"
    path.write_text(text)
    return logfile.read(path, sc, sensors)


def _rows(inputs: str, rows: list[str]) -> str:
    return "\n".join([f"t,{inputs},{STATES}", *rows]) + "\n"


@pytest.mark.parametrize("header,says", [
    (f"t,v_theta,v_delta,{STATES},speed", "unknown column speed for the sensor set "
     "full_state"),
    (f"t,v_theta,v_delta,{STATES},speed,depth", "unknown columns speed, depth for the "
     "sensor set full_state"),
    ("t,v_theta,v_delta," + ",".join(STATE_NAMES[:4]), "missing columns delta, delta_dot for "
     "the sensor set full_state"),
    (f"t,v_theta,v_delta,{STATES[:-len(',delta_dot')]},speed", "unknown column speed; "
     "missing column delta_dot for the sensor set full_state"),
])
def test_a_header_refusal_names_each_wrong_column_and_the_sets_columns(tmp_path, header,
                                                                        says):
    with pytest.raises(LogError) as err:
        _read(tmp_path, header + "\n")
    assert str(err.value) == (f"{show(str(tmp_path / 'log.csv'))}: row 1 (the header): {says} "
                              f"(its columns: {', '.join(STATE_NAMES)})")


def test_a_set_named_on_the_command_line_lists_its_own_columns(tmp_path):
    imu = sensor_set("imu_encoders").channels
    with pytest.raises(LogError) as err:
        _read(tmp_path, f"t,v_theta,v_delta,{STATES}\n", sensors="imu_encoders")
    assert str(err.value).endswith(f"for the sensor set imu_encoders (its columns: "
                                   f"{', '.join(imu)})")


def test_wheel_voltages_are_the_papers_inputs_by_eqs_50_51(tmp_path):
    """v_theta = v_l + v_r, v_delta = v_l - v_r, row by row."""
    zeros = ",0" * len(STATE_NAMES)
    log = _read(tmp_path, _rows("v_l,v_r", [f"0.0,1.5,0.5{zeros}", f"0.001,-2.0,3.0{zeros}"]))
    np.testing.assert_array_equal(log.u, [[2.0, 1.0], [1.0, -5.0]])


def test_a_log_is_sized_by_its_data_rows_not_its_header(tmp_path):
    """At max_steps_per_run = 10 (a row is a period of the EKF pass) a log of 10 samples
    is read and one of 11 refused."""
    small = SC.with_changes(None, max_steps_per_run=10)
    zeros = ",0" * (2 + len(STATE_NAMES))
    samples = [f"{k * 1e-3!r}{zeros}" for k in range(11)]
    assert len(_read(tmp_path, _rows("v_theta,v_delta", samples[:10]), small).t) == 10
    with pytest.raises(ScenarioError, match=r"1 EKF pass over a log of 11 rows"):
        _read(tmp_path, _rows("v_theta,v_delta", samples), small)


def test_a_full_state_run_records_the_noisy_states_its_controller_saw():
    """The full state's reading is y = x + noise (rollout.c): over 2,000 periods each
    channel's y - x has the [realism] noise_std (the sample std of 2,000 draws is within
    1.6 % of the true one at one sigma; 10 % is six)."""
    std = np.array([1e-3, 2e-3, 1e-3, 5e-3, 1e-3, 2e-3])
    sc = SC.with_changes(None, duration=2.0, noise_std=std)
    run = sim.simulate(sc, "SMC")
    t, u, y = logfile.recorded(run, sc)
    n = len(run.u)
    assert run.fell_at is None and len(t) == n and np.array_equal(u, run.u)
    np.testing.assert_allclose((y - run.x[:n]).std(axis=0), std, rtol=0.1)
    quiet = SC.with_changes(None, duration=0.1)
    run = sim.simulate(quiet, "SMC")
    assert np.array_equal(logfile.recorded(run, quiet)[2], run.x[:len(run.u)])
