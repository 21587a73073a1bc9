"""Scenario files: the paper's seven cases load as the Results section lists them, and
every kind of bad input is one line naming the file, key, value and what is allowed."""

import numpy as np
import pytest
from scipy.optimize import fsolve

from sbr_codegen.cli import main
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime.scenario import ScenarioError, load, load_case

PAPER_GAINS = {1: (2, 2), 2: (6, 6), 3: (50, 50), 4: (2, 50), 5: (6, 6), 6: (50, 50), 7: (2, 50)}


@pytest.mark.parametrize("n", range(1, 8))
def test_cases_match_the_results_section(n):
    sc = load_case(n)
    assert (sc.rider.M_R, sc.rider.L_r) == ((200.0, 3.0) if n <= 4 else (0.0, 0.0))
    assert (sc.gains["ESMC"][0], sc.gains["SMC"][0]) == PAPER_GAINS[n]
    for c in ("ESMC", "SMC"):
        assert list(sc.gains[c][1:]) == [1.0, 1.0, 1.0]  # a_theta = K_delta = a_delta = 1
    assert sc.simulation.duration == 60.0 and sc.n_steps == 60_000


def test_default_initial_state_gives_the_papers_initial_voltages():
    """defaults.toml's theta_P0, theta_P_dot0 solve v_theta(0) = 0.8 V (K=2), 9.8 V (K=50)."""
    def v0(z, k):
        x = np.array([z[0], z[1], 0, 0, 0, 0])
        return g.smc(x, np.zeros(6), g.NOMINAL, np.array([k, 1.0, 1.0, 1.0]))[0]

    sol = fsolve(lambda z: [v0(z, 2) - 0.8, v0(z, 50) - 9.8], [1e-4, 1e-3], xtol=1e-14)
    x0 = load_case(1).x0
    np.testing.assert_allclose(x0[:2], sol, rtol=1e-3)
    assert v0(x0[:2], 2) == pytest.approx(0.8, abs=1e-3)
    assert v0(x0[:2], 50) == pytest.approx(9.8, abs=1e-3)


def _write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = """
[rider]
M_R = 100.0
L_r = 2.0
[gains.ESMC]
K_theta = 2.0
a_theta = 1.0
K_delta = 1.0
a_delta = 1.0
[gains.SMC]
K_theta = 2.0
a_theta = 1.0
K_delta = 1.0
a_delta = 1.0
"""

BAD = [
    ("[simulation]\nTs = 0.0\n", "simulation.Ts = 0.0", "> 0"),
    ("[simulation]\nTS = 0.001\n", "unknown key simulation.TS", "known keys"),
    ("[simulation]\nsubsteps = 0\n", "simulation.substeps = 0", ">= 1"),
    ("[simulation]\nsubsteps = 2.5\n", "simulation.substeps = 2.5", "integer"),
    ("[simulation]\nduration = -1.0\n", "simulation.duration = -1.0", "> 0"),
    ("[simulation]\nduration = nan\n", "simulation.duration = nan", "> 0"),
    ("[simulation]\nmodel = \"newton\"\n", "simulation.model = 'newton'", "paper, lagrangian"),
    ("[rider_mass]\nx = 1\n", "unknown section [rider_mass]", "known"),
    ("[realism]\nsaturation = 1\n", "realism.saturation = 1", "true or false"),
    ("[ekf]\nR_diag = [1.0, 1.0]\n", "ekf.R_diag", "6 variances"),
    ("[ekf]\nP0 = [[1.0, 2.0, 0, 0, 0, 0, 0, 0]" + ",[0, 1.0, 0, 0, 0, 0, 0, 0]" * 7 + "]\n",
     "ekf.P0", "symmetric positive-definite"),
]


@pytest.mark.parametrize("extra,where,allowed", BAD)
def test_bad_values_are_one_line_errors(tmp_path, extra, where, allowed):
    path = _write(tmp_path, BASE + extra)
    with pytest.raises(ScenarioError) as err:
        load(path)
    msg = str(err.value)
    assert msg.startswith("bad.toml: ") and where in msg and allowed in msg and "\n" not in msg


def test_negative_mass_and_missing_gain(tmp_path):
    with pytest.raises(ScenarioError, match="rider.M_R = -5.0 is not allowed; expected a mass"):
        load(_write(tmp_path, BASE.replace("M_R = 100.0", "M_R = -5.0")))
    with pytest.raises(ScenarioError, match="gains.SMC lacks a_delta"):
        load(_write(tmp_path, BASE.rsplit("a_delta", 1)[0]))
    with pytest.raises(ScenarioError, match="not a positive-definite|smallest eigenvalue"):
        load(_write(tmp_path, BASE + "[ekf]\nR = " + str(
            [[-1.0 if i == j == 0 else float(i == j) for j in range(6)] for i in range(6)]) + "\n"))


def test_cli_bad_scenario_exits_2_and_writes_nothing(tmp_path, capsys):
    path = _write(tmp_path, BASE + "[simulation]\nTs = -1.0\n")
    out = tmp_path / "out"
    assert main(["simulate", "--scenario", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "simulation.Ts = -1.0" in err[0]
    assert not out.exists()
    assert main(["simulate", "--case", "9"]) == 2
    assert main(["simulate", "--case", "1", "--bogus"]) == 2
    assert main(["reproduce", "--cases", "0-3", "--out", str(out)]) == 2
    assert not out.exists()


def test_plant_params_take_another_rider_one_constant_at_a_time():
    """A sweep's grid point replaces [rider]'s M_R, L_r (each alone, or both); the robot's
    own constants stay."""
    sc = load_case(1).with_robot(K_m=0.12)  # rider 200 kg, 3 m
    at = {n: g.PARAM_NAMES.index(n) for n in ("M_R", "L_r", "K_m")}
    for given, want in (({}, (200.0, 3.0)), ({"M_R": 150.0}, (150.0, 3.0)),
                        ({"L_r": 2.5}, (200.0, 2.5)), ({"M_R": 0.0, "L_r": 0.0}, (0.0, 0.0))):
        p = sc.plant_params(**given)
        assert (p[at["M_R"]], p[at["L_r"]]) == want and p[at["K_m"]] == 0.12, given


def test_with_robot_refusal_names_the_scenario_and_the_origin():
    sc = load_case(2)
    with pytest.raises(ScenarioError, match=r"^case2\.toml: robot\.K_m = -1\.0 is not allowed"):
        sc.with_robot(K_m=-1.0)
    with pytest.raises(ScenarioError, match=r"^case2\.toml with --robot K_m=-1: robot\.K_m = "):
        sc.with_robot("--robot K_m=-1", K_m=-1.0)
