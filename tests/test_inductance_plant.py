"""paper_inductance as the true plant (runtime/plants/inductance.py, csrc/extended_plant.c):
it converges to the paper's model as L_i -> 0 at first order, every controller runs on
it through the compiled rollout, the batch path and the per-step Python loop alike, and
a non-physical L_i is refused in one line with exit 2."""

import json

import numpy as np
import pytest

from sbr_codegen.baselines import per_step
from sbr_codegen.cli import main
from sbr_codegen.runtime import compiled as g
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.controllers import REGISTRY
from sbr_codegen.runtime.plants import inductance
from sbr_codegen.runtime.scenario import ScenarioError, load_case
from tests.test_closed_loops import TOLERANCE, _assert_same_run

MODEL = inductance.MODEL
_R = g.PARAM_NAMES.index("r")


def on_variant(sc, L_i: float):
    return sc.with_changes(model=MODEL).with_robot(L_i=L_i)


@pytest.mark.parametrize("controller", list(REGISTRY))
def test_the_closed_loop_converges_to_the_papers_at_first_order_in_L_i(controller):
    """Case 1 over 2 s: the largest state difference to the paper's plant, per state,
    halves with L_i (tau = L_i / r from 10 to 80 us, far below Ts = 1 ms). The currents
    relax onto Eq 43 within tau (a singular perturbation), so the slow states differ by
    O(L_i); measured ratios 1.992-2.001 over the four controllers."""
    sc = load_case(1).with_changes(duration=2.0)
    paper = sim.simulate(sc, controller)
    r = sc.plant_params()[_R]
    errs = []
    for tau in (1e-5, 2e-5, 4e-5):
        run = sim.simulate(on_variant(sc, tau * r), controller)
        assert run.fell_at == paper.fell_at and run.x.shape == paper.x.shape
        errs.append(np.abs(run.x - paper.x).max(axis=0))
    errs = np.array(errs)
    assert np.all(errs > 0)  # the variant is not the paper's model at L_i > 0
    ratios = errs[1:] / errs[:-1]
    # first order: 2 up to the O(L_i^2) term (1e-2 of it at the largest L_i here); an
    # error of order L_i^0.9 or L_i^1.1 would give 1.87 or 2.14
    assert np.all(np.abs(ratios - 2) < 0.02), ratios


def test_at_L_i_zero_the_variant_is_the_papers_model_bit_for_bit():
    sc = load_case(1).with_changes(duration=1.0)
    for controller in ("ESMC", "LQR"):
        a, b = sim.simulate(sc, controller), sim.simulate(on_variant(sc, 0.0), controller)
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.u, b.u)


def test_the_variant_reads_its_parameters_as_doubles_whatever_their_array_type():
    """The C plant points at the parameters: given as float32 (or any other dtype) they
    are converted, not reinterpreted, so the run is that of the same values in float64."""
    sc = on_variant(load_case(1).with_changes(duration=0.5), 1e-3)
    p32 = sc.plant_params().astype(np.float32)
    a = sim.simulate(sc, "SMC", p_plant=p32)
    b = sim.simulate(sc, "SMC", p_plant=p32.astype(np.float64))
    assert a.fell_at is None
    np.testing.assert_array_equal(a.x, b.x)


@pytest.mark.parametrize("controller", list(REGISTRY))
def test_every_controller_runs_on_the_variant_and_agrees_with_the_per_step_loop(controller):
    """The compiled rollout (the C plant keeps the eight states, reports six) against the
    per-step Python loop over the same generated functions (which keeps them in NumPy):
    the same run to rounding, on the upper limit with case 4's gains at L_i = 1 mH
    (tau = Ts)."""
    sc = on_variant(load_case(4).with_changes(duration=2.0), 1e-3)
    fast = sim.simulate(sc, controller)
    assert np.isfinite(fast.x).all() and fast.fell_at is None
    _assert_same_run(per_step.run(sc, controller), fast, TOLERANCE["per_step"])


def test_the_batch_path_gives_each_run_its_own_currents():
    """Runs of the variant at different inductances in one threaded batch: each summary
    is that of the run alone (each plant keeps its own eight-state buffer)."""
    sc = load_case(4).with_changes(duration=1.0)
    scs = [on_variant(sc, L) for L in (1e-4, 1e-3, 1e-2, 1e-1)]
    preps = [sim.prepare(s, c) for s in scs for c in ("ESMC", "SMC")]
    batch = sim.simulate_batch(preps, n_threads=2)
    alone = [sim.summarize(s, c) for s in scs for c in ("ESMC", "SMC")]
    assert batch == alone
    assert len({json.dumps(s, sort_keys=True) for s in batch}) == len(batch)


