"""`sbr-codegen bench --json --quick` reports every figure the benchmark promises."""

import json

from sbr_codegen.cli import main


def test_bench_json_has_the_promised_keys(capsys):
    assert main(["bench", "--json", "--quick"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert set(res["us_per_step"]) == {"baseline", "per_step_calls", "rollout"}
    assert set(res["sweep_runs_per_second"]) == {"1", "2"}
    for key in ("us_per_step_by_controller", "sweep_runs_per_second_by_controller"):
        assert list(res[key])[:4] == ["ESMC", "SMC", "LQR", "ELQR"]
        assert all(v > 0 for v in res[key].values())
    for key in ("speedup_vs_baseline", "reproduce_seconds", "regenerate_seconds",
                "peak_memory_mb", "c_ns_per_call", "python_us_per_call", "ratio_to_target",
                "substeps", "convergence", "reproduce_wall_seconds"):
        assert key in res
    # ratios are consistent with the figures they are made of (no timing asserted)
    u = res["us_per_step"]
    assert abs(res["speedup_vs_baseline"] - u["baseline"] / u["rollout"]) < 1e-9 * u["baseline"]
    assert set(res["c_ns_per_call"]) == {"dynamics", "dynamics_jacobians", "rk4_step", "smc",
                                         "ekf_predict", "ekf_update"}
    face = res["python_face"]
    for tool in ("compiled", "lambdify", "casadi_function"):
        for key in ("single_call_us", "batch_ns_per_point"):
            assert set(face[tool][key]) == {"dynamics", "rk4_step"}, (tool, key)
    assert set(face["casadi_map_thread"]["batch_ns_per_point"]) == {"dynamics", "rk4_step"}
    assert face["batch_points"] == 10_000
    single = face["compiled"]["single_call_us"]["dynamics"]
    assert abs(face["ratio_to_target"]["single_call_us"]["dynamics"] - single / 2.0) < 1e-12
    conv = res["convergence"]
    assert set(conv["worst"]) == {"substeps", "ekf_substeps"}
    assert set(conv["smallest_within_tolerance"]) == {"substeps", "ekf_substeps"}
    assert set(res["reproduce_profile_seconds"]) == {"simulate", "metrics", "files", "figures",
                                                     "sweep"}
