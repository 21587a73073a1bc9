"""The rules between keys of a scenario (``runtime/scenario.py: _consistent``): a run has
at least one sampling period, and the yaw reference delta_d = A sin(2 pi f t) is sampled
below the Nyquist frequency 1/(2 Ts) with a finite acceleration A (2 pi f)^2. Each is
probed on both sides of its bound, and each refusal is the exact line a user reads."""

import pytest

from sbr_codegen.runtime.scenario import ScenarioError, load, load_case
from tests.test_scenario_rules import BASE

#: Ts = 0.25 s puts the Nyquist frequency at exactly 2 Hz (0.5 / 0.25 in binary).
TS = "[simulation]\nTs = 0.25\n"


def _load(tmp_path, extra: str):
    path = tmp_path / "bad.toml"
    path.write_text(BASE + extra)
    return load(path)


def _refusal(tmp_path, extra: str) -> str:
    with pytest.raises(ScenarioError) as err:
        _load(tmp_path, extra)
    return str(err.value)


def test_a_duration_of_one_period_is_one_step(tmp_path):
    assert _load(tmp_path, TS + "duration = 0.25\n").n_steps == 1


def test_a_duration_shorter_than_a_period_is_refused(tmp_path):
    assert _refusal(tmp_path, TS + "duration = 0.125\n") == (
        "bad.toml: simulation.duration = 0.125 s is not allowed with Ts = 0.25 s; "
        "expected at least one sampling period (duration >= Ts)")


def test_the_nyquist_frequency_itself_is_accepted(tmp_path):
    sc = _load(tmp_path, TS + "[reference]\ndelta_amplitude = 0.1\ndelta_frequency = 2.0\n")
    assert sc.reference.delta_frequency == 2.0


def test_a_frequency_above_nyquist_is_refused(tmp_path):
    assert _refusal(tmp_path, TS + "[reference]\ndelta_frequency = 2.5\n") == (
        "bad.toml: reference.delta_frequency = 2.5 Hz is not allowed with Ts = 0.25 s; "
        "expected at most the Nyquist frequency 2 Hz")


# At f = 2 Hz, (2 pi f)^2 = 157.9, so A (2 pi f)^2 passes the largest double (1.797e308)
# between A = 1e306 (1.58e308) and A = 2e306 (3.16e308); the sign of A does not matter.
@pytest.mark.parametrize("amplitude", [1e306, -1e306])
def test_the_largest_finite_acceleration_is_accepted(tmp_path, amplitude):
    sc = _load(tmp_path, TS + f"[reference]\ndelta_amplitude = {amplitude!r}\n"
                              "delta_frequency = 2.0\n")
    assert sc.reference.delta_amplitude == amplitude


@pytest.mark.parametrize("amplitude", [2e306, -2e306])
def test_an_infinite_acceleration_is_refused(tmp_path, amplitude):
    assert _refusal(tmp_path, TS + f"[reference]\ndelta_amplitude = {amplitude!r}\n"
                                   "delta_frequency = 2.0\n") == (
        f"bad.toml: reference.delta_amplitude = {amplitude:g} rad is not allowed at 2 Hz; "
        "expected a yaw reference whose acceleration A (2 pi f)^2 is a finite number")


# signals.reference_signal computes w^2 = (2 pi f)^2 before multiplying by A, so w^2 must be
# finite even for a small amplitude (0 * inf would be NaN): at f = 1.59e153 Hz w^2 is
# 9.98e307, at 3e153 Hz it overflows. Ts = 1e-154 s keeps both below the Nyquist frequency.
@pytest.mark.parametrize("amplitude", [0.0, 0.5, 1.0])
def test_the_squared_frequency_must_be_finite_at_small_amplitudes(tmp_path, amplitude):
    fast = f"[simulation]\nTs = 1e-154\n[reference]\ndelta_amplitude = {amplitude!r}\n"
    assert _load(tmp_path, fast + "delta_frequency = 1.59e153\n").reference \
        .delta_frequency == 1.59e153
    assert _refusal(tmp_path, fast + "delta_frequency = 3e153\n").startswith(
        f"bad.toml: reference.delta_amplitude = {amplitude:g} rad is not allowed at 3e+153 Hz")


def test_with_changes_names_the_scenario_and_the_origin_of_the_changes():
    sc = load_case(1)
    with pytest.raises(ScenarioError) as err:
        sc.with_changes(duration=1e-4)
    assert str(err.value).startswith("case1.toml: simulation.duration = 0.0001 s")
    with pytest.raises(ScenarioError) as err:
        sc.with_changes("--delta-frequency 600", delta_frequency=600.0)
    assert str(err.value).startswith(
        "case1.toml with --delta-frequency 600: reference.delta_frequency = 600 Hz")