def test_the_substeps_resolve_the_currents_time_constant():
    sc = on_variant(load_case(1), 1e-3)  # tau = 1 ms = Ts
    ind = sc.inductance
    assert inductance.steps_per_period(sc) == max(
        ind.min_substeps, round(sc.simulation.Ts / (ind.step_per_tau * 1e-3)))
    assert inductance.steps_per_period(on_variant(load_case(1), 10.0)) == ind.min_substeps
    assert inductance.steps_per_period(on_variant(load_case(1), 0.0)) == \
        sc.simulation.substeps  # the paper's plant
    assert inductance.tau(g.params(L_i=1e-3, r=2.5)) == pytest.approx(4e-4)  # L_i / r
    many = on_variant(load_case(1), 10.0).with_changes(substeps=ind.min_substeps + 7)
    assert inductance.steps_per_period(many) == ind.min_substeps + 7  # the scenario's, if more


def _scenario(tmp_path, L_i: str) -> str:
    path = tmp_path / "ind.toml"
    path.write_text(f'[robot]\nL_i = {L_i}\n[simulation]\nmodel = "{MODEL}"\n'
                    '[rider]\nM_R = 200.0\nL_r = 3.0\n'
                    '[gains.ESMC]\nK_theta = 2.0\na_theta = 1.0\nK_delta = 1.0\n'
                    'a_delta = 1.0\n[gains.SMC]\nK_theta = 50.0\na_theta = 1.0\n'
                    'K_delta = 1.0\na_delta = 1.0\n')
    return str(path)


@pytest.mark.parametrize("L_i, words", [
    ("-1e-3", "robot.L_i = -0.001 is not allowed; expected"),
    ("nan", "robot.L_i = nan is not allowed; expected"),
    ("inf", "robot.L_i = inf is not allowed; expected"),
    ("1e-300", "RK4 substeps per period"),
])
def test_a_non_physical_inductance_is_refused_in_one_line(tmp_path, capsys, L_i, words):
    out = tmp_path / "out"
    code = main(["simulate", "--scenario", _scenario(tmp_path, L_i), "--out", str(out),
                 "--duration", "0.01"])
    err = capsys.readouterr().err
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_a_physical_inductance_runs_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", "--scenario", _scenario(tmp_path, "0.002"), "--out", str(out),
                 "--duration", "0.5", "--summary-only"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"]["simulation"]["model"] == MODEL
    assert summary["settings"]["robot"]["L_i"] == 0.002
    assert "inductance" in summary["settings"]


def test_with_robot_refuses_a_negative_inductance():
    with pytest.raises(ScenarioError, match=r"robot\.L_i"):
        load_case(1).with_robot(L_i=-1.0)


def test_the_default_substeps_pass_the_convergence_study_and_coarser_ones_err_more():
    """bench/inductance.py on 2 s of case 4 (ESMC, LQR; tau = Ts and 10 Ts): the defaults
    are within the substep tolerance of the reference runs, and the coarsest pair of the
    grid is further from them (the study measures discretisation, not noise)."""
    from sbr_codegen.bench import inductance as study

    sc = load_case(4).with_changes(duration=2.0)
    d = sc.inductance
    res = study.convergence_study([sc], ("ESMC", "LQR"), tau_over_ts=(1.0, 10.0),
                                  steps_per_tau=(0.5, d.step_per_tau),
                                  min_substeps=(1, d.min_substeps), n_threads=2)
    default = res["worst"][f"{d.step_per_tau:g}/{d.min_substeps}"]
    coarse = res["worst"]["0.5/1"]
    assert default["within_tolerance"]
    assert coarse["theta_p_error_max"] > 10 * default["theta_p_error_max"] > 0


def test_a_sweep_runs_on_the_variant(tmp_path):
    """The sweep (the batch rollout over riders) on the variant at L_i = 2 mH: each
    point's summary is that of the single run at that rider."""
    from sbr_codegen.runtime.scenario import load

    out, path = tmp_path / "sweep", _scenario(tmp_path, "0.002")
    assert main(["sweep", "--scenario", path, "--mr", "0:200:2", "--lr", "0:3:2",
                 "--duration", "2", "--controllers", "ESMC", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    sc = load(path).with_changes(duration=2.0)
    for i, M_R in enumerate(summary["grid"]["M_R"]):
        for j, L_r in enumerate(summary["grid"]["L_r"]):
            alone = sim.summarize(sc.with_changes(M_R=M_R, L_r=L_r), "ESMC")
            for key in ("M_R_hat", "L_r_hat", "max_abs_v_theta"):
                assert summary["ESMC"][key][i][j] == alone[key], (M_R, L_r, key)
    paper = sim.summarize(sc.with_changes(M_R=200.0, L_r=3.0, model="paper"), "ESMC")
    assert summary["ESMC"]["max_abs_v_theta"][1][1] != paper["max_abs_v_theta"]  # the variant ran
