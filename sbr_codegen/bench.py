"""`sbr-codegen bench` / `make bench`: speed and memory, measured side by side in one process.

Everything is timed here, on this machine, now (best of a few repetitions); targets are
printed as ratios (measured / target), never asserted. Baselines: the plain-NumPy closed
loop of ``benchmarks/numpy_baseline.py`` and the per-step Python loop over the generated
functions of ``benchmarks/per_step_loop.py``.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TARGETS = {"rollout_us_per_step": 1.5, "reproduce_seconds": 2.0, "speedup_vs_baseline": 100.0,
           "sweep_10000x10s_seconds": 120.0, "regenerate_seconds": 30.0,
           "derive_and_check_seconds": 20.0}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="print the results as JSON")
    p.add_argument("--quick", action="store_true", help="fewer repetitions (for tests)")


def _best(fn, reps: int) -> float:
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _subprocess_seconds(code: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT, capture_output=True)
    return time.perf_counter() - t0


def c_call_costs() -> dict[str, float]:
    """ns per call of each generated function, from a C loop (benchmarks/c/bench_calls.c)."""
    from sbr_codegen.codegen.build import GENERATED, OPTFLAGS, find_compiler

    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "bench_calls"
        subprocess.run([find_compiler(), "-std=c99", *OPTFLAGS, f"-I{GENERATED}",
                        str(ROOT / "benchmarks/c/bench_calls.c"), str(GENERATED / "sbr_paper.c"),
                        "-lm", "-o", str(exe)], check=True, capture_output=True)
        out = subprocess.run([str(exe), "200000"], check=True, capture_output=True, text=True)
    return {name: float(v) for name, v in (line.split() for line in out.stdout.splitlines())}


def python_call_costs(reps: int) -> dict[str, float]:
    """µs per call of each generated function from Python (shape checks + ctypes)."""
    from sbr_codegen import generated as g

    x, u, d, p = np.full(6, 0.01), np.array([1.0, 0.2]), np.zeros(3), g.NOMINAL
    xa, P = np.r_[x, 80.0, 1.8], np.eye(8) * 1e-2
    args = {"dynamics": (x, u, p, d), "dynamics_jacobians": (x, u, p, d),
            "rk4_step": (x, u, p, d, 1e-3), "smc": (x, np.zeros(6), p, np.array([2, 1, 1, 1.])),
            "ekf_predict": (xa, P, u, p, np.eye(8) * 1e-8, 1e-3),
            "ekf_update": (xa, P, x, np.eye(6) * 1e-6)}
    n = 2000
    out = {}
    for name, a in args.items():
        f = getattr(g, name)
        out[name] = _best(lambda f=f, a=a: [f(*a) for _ in range(n)], reps) / n * 1e6
    return out


def run_bench(quick: bool = False) -> dict:
    from benchmarks import numpy_baseline, per_step_loop
    from sbr_codegen import generated as g
    from sbr_codegen import sim
    from sbr_codegen.scenario import load_case

    reps = 1 if quick else 3
    res: dict = {"date": date.today().isoformat(), "machine": _machine()}
    sc = load_case(1)
    steps = 500 if quick else 2000
    short = sc.with_changes(duration=steps * sc.sim["Ts"])
    base = numpy_baseline.NumpyClosedLoop()
    t_base = _best(lambda: base.run(short, "ESMC"), reps) / steps
    t_step = _best(lambda: per_step_loop.run(short, "ESMC"), reps) / steps
    long = sc.with_changes(duration=5.0 if quick else 20.0)
    t_roll = _best(lambda: sim.simulate(long, "ESMC"), reps) / long.n_steps
    res["us_per_step"] = {"baseline": t_base * 1e6, "per_step_calls": t_step * 1e6,
                          "rollout": t_roll * 1e6}
    res["speedup_vs_baseline"] = t_base / t_roll
    res["speedup_vs_per_step_calls"] = t_step / t_roll
    cases = [load_case(n) for n in range(1, 8)]
    if quick:
        cases = [c.with_changes(duration=5.0) for c in cases]
    res["reproduce_seconds"] = _best(
        lambda: [sim.simulate(c, ctrl) for c in cases for ctrl in ("ESMC", "SMC")], reps)
    sweep_sc = sc.with_changes(duration=2.0 if quick else 10.0)
    shared = sim.run_signals(sweep_sc)
    rng = np.random.default_rng(0)
    n_runs = 40 if quick else 200
    preps = [sim.prepare(sweep_sc, "ESMC", p_plant=g.params(M_R=m, L_r=l),
                          signals=shared)
             for m, l in zip(rng.uniform(0, 250, n_runs), rng.uniform(0, 3, n_runs), strict=True)]
    rps = {str(t): n_runs / _best(lambda t=t: sim.simulate_batch(preps, t), reps) for t in (1, 2)}
    res["sweep_runs_per_second"] = rps
    res["sweep_steps_per_second"] = {t: r * sweep_sc.n_steps for t, r in rps.items()}
    res["sweep_10000x10s_seconds_projected"] = 10000 * (10.0 / sweep_sc.sim["duration"]) / rps["2"]
    res["regenerate_seconds"] = _subprocess_seconds(
        "import tempfile, pathlib\nfrom sbr_codegen.codegen import emit\n"
        "emit.emit_all(pathlib.Path(tempfile.mkdtemp()))")
    res["derive_and_check_seconds"] = _subprocess_seconds(
        "from derivation import check; check.verdict(check.compare())")
    res["c_ns_per_call"] = c_call_costs()
    res["python_us_per_call"] = python_call_costs(reps)
    res["peak_memory_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    res["ratio_to_target"] = {
        "rollout_us_per_step": res["us_per_step"]["rollout"] / TARGETS["rollout_us_per_step"],
        "reproduce_seconds": res["reproduce_seconds"] / TARGETS["reproduce_seconds"],
        "speedup_vs_baseline": res["speedup_vs_baseline"] / TARGETS["speedup_vs_baseline"],
        "sweep_10000x10s_seconds": res["sweep_10000x10s_seconds_projected"]
        / TARGETS["sweep_10000x10s_seconds"],
        "regenerate_seconds": res["regenerate_seconds"] / TARGETS["regenerate_seconds"],
        "derive_and_check_seconds": res["derive_and_check_seconds"]
        / TARGETS["derive_and_check_seconds"]}
    return res


def _machine() -> str:
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import os

    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.machine()}, " \
           f"Python {platform.python_version()}"


def run(args: argparse.Namespace) -> int:
    res = run_bench(args.quick)
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    u = res["us_per_step"]
    print(f"{res['date']} on {res['machine']}")
    print(f"closed-loop step [µs]: baseline {u['baseline']:.1f}, per-step calls "
          f"{u['per_step_calls']:.1f}, rollout {u['rollout']:.2f}  "
          f"(speed-up {res['speedup_vs_baseline']:.0f}x vs baseline, "
          f"{res['speedup_vs_per_step_calls']:.0f}x vs per-step calls)")
    print(f"seven-case reproduction (14 runs): {res['reproduce_seconds']:.2f} s")
    r = res["sweep_runs_per_second"]
    print(f"sweep: {r['1']:.1f} runs/s on 1 core, {r['2']:.1f} runs/s on 2; 10,000 x 10 s "
          f"projected {res['sweep_10000x10s_seconds_projected']:.0f} s")
    print(f"make regenerate: {res['regenerate_seconds']:.1f} s; derivation + check: "
          f"{res['derive_and_check_seconds']:.1f} s; peak memory {res['peak_memory_mb']:.0f} MB")
    print("C ns/call: " + ", ".join(f"{k} {v:.0f}" for k, v in res["c_ns_per_call"].items()))
    print("Python µs/call: " + ", ".join(f"{k} {v:.1f}"
                                         for k, v in res["python_us_per_call"].items()))
    print("measured / target: " + ", ".join(f"{k} {v:.2f}"
                                             for k, v in res["ratio_to_target"].items()))
    return 0
