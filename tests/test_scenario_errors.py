"""The scenario loader's refusals, each one line naming what is wrong and what is allowed,
and the settings it accepts in every form (TOML integers, NumPy arrays, with_changes).
The rules themselves: tests/test_scenario_rules.py."""

import re

import numpy as np
import pytest

from sbr_codegen.runtime import scenario
from sbr_codegen.runtime.scenario import ScenarioError, load, load_case, overlays
from tests.test_scenario_rules import BASE, toml


def _file(tmp_path, text, name="bad.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _refusal(tmp_path, text, name="bad.toml") -> str:
    with pytest.raises(ScenarioError) as err:
        load(_file(tmp_path, text, name))
    msg = str(err.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize("text,message", [
    (BASE + "[simulation]\nTS = 0.001\n",
     "bad.toml: unknown key simulation.TS; known keys: Ts, substeps, ekf_substeps, duration, "
     "model, settle_band, skip, controllers"),
    (BASE + "[rider_mass]\nx = 1\n",
     "bad.toml: unknown section [rider_mass]; known: case, robot, rider, simulation, initial, "
     "reference, ekf, realism, sensors, actuators, lqr, limits, mujoco, inductance, paper, "
     "gains"),
    ("simulation = 3\n" + BASE, "bad.toml: [simulation] must be a table"),
    ("gains = 3\n[rider]\nM_R = 100.0\nL_r = 2.0\n",
     "bad.toml: gains = 3 is not allowed; expected a table of controllers ([gains.ESMC], "
     "[gains.SMC], ...)"),
    (BASE + "[gains.PID]\nK_theta = 1.0\n",
     "bad.toml: unknown key gains.PID; known keys: ESMC, SMC"),
    (BASE.replace("[gains.SMC]\n", "[gains.SMC]\nK_x = 1.0\n"),
     "bad.toml: unknown key gains.SMC.K_x; known keys: K_theta, a_theta, K_delta, a_delta"),
    (BASE.replace("K_theta = 2.0", "K_theta = -1.0", 1),
     "bad.toml: gains.ESMC.K_theta = -1.0 is not allowed; expected a number > 0"),
    (BASE.split("[gains.SMC]")[0],
     "bad.toml: controller SMC has no [gains.SMC] (K_theta, a_theta, K_delta, a_delta)"),
    (BASE.split("[gains.ESMC]")[0], "bad.toml: missing [gains] (the true rider and the gains)"),
    ("[gains.ESMC]" + BASE.split("[gains.ESMC]")[1],
     "bad.toml: missing [rider] (the true rider and the gains)"),
    (BASE.replace("L_r = 2.0\n", ""), "bad.toml: rider.L_r is missing"),
    (BASE + "[ekf]\nR_diag = [1.0, 1.0]\n",
     "bad.toml: ekf.R_diag = [1.0, 1.0] is not allowed; expected a list of 6 variances > 0"),
    (BASE + "[simulation]\nTs = [1.0]\n",
     "bad.toml: simulation.Ts = [1.0] is not allowed; expected a sampling time > 0 s"),
    ("[rider\n", "bad.toml: not valid TOML ("),
    # a finite setting whose variance per sample overflows (the fuzz campaign's find: an
    # OverflowError from gyro_bias_walk ** 2 while the run was prepared)
    *((BASE + f"[sensors]\n{k} = 1e200\n",
       f"bad.toml: sensors.{k} = 1e+200 is not allowed with Ts = 0.001 s; expected a value "
       "whose variance per sample is a finite number")
      for k in ("gyro_noise_density", "accel_noise_density", "gyro_bias_std", "gyro_bias_walk")),
    # a dry friction whose voltage r tau / K_m overflows (the fuzz campaign's overflow
    # warning in runtime/sensing.py: an infinite friction voltage reached the C loop)
    (BASE + "[actuators]\ncoulomb_torque = 1e308\n",
     "bad.toml: actuators.coulomb_torque = 1e+308 N m is not allowed; expected a torque whose "
     "voltage r tau / K_m is a finite number"),
])
def test_refusal_names_what_is_wrong(tmp_path, text, message):
    assert _refusal(tmp_path, text).startswith(message)


def _eye(n=6, **entries) -> list[list]:
    m = np.eye(n).tolist()
    for key, v in entries.items():
        i, j = map(int, key[1:])
        m[i][j] = v
    return m


@pytest.mark.parametrize("matrix,what", [
    (_eye(a00=True), "<not an 6 x 6 table of numbers>"),
    (_eye(5), "<not an 6 x 6 table of numbers>"),
    (_eye(a00=float("nan")), "<non-finite entries>"),
    (_eye(a01=0.5), "<a non-symmetric matrix>"),
    (_eye(a00=-0.001), "<a matrix with smallest eigenvalue -0.001>"),
])
def test_matrix_refusal_says_what_is_wrong(tmp_path, matrix, what):
    msg = _refusal(tmp_path, BASE + f"[ekf]\nR = {toml(matrix)}\n")
    assert msg == (f"bad.toml: ekf.R = {what} is not allowed; expected a symmetric "
                   "positive-definite 6x6 matrix")


def _asymmetric(scale: float, gap: float) -> np.ndarray:
    m = scale * np.eye(6)
    m[0, 1] = scale * 0.1
    m[1, 0] = scale * 0.1 + gap
    return m


@pytest.mark.parametrize("scale,gap,ok", [
    (1.0, 1.5e-12, False),   # 1e-12 of max(1, largest entry) is the limit ...
    (1.0, 0.5e-12, True),
    (1.0, 5e-11, False),
    (1.0, 1e-6, False),      # ... absolute, not relative to the entries
    (1e6, 5e-7, True),       # rounding-level asymmetry of a large matrix is fine
    (1e6, 2e-6, False),
])
def test_symmetry_is_checked_to_1e_12_of_the_largest_entry(scale, gap, ok):
    sc = load_case(1)
    if ok:
        np.testing.assert_array_equal(sc.with_changes(R=_asymmetric(scale, gap)).ekf.R,
                                      _asymmetric(scale, gap))
    else:
        with pytest.raises(ScenarioError, match="non-symmetric"):
            sc.with_changes(R=_asymmetric(scale, gap))


def test_unreadable_file_and_case_numbers(tmp_path):
    with pytest.raises(ScenarioError,
                       match=r"nothing\.toml': does not exist; expected a scenario file"):
        load(tmp_path / "nothing.toml")
    for n in (0, 8):
        with pytest.raises(ScenarioError, match=f"^case {n} is not one of the paper's cases"):
            load_case(n)


def test_errors_in_the_defaults_name_the_defaults_file(tmp_path, monkeypatch):
    bad = _file(tmp_path, scenario.defaults_path().read_text().replace(
        "Ts = 0.001", "Ts = -0.001"), name="other.toml")
    monkeypatch.setattr(overlays, "defaults_path", lambda: bad)
    assert _refusal(tmp_path, BASE).startswith("defaults.toml: simulation.Ts = -0.001")


def test_accepted_forms_of_a_setting(tmp_path):
    text = BASE + "[simulation]\nduration = 2\nsubsteps = 3\n"
    sc = load(_file(tmp_path, text, "my run.toml"))
    assert sc.name == "my run" and load_case(3).name == "case3"
    assert type(sc.simulation.duration) is float and sc.simulation.duration == 2.0
    assert type(sc.simulation.substeps) is int
    changed = sc.with_changes(duration=3.0, M_R=250.0, noise_std=np.full(6, 1e-3),
                              R=np.eye(6) * 1e-6, model="lagrangian")
    assert (changed.simulation.duration, changed.rider.M_R) == (3.0, 250.0)
    assert changed.realism.noise_std == (1e-3,) * 6
    assert changed.simulation.model == "lagrangian" and changed.simulation.substeps == 3
    np.testing.assert_array_equal(changed.ekf.R, np.eye(6) * 1e-6)
    np.testing.assert_array_equal(changed.ekf.P0, sc.ekf.P0)  # the rest is kept
    assert (sc.simulation.duration, sc.rider.M_R) == (2.0, 100.0)  # the original unchanged


def test_unknown_setting_names_every_known_one():
    with pytest.raises(ScenarioError) as err:
        load_case(1).with_changes(bogus=1.0)
    msg = str(err.value)
    assert msg.startswith("case1.toml: unknown setting 'bogus'; known: M_R, L_r, Ts, substeps, ")
    assert re.findall(r"\w+", msg.split("known: ")[1]) == list(scenario.KEY_SECTION)


def test_integer_entries_are_stored_as_floats(tmp_path):
    """TOML integers (and integer lists) become float64: the rollout reads doubles."""
    ints = "[" + ", ".join(str([int(i == j) for j in range(6)]) for i in range(6)) + "]"
    sc = load(_file(tmp_path, BASE + f"[ekf]\nR = {ints}\n"))
    assert sc.ekf.R.dtype == np.float64
    np.testing.assert_array_equal(sc.ekf.R, np.eye(6))
    g = load_case(1).with_gains("SMC", [3, 1, 2, 1]).gains["SMC"]
    assert g.dtype == np.float64 and list(g) == [3.0, 1.0, 2.0, 1.0]


def test_with_changes_refusal_names_the_scenario():
    with pytest.raises(ScenarioError, match=r"^case2\.toml: simulation\.Ts = -1\.0 is not allowed"):
        load_case(2).with_changes(Ts=-1.0)
