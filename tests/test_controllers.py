"""Controllers as generated plug-ins (issue 14): SMC through the controller interface is
today's SMC, the LQR is the Riccati solution on the generated linearisation, ELQR's gain
table matches the exact design, and the commands select controllers by name."""

import json

import numpy as np
import pytest

from sbr_codegen.baselines import per_step
from sbr_codegen.cli import main
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import controllers, lqr, sim
from sbr_codegen.runtime.scenario import ScenarioError, load, load_case
from tests import golden

ELQR_TOLERANCE = 0.01  # max |K_interp - K| / max |K| over the grid (docs/reference/controllers.md)


def _trajectory_text() -> str:
    """ESMC and SMC of cases 1, 4, 5 over 0.5 s, every 50th sample, 12 digits."""
    lines = []
    for n in (1, 4, 5):
        sc = load_case(n).with_changes(duration=0.5)
        for c in ("ESMC", "SMC"):
            r = sim.simulate(sc, c)
            for k in range(0, 501, 50):
                row = [*r.x[k], *r.estimate[k]] + ([*r.u[k], *r.S[k]] if k < len(r.u) else [])
                lines.append(f"case {n} {c} k={k}: " + " ".join(f"{v:.12g}" for v in row))
    return "\n".join(lines) + "\n"


def test_smc_trajectories_are_todays(update_goldens):
    """The golden file was written by the rollout before the controller interface existed
    (sbr_paper_smc called by name); the same numbers come out through the interface."""
    golden.check("controllers/smc_trajectories.txt", _trajectory_text(), update_goldens)


@pytest.mark.parametrize("case,controller", [(1, "ESMC"), (1, "SMC"), (4, "SMC")])
def test_interface_is_bit_identical_to_calling_smc_by_name(case, controller):
    """The rollout's function pointer against a Python loop calling ``g.smc`` itself, with
    noise and saturation on: every sample equal, bit for bit."""
    sc = load_case(case).with_changes(duration=1.0, noise_std=[1e-7] * 6, saturation=True,
                                      v_max=4.0)
    fast, ref = sim.simulate(sc, controller), per_step.run(sc, controller)
    for name in ("x", "u", "S", "estimate"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)


@pytest.mark.parametrize("controller", ["LQR", "ELQR"])
def test_lqr_rollouts_equal_the_per_step_loop(controller):
    """The same wiring check for the designed controllers (ELQR: the estimate into the C
    gain interpolation, step by step)."""
    sc = load_case(1).with_changes(duration=0.5)
    fast, ref = sim.simulate(sc, controller), per_step.run(sc, controller)
    for name in ("x", "u", "S", "estimate"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)


def test_known_controllers_come_from_the_manifest():
    assert list(controllers.REGISTRY)[:4] == ["ESMC", "SMC", "LQR", "ELQR"]
    assert controllers.REGISTRY["ESMC"].estimated and not controllers.REGISTRY["SMC"].estimated
    lqr = controllers.REGISTRY["LQR"]
    assert lqr.designed and len(lqr.gain_names) == 12
    assert g.SIGNATURES["lqr"]["args"][3] == ["gains", 12, 1]
    with pytest.raises(ValueError, match="unknown controller 'PID'; known: ESMC, SMC"):
        controllers.controller("PID")


def _central_differences(p, h=1e-6):
    A, B = np.empty((6, 6)), np.empty((6, 2))
    z2, z3 = np.zeros(2), np.zeros(3)
    for j in range(6):
        e = np.eye(6)[j] * h
        A[:, j] = (g.dynamics(e, z2, p, z3) - g.dynamics(-e, z2, p, z3)) / (2 * h)
    for j in range(2):
        e = np.eye(2)[j] * h
        B[:, j] = (g.dynamics(np.zeros(6), e, p, z3) - g.dynamics(np.zeros(6), -e, p, z3)) / (2 * h)
    return A, B


def test_lqr_gain_is_the_riccati_solution_on_the_linearisation():
    sc = load_case(1)
    A, B = lqr.linearize(g.NOMINAL)
    for J, fd in zip((A, B), _central_differences(g.NOMINAL), strict=True):
        np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-7 * np.abs(J).max())
    Q, R = lqr.weights(sc)
    np.testing.assert_array_equal(np.diag(Q), 1 / np.array([0.1, 0.5, 0.5, 0.5, 0.05, 0.5]) ** 2)
    K = sim.gains_of(sc, "LQR").reshape(2, 6)
    np.testing.assert_array_equal(K, lqr.lqr_gain(A, B, Q, R, backend="scipy"))
    control = pytest.importorskip("control")
    K_ctrl, X, poles = control.lqr(A, B, Q, R)
    np.testing.assert_allclose(K, K_ctrl, rtol=1e-10, atol=1e-10 * np.abs(K).max())
    # the Riccati equation itself, and a stable closed loop with the poles control reports
    care = A.T @ X + X @ A - X @ B @ np.linalg.solve(R, B.T @ X) + Q
    assert np.abs(care).max() <= 1e-9 * np.abs(X).max()
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A - B @ K)),
                               np.sort_complex(poles), rtol=1e-8)


