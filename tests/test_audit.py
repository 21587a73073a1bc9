"""`sbr-codegen audit`: the paper's model against the Lagrangian model, via the generated code.

One audit run (``--json --out``, 2 s closed-loop runs) is shared by the module; the known
facts are re-derived here independently of sbr_codegen.studies.audit where possible.
"""

import contextlib
import io
import json
from functools import cache

import numpy as np
import pytest
import sympy as sp

from sbr_codegen.cli import main
from sbr_codegen.derivation import lagrange as La
from sbr_codegen.derivation import newton as Nw
from sbr_codegen.derivation import symbols as S
from sbr_codegen.report import audit_md
from sbr_codegen.runtime import compiled as g
from sbr_codegen.studies import audit
from tests import golden

MODELS = ("paper", "lagrangian")
RIDERS = ("nominal", "upper", "lower")
Z6, Z2, Z3 = np.zeros(6), np.zeros(2), np.zeros(3)
RANKS = {"generic": 8, "rest": 6, "no_rider": 7, "yaw_only": 7}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("audit")
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        rc = main(["audit", "--out", str(out), "--json", "--closed-loop-duration", "2"])
    return rc, json.loads(stdout.getvalue()), out


#: The paper's nominal rider and its upper and lower limits (kg, m).
RIDER_VALUES = {"nominal": (80.0, 1.8), "upper": (200.0, 3.0), "lower": (0.0, 0.0)}


def _rider_params(rider):
    return g.params(**dict(zip(("M_R", "L_r"), RIDER_VALUES[rider], strict=True)))


def test_riders_are_the_papers():
    assert audit.riders() == RIDER_VALUES


def _central_differences(model, p, h=1e-6):
    f = g.model(model).dynamics
    A, B = np.empty((6, 6)), np.empty((6, 2))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        A[:, j] = (f(e, Z2, p, Z3) - f(-e, Z2, p, Z3)) / (2 * h)
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        B[:, j] = (f(Z6, e, p, Z3) - f(Z6, -e, p, Z3)) / (2 * h)
    return A, B


def test_exit_status_and_sections(run):
    rc, data, _ = run
    assert rc == 0
    assert list(data) == list(audit.SECTIONS)


@cache
def _sympy_linearization(model: str):
    """(A, B)(p) at the upright from the SymPy model, independently of the generated code."""
    xdot = sp.Matrix(Nw.state_derivative() if model == "paper" else La.state_derivative())
    f = sp.lambdify([S.STATE, S.INPUT, S.PARAMS, S.DISTURBANCE],
                    [xdot.jacobian(S.STATE), xdot.jacobian(S.INPUT)], "numpy")
    return lambda p: tuple(np.array(m, dtype=float) for m in f(Z6, Z2, list(p), Z3))


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("rider", RIDERS)
def test_linearization_is_the_models_jacobian(run, model, rider):
    """Against the SymPy Jacobian at the upright, and central differences of dynamics."""
    _, data, _ = run
    p = _rider_params(rider)
    A = np.array(data["linearization"][model][rider]["A"])
    B = np.array(data["linearization"][model][rider]["B"])
    assert A.shape == (6, 6) and B.shape == (6, 2)
    A_sym, B_sym = _sympy_linearization(model)(p)
    np.testing.assert_allclose(A, A_sym, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(B, B_sym, rtol=1e-12, atol=1e-14)
    A_fd, B_fd = _central_differences(model, p)
    for J, fd in ((A, A_fd), (B, B_fd)):
        np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6 * np.abs(J).max())


@pytest.mark.parametrize("model", MODELS)
@pytest.mark.parametrize("rider", RIDERS)
def test_poles_are_the_roots_of_the_characteristic_polynomial(run, model, rider):
    """The reported poles against the roots of det(sI - A) of the SymPy linearization
    (Berkowitz's characteristic polynomial, not an eigenvalue solver)."""
    ev = run[1]["poles"][model][rider]
    assert len(ev) == 6 and all(len(z) == 2 for z in ev)
    A_sym, _ = _sympy_linearization(model)(_rider_params(rider))
    coeffs = [float(c) for c in sp.Matrix(A_sym).charpoly().all_coeffs()]
    want = np.sort_complex(np.roots(coeffs))
    got = np.sort_complex(np.array([complex(*z) for z in ev]))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-7 * np.abs(want).max())
    assert ev[0][0] == max(z[0] for z in ev) > 0  # the unstable pole first


def test_json_shapes(run):
    _, data, _ = run
    for model in MODELS:
        ident = data["identifiability"][model]
        assert all(type(ident[k]) is int for k in RANKS)
        assert set(ident["singular_values"]) == set(RANKS)
        assert isinstance(ident["explanation"], str) and ident["explanation"]
    assert set(data["passivity"]) == {"paper", "lagrangian", "lagrangian_relative"}
    for v in data["passivity"].values():
        assert isinstance(v["pass"], bool) and len(v["worst_state"]) == 8
    cl = data["closed_loop"]
    assert cl["duration"] == 2.0 and list(cl["cases"]) == [str(n) for n in range(1, 8)]
    for row in cl["cases"].values():
        for plant in MODELS:
            for c in ("ESMC", "SMC"):
                r = row[plant][c]
                assert r["fell"] == (r["fell_at"] is not None)
        assert row["changed"] == [c for c in ("ESMC", "SMC")
                                  if row["paper"][c]["fell"] != row["lagrangian"][c]["fell"]]
    la = data["large_angle"]
    assert [pt["theta_p"] for pt in la["pitch"]] == [0.2, 0.5, 1.0]
    assert [pt["delta"] for pt in la["yaw"]] == [0.2, 0.5, 1.0]


