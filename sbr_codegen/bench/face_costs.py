"""What a Python user pays per call: the compiled face (``sbr_codegen.runtime.compiled``)
beside the tools they would pick instead, on the same expressions, in one process.

For ``dynamics`` (Eqs 52, 53, 58) and ``rk4_step`` (one classical RK4 step of it):

- ``single_call_us``: one point, µs per call (the best of many short windows);
- ``batch_ns_per_point``: N = 10,000 points (x and u per point, p and d shared), ns per
  point of one call;

for the compiled face (NumPy arrays out; batches on one thread and on the default
threads), ``sympy.lambdify`` (NumPy module; batches vectorised over arrays; RK4 written in
NumPy over four calls; lists out, as lambdify returns them), and the CasADi ``Function``
the code generator emits C from (``sbr_codegen.codegen.functions``: its SX virtual machine,
``DM`` out; batches through ``Function.map(N)``, serial and threaded). The floor of the
ctypes route is timed too: the bare call with prebuilt pointer arrays.
"""

from __future__ import annotations

import ctypes
import timeit
from functools import partial

import numpy as np

from sbr_codegen.runtime import compiled as g
from sbr_codegen.timing import best_of

N_BATCH = 10_000
DT = 1e-3
NAMES = ("dynamics", "rk4_step")
TARGET_SINGLE_US = 2.0  # issue 12
TARGET_BATCH_VS_C = 2.0  # batch ns per point <= 2x the C cost of one call


def per_call(fn, windows: int, calls: int = 200) -> float:
    """Seconds per call: the best of ``windows`` windows of ``calls`` calls (a short
    window is seldom interrupted on a shared machine, so its best is the call's cost)."""
    return min(timeit.repeat(fn, number=calls, repeat=windows)) / calls


def _points(n: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {"x": rng.uniform(-0.3, 0.3, (n, g.NX)), "u": rng.uniform(-5, 5, (n, g.NU)),
            "p": g.params(M_R=200.0, L_r=3.0), "d": np.zeros(g.ND)}


def _bare_call(name: str):
    """The generated function called through ctypes with pointer arrays to one point's
    buffers, all built once: the floor of any ctypes route."""
    sig = g.SIGNATURES[name]
    ins = [np.zeros(r * c) for _, r, c in sig["args"]]
    outs = [np.zeros(r * c) for _, r, c in sig["outs"]]
    arg = (ctypes.c_void_p * len(ins))(*[a.ctypes.data for a in ins])
    res = (ctypes.c_void_p * len(outs))(*[o.ctypes.data for o in outs])
    fn = getattr(g.runtime_library(), f"sbr_paper_{name}")

    def call():
        return fn(arg, res, None, None, 0)

    call.buffers = (ins, outs)  # keeps the memory behind the pointers alive
    return call


def compiled_face(windows: int, reps: int) -> dict:
    one, many = _points(1), _points(N_BATCH)
    x, u, p, d = one["x"][0], one["u"][0], one["p"], one["d"]
    single = {"dynamics": lambda: g.dynamics(x, u, p, d),
              "rk4_step": lambda: g.rk4_step(x, u, p, d, DT)}
    X, U = many["x"], many["u"]

    def batch(threads: int) -> dict[str, float]:
        calls = {"dynamics": lambda: g.dynamics(X, U, p, d, threads=threads),
                 "rk4_step": lambda: g.rk4_step(X, U, p, d, DT, threads=threads)}
        return {k: best_of(f, reps) / N_BATCH * 1e9 for k, f in calls.items()}

    floor = {name: per_call(_bare_call(name), windows) * 1e6 for name in NAMES}
    return {"single_call_us": {k: per_call(f, windows) * 1e6 for k, f in single.items()},
            "batch_ns_per_point": batch(g.THREADS), "batch_ns_per_point_1_thread": batch(1),
            "threads": g.THREADS, "bare_ctypes_call_us": floor}


def _lambdified():
    import sympy as sp

    from sbr_codegen.codegen.models import MODELS
    from sbr_codegen.derivation import symbols as S

    f = sp.lambdify([S.STATE, S.INPUT, S.PARAMS, S.DISTURBANCE], MODELS["paper"].x_dot(),
                    modules="numpy", cse=True)

    def rk4(x, u, p, d, dt):  # what a lambdify user writes; x of shape (6,) or (6, N)
        k1 = np.array(f(x, u, p, d))
        k2 = np.array(f(x + dt / 2 * k1, u, p, d))
        k3 = np.array(f(x + dt / 2 * k2, u, p, d))
        k4 = np.array(f(x + dt * k3, u, p, d))
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    return {"dynamics": lambda *a: f(*a[:4]), "rk4_step": rk4}


def _casadi_functions():
    from sbr_codegen.codegen import functions as F
    from sbr_codegen.codegen.models import MODELS

    funcs = F.plant_functions("sbr_paper", F.Plant.from_sympy(MODELS["paper"].x_dot()))
    return {f.name().removeprefix("sbr_paper_"): f for f in funcs}


def alternatives(windows: int, reps: int) -> dict:
    """The same two numbers for lambdify and for CasADi Functions (and their map)."""
    one, many = _points(1), _points(N_BATCH)
    x, u, p, d = one["x"][0], one["u"][0], one["p"], one["d"]
    X, U = many["x"].T.copy(), many["u"].T.copy()  # (6, N), (2, N): both tools' layout
    lam, cas = _lambdified(), _casadi_functions()
    out: dict = {"lambdify": {"single_call_us": {}, "batch_ns_per_point": {}},
                 "casadi_function": {"single_call_us": {}, "batch_ns_per_point": {}},
                 "casadi_map_thread": {"batch_ns_per_point": {}}}
    for name in NAMES:
        n_args = len(g.SIGNATURES[name]["args"])
        one_point, batch = (x, u, p, d, DT)[:n_args], (X, U, p, d, DT)[:n_args]
        f, c = lam[name], cas[name]
        out["lambdify"]["single_call_us"][name] = per_call(partial(f, *one_point), windows) * 1e6
        out["lambdify"]["batch_ns_per_point"][name] = \
            best_of(partial(f, *batch), reps) / N_BATCH * 1e9
        out["casadi_function"]["single_call_us"][name] = \
            per_call(partial(c, *one_point), windows) * 1e6
        for key, mapped in (("casadi_function", c.map(N_BATCH)),
                            ("casadi_map_thread", c.map(N_BATCH, "thread", g.THREADS))):
            out[key]["batch_ns_per_point"][name] = \
                best_of(partial(mapped, *batch), reps) / N_BATCH * 1e9
    return out


def python_face(reps: int, c_ns_per_call: dict[str, float]) -> dict:
    """Every figure of the benchmark's "python_face" entry, with ratios to the targets
    (single call <= 2 µs; batch <= 2x the C cost of one call, ``c_ns_per_call``)."""
    windows = 30 * reps
    res = {"batch_points": N_BATCH, "compiled": compiled_face(windows, reps),
           **alternatives(windows, reps)}
    comp = res["compiled"]
    res["ratio_to_target"] = {
        "single_call_us": {k: v / TARGET_SINGLE_US for k, v in comp["single_call_us"].items()},
        "batch_ns_per_point": {k: v / (TARGET_BATCH_VS_C * c_ns_per_call[k])
                               for k, v in comp["batch_ns_per_point"].items()}}
    return res
