"""Hand-written mutants of what mutmut cannot reach, each with the tests that must kill it.

mutmut 3 mutates Python function bodies only. Left to this list: the C runtime
(``runtime/csrc/rollout.c``, rebuilt on import because the library is named after its
sources' hash), module-level definitions (the scenario loader's rules, the derivation's
auxiliary definitions) and the inputs of the generated code, which only take effect after
``make regenerate`` (``regenerate=True``: the copy is regenerated before its tests run).
Each mutant is one exact text replacement (``old`` must occur exactly once) in a fresh
copy of the tree; it is killed when its tests fail.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from tests.mutation.workspace import copy_tree, replace_once

ROLLOUT = "sbr_codegen/runtime/csrc/rollout.c"
FUNCTIONS = "sbr_codegen/codegen/functions.py"
UPDATE = "sbr_codegen/codegen/measurement_update.py"
SECTIONS = "sbr_codegen/runtime/scenario/sections.py"
RULE_CHECKS = "sbr_codegen/runtime/scenario/rules.py"
NEWTON = "derivation/newton.py"
CLOSED = "tests/test_closed_loops.py"
NONFINITE = "tests/test_nonfinite.py"
MUJOCO_C = "sbr_codegen/runtime/plants/csrc/mujoco_plant.c"
MUJOCO = "tests/test_mujoco_plant.py"
SUMMARIES = "tests/test_sweep_summaries.py"
RULES = "tests/test_scenario_rules.py"
TEST_TIMEOUT = 900  # s per mutant (regeneration, rebuild and tests)
#: What ``--hand-tests suite`` runs instead of each mutant's own tests: the whole suite but
#: for the installed-wheel and benchmark tests, which can kill none of these mutants.
SUITE = ("tests", "--ignore=tests/test_wheel.py", "--ignore=tests/test_bench.py")


@dataclass(frozen=True)
class HandMutant:
    id: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]
    bug: str  # the bug this mutant stands for
    regenerate: bool = False


MUTANTS: tuple[HandMutant, ...] = (
    # --- the C runtime: fall detection ------------------------------------------------
    HandMutant("rollout_no_finiteness_checks", ROLLOUT,
               "if (!finite_all(xn, NX) || fabs(xn[0]) >= HALF_PI || !finite_all(u, 2) ||\n"
               "      !finite_ekf(xa_p, P, n))",
               "if (fabs(xn[0]) >= HALF_PI)", (NONFINITE,),
               "every isfinite check of the fall detection removed"),
    HandMutant("rollout_no_state_finiteness_check", ROLLOUT,
               "if (!finite_all(xn, NX) || fabs", "if (fabs", (NONFINITE,),
               "a non-finite plant state is not a fall"),
    HandMutant("rollout_no_covariance_finiteness_check", ROLLOUT,
               "  if (n == NXA) return finite_all(xa, NXA) & finite_all(P, NXA * NXA);\n"
               "  return finite_all(xa, n) & finite_all(P, n * n);",
               "  return finite_all(xa, n);", (NONFINITE,),
               "a non-finite EKF covariance is not a fall"),
    HandMutant("rollout_fall_angle", ROLLOUT, "fabs(xn[0]) >= HALF_PI",
               "fabs(xn[0]) >= 2 * HALF_PI",
               (f"{CLOSED}::test_reference_falls_at_the_same_step",),
               "the fall threshold abs(theta_p) >= pi/2 moved"),
    # --- the C runtime: one controller period -------------------------------------------
    HandMutant("rollout_noise_not_per_step", ROLLOUT, "c->noise[k * NX + i]", "c->noise[i]",
               (f"{CLOSED}::test_reference_with_noise_saturation_and_disturbance",),
               "every period measures with the first noise sample"),
    HandMutant("rollout_esmc_uses_prediction", ROLLOUT, "p_hat[IDX_MR] = xa_u[XA_MR];",
               "p_hat[IDX_MR] = xa[XA_MR];",
               (f"{CLOSED}::test_reference_reproduces_the_compiled_run",),
               "ESMC's controller sees the predicted, not the updated, rider mass"),
    HandMutant("rollout_clip_one_sided", ROLLOUT,
               "double vl = fmin(fmax(v[4], -c->v_max), c->v_max)",
               "double vl = fmax(v[4], -c->v_max)",
               (f"{CLOSED}::test_reference_with_noise_saturation_and_disturbance",),
               "the left wheel's voltage is clipped from below only"),
    HandMutant("rollout_disturbance_not_per_step", ROLLOUT, "c->dist + (size_t)k * 3", "c->dist",
               (f"{CLOSED}::test_reference_with_noise_saturation_and_disturbance",),
               "every period sees the first disturbance sample"),
    HandMutant("rollout_substep_is_the_period", ROLLOUT, "double h = Ts / g->substeps",
               "double h = Ts", (f"{CLOSED}::test_reference_with_several_substeps",),
               "each RK4 substep integrates a whole period"),
    HandMutant("rollout_ekf_predicts_with_true_plant", ROLLOUT,
               "L->p_ekf = c->p_ctrl;",
               "L->p_ekf = ((const sbr_generated_plant *)c->plant.ctx)->p;",
               (f"{CLOSED}::test_reference_with_friction_in_the_plant",),
               "the EKF predicts with the true plant's parameters"),
    # --- the MuJoCo plant (C) ----------------------------------------------------------
    HandMutant("mujoco_yaw_sign", MUJOCO_C, "double turn = -atan2(f[1], f[0]) - r->delta;",
               "double turn = atan2(f[1], f[0]) - r->delta;",
               (f"{MUJOCO}::test_reset_measures_the_initial_state",
                f"{MUJOCO}::test_first_period_voltages_equal_the_generated_plants"),
               "MuJoCo's heading read as delta without the paper's sign (Eq 21)"),
    HandMutant("mujoco_x_wm_dot_without_pitch", MUJOCO_C,
               "x[X_XD] = mm->R * (qd + thd);", "x[X_XD] = mm->R * qd;",
               (f"{MUJOCO}::test_linearisation_matches_the_lagrangian_relative_model",),
               "x_wm_dot from the hinge speeds alone (relative to the chassis, not Eq 20's)"),
    HandMutant("mujoco_rolls_on_the_nominal_radius", MUJOCO_C,
               "double R_eff = mm->R - 0.5 * (mm->R - z)", "double R_eff = mm->R",
               (f"{MUJOCO}::test_linearisation_matches_the_lagrangian_relative_model",),
               "the robot placed rolling on R instead of the contact's R - pen/2"),
    # --- the C runtime: the online summary of a sweep -----------------------------------
    HandMutant("summary_settling_off_by_one", ROLLOUT,
               "if (e > c->settle_band) s.last_outside_band = k;",
               "if (e > c->settle_band) s.last_outside_band = k + 1;", (SUMMARIES,),
               "the sweep's settling time one step late"),
    HandMutant("summary_no_final_band_check", ROLLOUT,
               "  if (!s.fell && pitch_error(c, k, x) > c->settle_band) s.last_outside_band = k;\n",
               "",
               (SUMMARIES,), "a run that ends outside the band counts as settled"),
    HandMutant("summary_pitch_without_reference", ROLLOUT,
               "return fabs(x[0] - c->ref[(size_t)row * NREF]);", "return fabs(x[0]);",
               ("tests/test_slope.py",), "the sweep's pitch metrics blind to the pitch reference"),
    HandMutant("summary_v_theta_from_wrong_input", ROLLOUT,
               "if (fabs(u[0]) > s.max_abs_v_theta) s.max_abs_v_theta = fabs(u[0]);",
               "if (fabs(u[1]) > s.max_abs_v_theta) s.max_abs_v_theta = fabs(u[1]);", (SUMMARIES,),
               "max abs(v_theta) taken from u[1] (v_delta)"),
    HandMutant("summary_skip_exclusive", ROLLOUT, "k * c->Ts >= c->skip", "k * c->Ts > c->skip",
               (SUMMARIES,), "the sample at t = skip left out of max abs(theta_p) after skip"),
    HandMutant("summary_x_wm_end_wrong_state", ROLLOUT, "s.x_wm_end = x[2];", "s.x_wm_end = x[3];",
               (SUMMARIES,), "x_wm at the end read from x_wm_dot"),
    HandMutant("batch_skips_runs", ROLLOUT, "i < j->n; i += j->stride)",
               "i < j->n; i += j->stride + 1)",
               (SUMMARIES,
                "tests/test_rollout.py::test_batch_results_independent_of_batch_size_and_threads"),
               "a batch thread skips some of its runs"),
    # --- generated-code inputs (regenerated) --------------------------------------------
    HandMutant("friction_sign_newton", NEWTON, "return K_m * current - K_f * theta_W_dot",
               "return K_m * current + K_f * theta_W_dot", ("tests/test_friction.py",),
               "the sign of the friction K_f in the motor torque (Eq 31)", regenerate=True),
    HandMutant("friction_sign_lagrange", "derivation/lagrange.py",
               "return S.K_m * (v - S.K_e * omega) / S.r - S.K_f * omega",
               "return S.K_m * (v - S.K_e * omega) / S.r + S.K_f * omega",
               ("tests/test_friction.py",),
               "the sign of K_f in the Lagrangian model's motor torque", regenerate=True),
    HandMutant("yaw_inertia_eq5", NEWTON, "J_delta: M * D**2 / 12", "J_delta: M * D**2 / 6",
               ("tests/test_derivation.py",), "the chassis yaw inertia of Eq 5", regenerate=True),
    HandMutant("rider_inertia_eq26", NEWTON, "J_r: M_R * L_r**2 / 3", "J_r: M_R * L_r**2 / 12",
               ("tests/test_derivation.py",), "the rider's inertia of Eq 26", regenerate=True),
    HandMutant("reaching_law_sign", "derivation/smc.py", "-S.K_theta * sp.tanh(S_theta)",
               "S.K_theta * sp.tanh(S_theta)", ("tests/test_derivation.py",),
               "the sign of the pitch reaching law (Eq 63)", regenerate=True),
    HandMutant("joseph_to_simple_update", UPDATE,
               "P_new = symmetric_from_upper(I_KH @ P @ I_KH.T + K @ R @ K.T)",
               "P_new = symmetric_from_upper(I_KH @ P)", ("tests/test_ekf.py",),
               "the batch Joseph update replaced by the simple (I - KH) P form", regenerate=True),
    HandMutant("sequential_update_without_the_closed_form_row", UPDATE,
               "measured = r * k[b if a == j else a]",
               "measured = P[a][b] - k[a] * c[b]",
               ("tests/test_ekf.py",),
               "the measured entry's row of the channel-by-channel update by the simple form "
               "(P_ab - k_a c_b) instead of the Joseph form's r k", regenerate=True),
    HandMutant("no_estimate_projection", FUNCTIONS,
               "return ca.vertcat(xa[:NX], ca.fmax(xa[NX:NXA], 0), xa[NXA:])", "return xa",
               ("tests/test_ekf.py",),
               "the EKF's (M_R, L_r) no longer projected onto >= 0", regenerate=True),
    HandMutant("rollout_diagonal_R_ignores_correlations", ROLLOUT, "  return !off;",
               "  return 1;", (f"{CLOSED}::test_reference_with_a_full_measurement_covariance",),
               "a full R taken as its diagonal (the channel-by-channel update)"),
    HandMutant("predict_without_process_noise", FUNCTIONS,
               "ca.horzcat(M[:, NX:].T, P[NX:, NX:])) + Q", "ca.horzcat(M[:, NX:].T, P[NX:, NX:]))",
               (f"{CLOSED}::test_reference_reproduces_the_compiled_run",),
               "the EKF prediction drops Q", regenerate=True),
    HandMutant("rk4_weights", FUNCTIONS, "return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)",
               "return x + dt / 6 * (k1 + 2 * k2 + k3 + 2 * k4)",
               ("tests/test_generated.py::test_rk4_step_is_classical_rk4_of_dynamics",),
               "wrong RK4 weights in the generated step", regenerate=True),
    # --- module-level definitions: the printed-form assumptions, the scenario rules -----
    HandMutant("paper_assumes_friction", "derivation/check.py",
               "PAPER_ASSUMPTIONS = {S.K_f: 0, S.alpha_slope: 0}",
               "PAPER_ASSUMPTIONS = {S.alpha_slope: 0}", ("tests/test_derivation.py",),
               "the printed forms compared without the paper's K_f = 0"),
    HandMutant("paper_assumes_flat_floor", "derivation/check.py",
               "PAPER_ASSUMPTIONS = {S.K_f: 0, S.alpha_slope: 0}",
               "PAPER_ASSUMPTIONS = {S.K_f: 0}", ("tests/test_derivation.py",),
               "the printed forms compared without the paper's flat floor"),
    HandMutant("rule_Ts_nonnegative", SECTIONS, '"a sampling time > 0 s", positive)',
               '"a sampling time > 0 s", nonnegative)', (RULES,), "Ts = 0 accepted"),
    HandMutant("rule_substeps", RULE_CHECKS,
               "    return 1 <= v <= C_INT_MAX", "    return 0 <= v <= C_INT_MAX", (RULES,),
               "substeps = 0 accepted"),
    HandMutant("rule_model", SECTIONS, "lambda v: v in PLANTS)", "lambda v: True)", (RULES,),
               "an unknown plant model accepted"),
    HandMutant("rule_v_max", SECTIONS, '"a voltage > 0 V", positive)',
               '"a voltage > 0 V", anything)', (RULES,), "v_max <= 0 accepted"),
    HandMutant("rule_seed", SECTIONS, '"an integer >= 0", nonnegative)',
               '"an integer >= 0", anything)', (RULES,), "a negative noise seed accepted"),
    HandMutant("rule_noise_std", SECTIONS, 'standard deviations >= 0",\n'
               '                                       nonnegative',
               'standard deviations >= 0",\n                                       anything',
               (RULES,), "negative noise standard deviations accepted"),
    HandMutant("rule_P0_diag", SECTIONS, '"a list of 8 variances > 0", positive',
               '"a list of 8 variances > 0", nonnegative', (RULES,),
               "a zero initial variance accepted"),
)


@dataclass
class HandResult:
    mutant: HandMutant
    status: str  # killed | survived | error
    seconds: float
    detail: str = ""


def _python(args: list[str], cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTEST_ADDOPTS", "SBR_CODEGEN_CACHE", "MUTANT_UNDER_TEST")}
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=timeout)


def run_one(source: Path, work: Path, m: HandMutant,
            tests: tuple[str, ...] | None = None) -> HandResult:
    """Apply ``m`` in a fresh copy at ``work``, regenerate if needed, run its tests (or
    ``tests``, e.g. :data:`SUITE`)."""
    t0 = time.perf_counter()
    tests = m.tests if tests is None else tests
    missing = [t for t in tests if not t.startswith("-")
               and not (source / t.split("::")[0]).exists()]
    if missing:
        return HandResult(m, "error", 0.0, f"missing tests {missing}")
    copy_tree(source, work)
    try:
        replace_once(work / m.path, m.old, m.new)
        if m.regenerate:
            gen = _python(["-m", "sbr_codegen.codegen.emit", "--out", "generated"], work,
                          TEST_TIMEOUT)
            if gen.returncode != 0:  # the generator itself rejects the mutant: killed
                return HandResult(m, "killed", time.perf_counter() - t0, "make regenerate failed")
        proc = _python(["-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests], work,
                       TEST_TIMEOUT)
    except subprocess.TimeoutExpired:
        return HandResult(m, "killed", time.perf_counter() - t0, "timeout")
    except ValueError as exc:
        return HandResult(m, "error", time.perf_counter() - t0, str(exc))
    seconds = time.perf_counter() - t0
    last = (proc.stdout.strip().splitlines() or [""])[-1]
    if proc.returncode in (0, 5):
        status = "survived" if proc.returncode == 0 else "error"
        return HandResult(m, status, seconds, last)
    return HandResult(m, "killed", seconds, last)


def run_all(source: Path, work: Path, jobs: int, only: tuple[str, ...] | None = None,
            tests: tuple[str, ...] | None = None) -> list[HandResult]:
    """Every hand mutant (or those named in ``only``), ``jobs`` at a time."""
    chosen = [m for m in MUTANTS if only is None or m.id in only]
    with tempfile.TemporaryDirectory(dir=work) as tmp, ThreadPoolExecutor(jobs) as pool:
        futures = [pool.submit(run_one, source, Path(tmp) / m.id, m, tests) for m in chosen]
        return [f.result() for f in futures]
