"""`sbr-codegen bench [--json] [--quick]` (`make bench`): speed and memory against the
baselines, measured side by side in one process, printed as ratios to the targets."""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (for tests)")


def run(args: argparse.Namespace) -> int:
    from sbr_codegen.bench import suite  # the NumPy baseline loads SymPy: not at startup
    from sbr_codegen.studies import replay_speed

    res = suite.run_bench(args.quick, reproduce_wall=_reproduce_wall)
    res["replay"] = replay_speed.measure(args.quick)
    if args.json:
        print(json.dumps(res, indent=1, allow_nan=False))
        return 0
    u, sub = res["us_per_step"], res["substeps"]
    print(f"{res['date']} on {res['machine']}")
    print(f"closed-loop step [µs]: baseline {u['baseline']:.1f}, per-step calls "
          f"{u['per_step_calls']:.1f}, rollout {u['rollout']:.2f} (summary only "
          f"{u['summary_only']:.2f}) at {sub['substeps']} plant "
          f"/ {sub['ekf_substeps']} EKF substeps  "
          f"(speed-up {res['speedup_vs_baseline']:.0f}x vs baseline, "
          f"{res['speedup_vs_per_step_calls']:.0f}x vs per-step calls)")
    print(f"seven-case reproduction (14 runs): {res['reproduce_seconds']:.2f} s simulating; "
          f"the whole `reproduce` command {res['reproduce_wall_seconds']:.2f} s wall, "
          f"{res['reproduce_cpu_seconds']:.2f} s CPU (load {res['load_average']:.2f}; seconds per "
          "part, summed over its processes: " + ", ".join(
              f"{k} {v:.2f}" for k, v in res["reproduce_profile_seconds"].items()) + ")")
    r = res["sweep_runs_per_second"]
    print(f"sweep: {r['1']:.1f} runs/s on 1 core, {r['2']:.1f} runs/s on 2; 10,000 x 10 s "
          f"projected {res['sweep_10000x10s_seconds_projected']:.0f} s")
    print("per controller (case 4), µs/step: " + ", ".join(
        f"{c} {v:.2f}" for c, v in res["us_per_step_by_controller"].items())
        + "; sweep runs/s on 2 cores: " + ", ".join(
        f"{c} {v:.1f}" for c, v in res["sweep_runs_per_second_by_controller"].items()))
    print(f"make regenerate: {_s(res['regenerate_seconds'])}; derivation + check: "
          f"{_s(res['derive_and_check_seconds'])}; peak memory {res['peak_memory_mb']:.0f} MB")
    print("C ns/call: " + ", ".join(f"{k} {v:.0f}" for k, v in res["c_ns_per_call"].items()))
    print("Python µs/call: " + ", ".join(f"{k} {v:.1f}"
                                         for k, v in res["python_us_per_call"].items()))
    f = res["python_face"]
    for tool, row in (("compiled face", f["compiled"]), ("lambdify", f["lambdify"]),
                      ("CasADi Function", f["casadi_function"])):
        print(f"{tool}: single call [µs] " + ", ".join(
            f"{k} {v:.2f}" for k, v in row["single_call_us"].items()) + f"; batch of "
            f"{f['batch_points']} [ns/point] " + ", ".join(
            f"{k} {v:.0f}" for k, v in row["batch_ns_per_point"].items()))
    _print_convergence(res["convergence"])
    _print_mujoco(res["mujoco"])
    se = res["sensors"]
    print(f"controller period [µs CPU] (ESMC + EKF, case {se['case']}) by sensor set: "
          + ", ".join(
        f"{n} {v:.2f} ({se['period_ratio_to_full_state'][n]:.2f}x)"
        for n, v in se["us_per_period_by_sensor_set"].items()) + " (target: <= 1.5x)")
    rp = res["replay"]
    print(f"replay of {rp['rows']:,} rows [CPU s]: read {rp['read_seconds']:.2f}, EKF pass "
          f"{rp['replay_ekf_seconds']:.2f} (target {replay_speed.TARGETS['replay_ekf_seconds']:g}),"
          f" fit of {', '.join(replay_speed.FIT)} {rp['replay_fit4_seconds']:.1f} in "
          f"{rp['fit_passes']} passes (target {replay_speed.TARGETS['replay_fit4_seconds']:g})")
    print("measured / target: " + ", ".join(f"{k} {v:.2f}" for k, v in
                                             res["ratio_to_target"].items() if v is not None))
    return 0


def _reproduce_wall(quick: bool) -> tuple[float, float, dict[str, float]]:
    """Wall and CPU seconds (user + system, its worker processes included) of the whole
    `sbr-codegen reproduce` in a fresh process (files and figures included; ``quick``: 1 s
    cases), and its seconds per part (summary.json's ``profile_seconds``: summed over its
    processes, so they overlap)."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "sbr_codegen", "reproduce", "--out", tmp,
               *(["--duration", "1"] if quick else [])]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
        profile = json.loads((Path(tmp) / "summary.json").read_text())["profile_seconds"]
    return wall, cpu, profile


def _print_convergence(conv: dict) -> None:
    """The worst error over the cases per substep count, against the reference runs."""
    tol = conv["tolerance"]
    print(f"substep convergence vs {conv['reference_substeps']} substeps (worst over cases; "
          f"tolerance {tol['theta_p_rad']:g} rad on theta_P, {tol['estimate_of_nominal']:g} "
          "of nominal on the estimates):")
    for setting, by_count in conv["worst"].items():
        for n, w in by_count.items():
            print(f"  {setting} = {n}: theta_P {w['theta_p_error_max']:.1e} rad (max along the "
                  f"run), state {w['state_error_end']:.1e} at the end, M_R_hat "
                  f"{w['M_R_hat_error_end']:.1e}, L_r_hat {w['L_r_hat_error_end']:.1e}, same "
                  f"falls {'yes' if w['same_fall'] else 'no'} -> "
                  f"{'within' if w['within_tolerance'] else 'outside'} tolerance")
    print(f"  smallest within tolerance: {conv['smallest_within_tolerance']}")


def _print_mujoco(mj: dict) -> None:
    """µs per period on MuJoCo beside the generated plant, and the timestep study."""
    if "missing" in mj:
        print(f"MuJoCo: not measured ({mj['missing']})")
        return
    u, ts = mj["us_per_period"], mj["timestep_study"]
    print(f"controller period [µs CPU] (ESMC + EKF, case 1): generated paper plant "
          f"{u['generated_paper']:.2f}, MuJoCo {u['mujoco']:.2f}")
    print(f"MuJoCo timestep study (case 1, {ts['duration']:g} s, against "
          f"{ts['reference'][0]} at {ts['reference'][1] * 1e3:g} ms; MuJoCo vs the relative "
          "Lagrangian model "
          f"differ by {ts['model_difference_theta_p']:.1e} rad in theta_P):")
    for r in ts["candidates"]:
        smc = r["SMC"]
        fell = "" if smc["fell_at"] is None else f", SMC falls at {smc['fell_at']:.3f} s " \
            f"(reference {smc['reference_fell_at']:.3f} s)"
        print(f"  {r['integrator']} {r['timestep'] * 1e3:g} ms: {r['us_per_period']:.1f} µs, "
              f"ESMC theta_P error {r['ESMC']['theta_p_error_max']:.1e} rad "
              f"({r['ESMC_error_over_model_difference']:.2f} of the model difference){fell}")


def _s(seconds: float | None) -> str:
    return "not measured (--quick)" if seconds is None else f"{seconds:.1f} s"
