"""`sbr-codegen bench --json --quick`: the command's contract (strict JSON with every figure
the benchmark log's tables (docs/project/benchmarks.md) report, all finite, timings
positive). Timings are measured, never asserted; --quick skips the two SymPy subprocess
timings (None)."""

import json
import math

from sbr_codegen.bench import suite as bench
from sbr_codegen.cli import main


def _numbers(tree):
    if isinstance(tree, dict):
        for v in tree.values():
            yield from _numbers(v)
    elif isinstance(tree, (int, float)) and not isinstance(tree, bool):
        yield tree


def test_bench_json_has_the_promised_keys(capsys):
    assert main(["bench", "--json", "--quick"]) == 0
    res = json.loads(capsys.readouterr().out,
                     parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
    assert set(res["us_per_step"]) == {"baseline", "per_step_calls", "rollout", "summary_only"}
    assert set(res["sweep_runs_per_second"]) == {"1", "2"}
    for key in ("us_per_step_by_controller", "sweep_runs_per_second_by_controller"):
        assert list(res[key])[:4] == ["ESMC", "SMC", "LQR", "ELQR"]
    assert set(res["c_ns_per_call"]) == {"dynamics", "dynamics_jacobians", "rk4_step", "smc",
                                         "ekf_predict", "ekf_update", "ekf_update_diagonal",
                                         "rk4_step_hoisted", "smc_hoisted",
                                         "ekf_predict_hoisted"}
    kernels = res["rollout_kernels_ns_per_call"]
    assert list(res)[list(res).index("us_per_step") + 1] == "rollout_kernels_ns_per_call"
    assert set(kernels) == {"ekf_update_diagonal", "ekf_predict_hoisted", "rk4_step_hoisted",
                            "smc_hoisted", "sum"}
    assert kernels["sum"] == sum(v for k, v in kernels.items() if k != "sum")  # 1 substep
    assert set(res["ratio_to_target"]) == set(bench.TARGETS)
    for key in ("speedup_vs_baseline", "reproduce_seconds", "peak_memory_mb",
                "python_us_per_call", "sweep_10000x10s_seconds_projected", "substeps",
                "convergence", "reproduce_wall_seconds", "reproduce_cpu_seconds", "load_average",
                "mujoco", "sensors"):
        assert key in res
    assert res["reproduce_cpu_seconds"] > 0
    face = res["python_face"]
    for tool in ("compiled", "lambdify", "casadi_function"):
        for key in ("single_call_us", "batch_ns_per_point"):
            assert set(face[tool][key]) == {"dynamics", "rk4_step"}, (tool, key)
    assert set(face["casadi_map_thread"]["batch_ns_per_point"]) == {"dynamics", "rk4_step"}
    assert face["batch_points"] == 10_000
    conv = res["convergence"]
    assert set(conv["worst"]) == {"substeps", "ekf_substeps"}
    assert set(conv["smallest_within_tolerance"]) == {"substeps", "ekf_substeps"}
    assert set(res["reproduce_profile_seconds"]) == {"simulate", "metrics", "files", "figures",
                                                     "sweep"}
    mj = res["mujoco"]
    if "missing" not in mj:
        assert set(mj["us_per_period"]) == {"generated_paper", "mujoco"}
        assert [r["timestep"] for r in mj["timestep_study"]["candidates"]][0] == 0.001
    se = res["sensors"]
    assert set(se["us_per_period_by_sensor_set"]) == {"full_state", "imu_encoders"}
    assert se["period_ratio_to_full_state"]["full_state"] == 1.0
    assert all(math.isfinite(v) for v in _numbers(res))
    for key in ("us_per_step", "rollout_kernels_ns_per_call", "sweep_runs_per_second",
                "c_ns_per_call", "python_us_per_call",
                "us_per_step_by_controller", "reproduce_profile_seconds"):
        assert all(v > 0 for v in _numbers(res[key])), key
