"""`sbr-codegen bench --json --quick`: the command's contract (strict JSON with every figure
the README's speed table promises). Timings are measured, never asserted; the two
subprocess timings (a regeneration, a derivation and check: ~10 s that tell this test
nothing) are replaced by a stand-in."""

import json
import math

from sbr_codegen.cli import main
from sbr_codegen.studies import bench


def _numbers(tree):
    if isinstance(tree, dict):
        for v in tree.values():
            yield from _numbers(v)
    elif isinstance(tree, (int, float)) and not isinstance(tree, bool):
        yield tree


def test_bench_json_has_the_promised_keys(capsys, monkeypatch):
    monkeypatch.setattr(bench, "_subprocess_seconds", lambda code: 2.5)
    assert main(["bench", "--json", "--quick"]) == 0
    res = json.loads(capsys.readouterr().out,
                     parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
    assert set(res["us_per_step"]) == {"baseline", "per_step_calls", "rollout"}
    assert set(res["sweep_runs_per_second"]) == {"1", "2"}
    assert set(res["c_ns_per_call"]) == {"dynamics", "dynamics_jacobians", "rk4_step", "smc",
                                         "ekf_predict", "ekf_update"}
    assert set(res["ratio_to_target"]) == set(bench.TARGETS)
    for key in ("speedup_vs_baseline", "reproduce_seconds", "peak_memory_mb",
                "python_us_per_call", "sweep_10000x10s_seconds_projected"):
        assert key in res
    assert all(math.isfinite(v) and v > 0 for v in _numbers(res))
