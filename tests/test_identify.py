"""The fit's refusal of work too big (studies/identify.py): its memory estimate is the log's
own (rows x (t, the two voltages and every reading) columns), and the refusal names the
log and what to do, in one line, before any pass runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from sbr_codegen.runtime import limits, logfile, sim
from sbr_codegen.runtime.scenario import ScenarioError, load_case
from sbr_codegen.studies import identify


@pytest.fixture(scope="module")
def log_and_scenario(tmp_path_factory):
    sc = load_case(1).with_changes(None, duration=0.2, sensor_set="imu_encoders")
    run = sim.simulate(sc, "ESMC")
    path = Path(tmp_path_factory.mktemp("log")) / "robot.csv"
    path.write_text(logfile.rows_text(*logfile.recorded(run, sc), sc.sensors.sensor_set))
    return logfile.read(path, sc), sc


def _fit_memory_gb(log, sc, columns: int) -> float:
    """The estimate of a fit of one constant over ``log`` with ``columns`` columns [GB]."""
    work = limits.log_pass(sc, len(log.t), columns,
                           identify.PASSES * identify.PASS_COST_PER_TANGENT)
    return work.peak_bytes / 1e9


def test_the_fits_memory_is_counted_over_the_logs_own_columns(log_and_scenario, monkeypatch):
    """A limit between the estimate at the log's 3 + m columns (t, v_theta, v_delta and the
    m readings) and at one column more: the fit is allowed (it gets to its first pass,
    stopped here), one more column would be refused."""
    log, sc = log_and_scenario
    m = log.z.shape[1]
    exact, more = _fit_memory_gb(log, sc, 3 + m), _fit_memory_gb(log, sc, 4 + m)
    between = sc.with_changes(max_memory_gb=(exact + more) / 2)

    class FirstPass(Exception):
        pass

    def first_pass(*_args):
        raise FirstPass

    monkeypatch.setattr(identify, "tangent_pass", first_pass)
    with pytest.raises(FirstPass):  # allowed: it ran up to its first pass
        identify.fit(log, between, ["K_m"])


def test_a_fit_too_big_is_refused_naming_the_log_and_the_remedy(log_and_scenario):
    log, sc = log_and_scenario
    tight = sc.with_changes(max_memory_gb=_fit_memory_gb(log, sc, 3 + log.z.shape[1]) / 2)
    with pytest.raises(ScenarioError) as refused:
        identify.fit(log, tight, ["K_m"])
    message = str(refused.value)
    assert message.startswith(f"{log.source}: ") and "\n" not in message
    assert "max_memory_gb" in message
    assert message.endswith("split the log or fit fewer constants")
