"""Cost of one call of each generated function: from C (no Python in the loop) and through
the NumPy face (shape checks + ctypes), the two sides of the benchmark's call table."""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import numpy as np

from sbr_codegen.runtime import build
from sbr_codegen.timing import best_of

BENCH_C = Path(__file__).resolve().parent / "c" / "bench_calls.c"



def c_ns_per_call(calls: int = 200_000) -> dict[str, float]:
    """ns per call of each generated function of the paper's model, from a C loop."""
    gen = build.generated_dir()
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "bench_calls"
        subprocess.run([build.find_compiler(), "-std=c99", *build.OPTFLAGS, f"-I{gen}",
                        str(BENCH_C), str(gen / "sbr_paper.c"), "-lm", "-o", str(exe)],
                       check=True, capture_output=True)
        out = subprocess.run([str(exe), str(calls)], check=True, capture_output=True, text=True)
    return {name: float(v) for name, v in (line.split() for line in out.stdout.splitlines())}


def python_us_per_call(reps: int, calls: int = 2000) -> dict[str, float]:
    """µs per call of each generated function through ``sbr_codegen.runtime.compiled``."""
    from sbr_codegen.runtime import compiled as g

    x, u, d, p = np.full(g.NX, 0.01), np.array([1.0, 0.2]), np.zeros(g.ND), g.NOMINAL
    xa, P = np.r_[x, g.NOMINAL[list(g.ESTIMATED_INDEX)]], np.eye(g.NXA) * 1e-2
    args = {"dynamics": (x, u, p, d), "dynamics_jacobians": (x, u, p, d),
            "rk4_step": (x, u, p, d, 1e-3),
            "smc": (x, np.zeros(g.NREF), p, np.array([2, 1, 1, 1.])),
            "ekf_predict": (xa, P, u, p, np.eye(g.NXA) * 1e-8, 1e-3),
            "ekf_update": (xa, P, x, np.eye(g.NX) * 1e-6)}
    out = {}
    for name, a in args.items():
        f = getattr(g, name)
        out[name] = best_of(lambda f=f, a=a: [f(*a) for _ in range(calls)], reps) / calls * 1e6
    return out