@pytest.mark.parametrize("rider", RIDERS)
def test_yaw_rows_equal_at_upright(run, rider):
    _, data, _ = run
    lin = data["linearization"]
    for mat in ("A", "B"):
        a, b = (np.array(lin[m][rider][mat])[4:] for m in MODELS)
        assert np.all(np.abs(a - b) <= 1e-12 * np.maximum(np.abs(a), np.abs(b)))
    assert data["large_angle"]["upright"][rider]["yaw_rows_equal"]


@pytest.mark.parametrize("rider", ["nominal", "upper"])
def test_pitch_inertia_explains_the_upright_difference(run, rider):
    """The paper's linearisation with Eq 36's J + M L^2 set to the Lagrangian J_pitch
    (through J_v, which enters the paper's model only via J) is the Lagrangian's."""
    _, data, _ = run
    p = _rider_params(rider)
    subs = dict(zip(S.PARAMS, p, strict=True))
    j_lag = float(La.INERTIAS["J_pitch"][0].subs(subs))
    j_paper = float(La.INERTIAS["J_paper_eq36"][0].subs(subs))
    q = p.copy()
    q[g.PARAM_NAMES.index("J_v")] += j_lag - j_paper
    A_l = np.array(data["linearization"]["lagrangian"][rider]["A"])
    B_l = np.array(data["linearization"]["lagrangian"][rider]["B"])
    A_p = np.array(data["linearization"]["paper"][rider]["A"])
    A_q, B_q, _ = g.model("paper").dynamics_jacobians(Z6, Z2, q, Z3)
    np.testing.assert_allclose(A_q, A_l, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(B_q, B_l, rtol=1e-12, atol=1e-14)
    assert abs(A_p[1, 0] - A_l[1, 0]) > 0.5 * A_l[1, 0]  # the difference is real
    up = data["large_angle"]["upright"][rider]
    assert up["J_pitch_lagrangian"] == pytest.approx(j_lag, rel=1e-12)
    assert up["J_pitch_paper_eq36"] == pytest.approx(j_paper, rel=1e-12)
    assert up["max_rel_diff_after"] < 1e-12 < up["max_rel_diff_before"]


def test_documented_upright_numbers(run):
    up = run[1]["large_angle"]["upright"]["nominal"]
    assert up["dtheta_ddot_dtheta"]["lagrangian"] == pytest.approx(27.14, abs=5e-3)
    assert up["dtheta_ddot_dtheta"]["paper"] == pytest.approx(9.86, abs=5e-3)
    assert up["J_pitch_lagrangian"] == pytest.approx(109.455, abs=1e-3)
    assert up["J_pitch_paper_eq36"] == pytest.approx(169.332, abs=1e-3)


def test_large_angle_attribution_closes(run):
    """Each difference is explained: rebuilding the paper's model reproduces the generated
    one, the parts sum to the total, and what is left after removing the causes is zero."""
    la = run[1]["large_angle"]
    for pt in la["pitch"]:
        assert pt["rebuild_error"] < 1e-12
        assert pt["residual_vs_relative"] < 1e-12
        a = pt["attribution"]
        for q, total in a["total"].items():
            assert abs(a["residual"][q]) <= 1e-12 * max(1.0, abs(total))
        assert abs(a["sin2_factor"]["theta_p_ddot(u=0)"]) < 1e-12  # C_theta = 0 here
        x = pt["x"]
        assert x[0] == pt["theta_p"] and x[1] > 0 and x[2:] == [0, 0, 0, 0]
    # The (1 + sin^2) factor changes the voltage gain, more at larger theta_p.
    gains = [p["attribution"]["sin2_factor"]["dtheta_p_ddot/dv_theta"] for p in la["pitch"]]
    assert 0 < gains[0] < gains[1] < gains[2]
    for pt in la["yaw"]:
        a = pt["attribution"]
        tot = a["total"]["ddelta_ddot/dv_delta"]
        assert tot > 1e-4  # the models differ away from delta = 0 ...
        assert abs(a["residual"]["ddelta_ddot/dv_delta"]) < 1e-12  # ... by J_delta cos^2 only
    # The yaw gain ratio is the body-inertia change: independently, at delta = 1 rad.
    v = la["yaw"][-1]["values"]
    assert v["lagrangian"]["ddelta_ddot/dv_delta"] == pytest.approx(
        v["paper_J_delta_cos2"]["ddelta_ddot/dv_delta"], rel=1e-12)


def test_passivity(run):
    ps = run[1]["passivity"]
    assert ps["lagrangian_relative"]["pass"] and ps["lagrangian_relative"]["n_injecting"] == 0
    assert not ps["lagrangian"]["pass"]  # Eq 29's absolute EMF injects energy ...
    for v in ps.values():
        assert v["within_bound"]  # ... but never more than its bound
        assert v["motor_off_max_relative_rate"] < 1e-12  # E is the model's own energy
    # Energy balance at the worst state: with v = 0 the only power source is the two motor
    # couples, C_i = -(K_m K_e / r + K_f) w_i between wheel i (speed w_i) and the chassis,
    # so dE/dt = sum C_i (w_i - theta_p_dot), w_i = (x_wm_dot +- D/2 sec^2(delta) delta_dot)/R.
    w = ps["lagrangian"]["worst_state"]
    n = S.NOMINAL
    b = n["K_m"] * n["K_e"] / n["r"] + n["K_f"]
    sway = n["D"] / 2 * w["delta_dot"] / np.cos(w["delta"]) ** 2
    wheels = [(w["x_wm_dot"] + side * sway) / n["R"] for side in (1, -1)]
    power = sum(-b * wi * (wi - w["theta_p_dot"]) for wi in wheels)
    assert ps["lagrangian"]["worst_power"] == pytest.approx(power, rel=1e-9)
    assert power > 0  # the absolute-speed EMF injects energy at this state


def test_ranks(run):
    for model in MODELS:
        ident = run[1]["identifiability"][model]
        assert {k: ident[k] for k in RANKS} == RANKS


def test_out_writes_every_file(run, update_goldens):
    _, data, out = run
    for name in ("audit.md", "audit.json", *audit_md.FIGURES):
        assert (out / name).stat().st_size > 0
    for name in audit_md.FIGURES:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / "audit.json").read_text()) == data
    md = (out / "audit.md").read_text()
    golden.check("audit_2s/audit.md", md, update_goldens)
    assert not list(out.glob(".*"))  # no temp files left