def test_lqr_stabilises_the_nominal_rider_from_the_default_initial_state():
    sc = load_case(1).with_changes(M_R=80.0, L_r=1.8, duration=20.0)  # slowest pole -0.33/s
    run = sim.simulate(sc, "LQR")
    assert run.fell_at is None
    assert np.abs(run.x[-1000:, 0]).max() < 1e-6          # pitch settled
    assert np.abs(run.x[-1, 2]) < 1e-3                     # position held
    assert abs(run.u[0, 0] - (-sim.gains_of(sc, "LQR")[:6] @ sc.x0)) < 1e-2  # u = -K e at t = 0


def test_elqr_redesigns_the_gain_where_the_nominal_lqr_does_not_hold():
    """At the upper limit (200 kg, 3 m) the nominal LQR leans over and needs hundreds of
    volts; ELQR, re-designed from the EKF's estimate, settles."""
    sc = load_case(1).with_changes(duration=20.0)
    nominal, scheduled = sim.simulate(sc, "LQR"), sim.simulate(sc, "ELQR")
    assert scheduled.fell_at is None and abs(scheduled.x[-1, 0]) < 1e-5
    assert scheduled.estimate[-1, 0] == pytest.approx(200.0, rel=0.01)
    assert abs(nominal.x[-1, 0]) > 0.05 and np.abs(nominal.u[:, 0]).max() > 100.0


def test_elqr_table_interpolated_in_c_is_within_tolerance_of_the_exact_gain():
    sc = load_case(1)
    tab = lqr.schedule(sc)
    Q, R = lqr.weights(sc)

    def exact(m, l):
        return lqr.lqr_gain(*lqr.linearize(g.params(M_R=m, L_r=l)), Q, R).ravel()

    for i, j in ((0, 0), (7, 5), (40, 30)):  # nodes: the table is the exact design
        K = exact(tab.M_R[i], tab.L_r[j])
        assert np.abs(lqr.interpolated(tab, tab.M_R[i], tab.L_r[j]) - K).max() \
            <= 1e-10 * np.abs(K).max()
    # cell centres (in the square roots), where bilinear interpolation is worst, over the
    # paper's range; every other row and column of cells
    centre = [((np.sqrt(a[:-1]) + np.sqrt(a[1:])) / 2) ** 2 for a in (tab.M_R, tab.L_r)]
    worst = max(np.abs(lqr.interpolated(tab, m, l) - exact(m, l)).max() / np.abs(exact(m, l)).max()
                for m in centre[0][centre[0] <= 250][::2] for l in centre[1][centre[1] <= 3][::3])
    assert 1e-4 < worst <= ELQR_TOLERANCE
    # outside the grid the gain is the edge's
    edge = lqr.interpolated(tab, tab.M_R[-1], tab.L_r[-1])
    np.testing.assert_array_equal(lqr.interpolated(tab, 1e4, 50.0), edge)


def test_summary_has_one_entry_per_controller_and_esmc_smc_unchanged(tmp_path):
    both, four = tmp_path / "two", tmp_path / "four"
    assert main(["simulate", "--case", "4", "--duration", "1", "--out", str(both)]) == 0
    assert main(["simulate", "--case", "4", "--duration", "1", "--out", str(four),
                 "--controllers", "ESMC,SMC,LQR,ELQR"]) == 0
    s2, s4 = (json.loads((d / "summary.json").read_text()) for d in (both, four))
    assert {"ESMC", "SMC", "LQR", "ELQR", "ekf", "comparison"} <= s4.keys()
    assert "LQR" not in s2
    for key in ("ESMC", "SMC", "ekf", "comparison", "verdicts"):
        assert s4[key] == s2[key], key
    assert s4["LQR"]["fell"] is False and s4["ELQR"]["steps"] == 1000


@pytest.mark.parametrize("argv", [
    ["simulate", "--case", "1", "--controllers", "ESMC,PID"],
    ["reproduce", "--controllers", "ESMC,SMC,lqr"],
    ["reproduce", "--controllers", "LQR,ELQR"],
    ["sweep", "--controllers", "ESMC,ESMC"],
])
def test_bad_controllers_are_a_one_line_refusal(argv, tmp_path, capsys):
    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "controllers" in err[0]
    assert not out.exists()


BASE = """
[rider]
M_R = 100.0
L_r = 2.0
[gains.SMC]
K_theta = 2.0
a_theta = 1.0
K_delta = 1.0
a_delta = 1.0
"""


@pytest.mark.parametrize("extra,message", [
    ("[gains.LQR]\nK_v_theta__theta_p = 1.0\n", "unknown key gains.LQR; known keys: ESMC, SMC"),
    ("[simulation]\ncontrollers = [\"SMC\", \"PD\"]\n", "simulation.controllers"),
    ("[simulation]\ncontrollers = []\n", "simulation.controllers"),
    ("[lqr]\nmax_theta_p = 0.0\n", "lqr.max_theta_p = 0.0"),
    ("[lqr]\nschedule_n_M_R = 1\n", "lqr.schedule_n_M_R = 1"),
])
def test_controller_settings_are_validated(tmp_path, extra, message):
    path = tmp_path / "bad.toml"
    path.write_text(BASE + extra)
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[")):
        load(path)


def test_a_selected_controller_needs_its_gains(tmp_path):
    path = tmp_path / "only_smc.toml"
    path.write_text(BASE + "[simulation]\ncontrollers = [\"SMC\", \"LQR\"]\n")
    sc = load(path)  # LQR's gains are designed, SMC's are set
    with pytest.raises(ScenarioError, match=r"controller ESMC has no \[gains.ESMC\]"):
        sc.with_changes(controllers=["ESMC"])