def test_terminal_summary(run, update_goldens):
    """Every number of the terminal summary, to its printed digits (a golden file)."""
    text = audit_md.summary(run[1], audit.riders())
    golden.check("audit_2s/summary.txt", text, update_goldens)


@pytest.mark.parametrize("argv", [["--closed-loop-duration", "-1"],
                                  ["--closed-loop-duration", "0"],
                                  ["--closed-loop-duration", "nan"],
                                  ["--closed-loop-duration", "soon"],
                                  ["--closed-loop-duration", "1e-9"],
                                  ["--bogus"]])
def test_bad_usage_exits_2_with_one_line(capsys, argv):
    assert main(["audit", *argv]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1 and "Traceback" not in captured.err


def test_out_must_be_a_folder(capsys, tmp_path):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["audit", "--out", str(target), "--closed-loop-duration", "1"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_the_large_angle_points_are_where_they_say(run):
    """The large-angle section names its rider; each yaw point turns at rest in pitch and
    travel (only delta and delta_dot set), as each pitch point moves in pitch only."""
    la = run[1]["large_angle"]
    assert la["rider"] == "nominal" and la["rate"] == audit.RATE
    assert [pt["delta"] for pt in la["yaw"]] == list(audit.YAW_ANGLES)
    for pt in la["yaw"]:
        assert pt["x"] == [0, 0, 0, 0, pt["delta"], audit.RATE]


def test_the_figures_grids_span_their_ranges():
    """The pole figure's M_R (0-250 kg) and L_r (0-3 m) axes and the large-angle curves'
    0-1.2 rad axes have the points asked for, from end to end."""
    sweep = audit.pole_sweep(5)
    np.testing.assert_array_equal(sweep["M_R"], np.linspace(0, 250, 5))
    np.testing.assert_array_equal(sweep["L_r"], np.linspace(0, 3, 5))
    assert all(len(v) == 5 for part in ("vs_M_R", "vs_L_r") for v in sweep[part].values())
    curves = audit.large_angle_curves(4)
    for axis in ("theta_p", "delta"):
        np.testing.assert_array_equal(curves[axis], np.linspace(0.0, 1.2, 4))
    assert len(curves["pitch"]) == len(curves["yaw"]) == 4


def test_the_pitch_gain_with_the_lagrangian_inertia_is_the_lagrangians(run):
    """d(theta_ddot)/d(theta) of the paper's model with the Lagrangian's pitch inertia is
    the Lagrangian's (the linearisations agree to 1e-12, as above), not the paper's."""
    for rider in RIDERS:
        d = run[1]["large_angle"]["upright"][rider]["dtheta_ddot_dtheta"]
        assert d["paper_with_lagrangian_inertia"] == pytest.approx(d["lagrangian"], rel=1e-12)


def test_closed_loops_beyond_the_limits_are_refused_before_running():
    """The API's own guard (the CLI refuses first, naming its option): one line ending
    with what to do."""
    from sbr_codegen.runtime.scenario import ScenarioError
    with pytest.raises(ScenarioError, match=r"the audit's closed loops: .* would take .*; "
                                            r"use a shorter duration$"):
        audit.closed_loop(1e9)
