"""Batched evaluation of the generated functions (runtime/csrc/batch.c through
sbr_codegen.runtime.compiled): bit for bit the loop of single calls, with any argument
batched or broadcast, on one thread or several; every wrong shape is a one-line error."""

import re
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from sbr_codegen.runtime import compiled as g
from tests.points import physical_points

N = 7
FUNCTIONS = [(m, full.removeprefix(info["prefix"] + "_"))
             for m, info in g.MANIFEST["models"].items() for full in info["functions"]]


def _matrix(rng, k: int, n: int) -> np.ndarray:
    """Positive definite plus a small asymmetric part (so that a transposed layout shows)."""
    a = rng.normal(size=(n, k, k))
    return a @ a.transpose(0, 2, 1) / k + np.eye(k) + 0.1 * rng.normal(size=(n, k, k))


def sample(arg: str, n: int, seed: int, rows: int) -> np.ndarray:
    """n physically sensible values of one generated function's argument, ``rows`` long
    (its length in the function's signature: a model's own state, a law's gains, a sensor
    set's channels, an EKF state with bias states)."""
    rng = np.random.default_rng(seed)
    if arg in ("x", "y"):
        return physical_points(n, seed, nx=rows)["x"]
    pts = physical_points(n, seed)
    if arg in ("p", "p_hat"):
        return pts["p"]
    if arg in ("u", "d"):
        return pts[arg]
    if arg in ("xa", "xa_pred"):  # (x, M_R, L_r) and any bias states (rad/s)
        xa = np.c_[pts["x"], pts["p"][:, list(g.ESTIMATED_INDEX)]]
        return np.c_[xa, rng.uniform(-0.05, 0.05, (n, rows - xa.shape[1]))]
    if arg in ("P", "P_pred", "Q", "dP"):  # dP: a covariance's tangent (replay_*)
        return _matrix(rng, rows, n)
    if arg in ("dxa", "dp", "dz"):  # tangents of xa, p, z along one constant (replay_*)
        return rng.uniform(-1.0, 1.0, (n, rows))
    if arg == "R_meas":
        return _matrix(rng, rows, n)
    if arg == "r_meas":  # the variances of a diagonal R
        return rng.uniform(0.1, 2.0, (n, rows))
    if arg == "z":  # a sensor set's readings
        return rng.uniform(-5.0, 5.0, (n, rows))
    if arg == "valid":  # each channel read (1) or dropped (0)
        return (rng.uniform(size=(n, rows)) < 0.7).astype(float)
    if arg == "x_dot":
        return rng.uniform(-5.0, 5.0, (n, rows))
    if arg == "dt":
        return rng.uniform(1e-4, 1e-2, n)
    if arg == "ref":
        return rng.uniform(-0.5, 0.5, (n, rows))
    if arg == "gains":
        return rng.uniform(0.5, 50, (n, rows))
    if arg == "c":  # a hoisted kernel's run constants: any finite values serve a batch test
        return rng.uniform(0.5, 2.0, (n, rows))
    raise KeyError(arg)


def _batch_args(fn, seed: int) -> list[np.ndarray]:
    return [sample(arg, N, seed + k, rows) for k, (arg, rows, _) in enumerate(fn.args)]


def _loop(fn, args: list[np.ndarray], batched: list[bool]) -> list[np.ndarray]:
    """The reference: one single-point call per point, stacked."""
    points = [fn(*[a[i] if b else a for a, b in zip(args, batched, strict=True)])
              for i in range(N)]
    points = [pt if isinstance(pt, tuple) else (pt,) for pt in points]
    return [np.array([pt[j] for pt in points]) for j in range(len(points[0]))]


def _patterns(n_args: int) -> list[list[bool]]:
    """All batched; each argument alone broadcast; each argument alone batched."""
    out = [[True] * n_args]
    for k in range(n_args):
        out.append([j != k for j in range(n_args)])
        out.append([j == k for j in range(n_args)])
    return [b for b in out if any(b)]  # (one argument alone broadcast: a single call)


@pytest.mark.parametrize("model,name", FUNCTIONS)
def test_batch_equals_loop_of_single_calls_bit_for_bit(model, name):
    fn = getattr(g.model(model), name)
    args = _batch_args(fn, seed=len(name))
    for batched in _patterns(len(fn.args)):
        call = [a if b else a[0] for a, b in zip(args, batched, strict=True)]
        got = fn(*call)
        got = got if isinstance(got, tuple) else (got,)
        want = _loop(fn, call, batched)
        assert len(got) == len(want) == len(fn.outs)
        for out, ref, (o, r, c) in zip(got, want, fn.outs, strict=True):
            assert out.shape == (N,) + (() if r == c == 1 else (r,) if c == 1 else (r, c)), o
            assert np.isfinite(ref).all()
            assert np.array_equal(out, ref), (name, o, batched)


def test_single_calls_keep_their_shapes_and_types():
    x, u, p, d = (sample(a, 1, 3, rows)[0] for a, rows, _ in g.dynamics.args)
    assert g.dynamics(x, u, p, d).shape == (6,)
    assert np.array_equal(g.dynamics(x.reshape(6, 1), list(u), p, tuple(d)),
                          g.dynamics(x, u, p, d))  # column vectors and lists still accepted
    A, B, Bt = g.dynamics_jacobians(x, u, p, d)
    assert (A.shape, B.shape, Bt.shape) == ((6, 6), (6, 2), (6, 2))
    assert g.rk4_step(x, u, p, d, 1e-3).shape == (6,)
    assert np.array_equal(g.rk4_step(x, u, p, d, np.float64(1e-3)),
                          g.rk4_step(x, u, p, d, np.array([[1e-3]])))
    v = g.smc(x, np.zeros(6), p, np.array([2.0, 1.0, 1.0, 1.0]))
    assert isinstance(v, tuple) and len(v) == 6 and all(type(s) is float for s in v)
    assert all(type(s) is float for s in g.geometry(p))
    out = g.dynamics(x, u, p, d)
    assert out is not g.dynamics(x, u, p, d)  # fresh arrays, never the call's buffers


def test_threaded_batch_equals_one_thread_bit_for_bit():
    n = 5000  # above batch.c's 2,048 points per thread
    pts = physical_points(n, seed=21)
    one = g.rk4_step(pts["x"], pts["u"], pts["p"], pts["d"], 1e-3, threads=1)
    two = g.rk4_step(pts["x"], pts["u"], pts["p"], pts["d"], 1e-3, threads=2)
    assert np.array_equal(one, two)
    for i in (0, 2499, 2500, n - 1):
        assert np.array_equal(one[i], g.rk4_step(pts["x"][i], pts["u"][i], pts["p"][i],
                                                 pts["d"][i], 1e-3))


def test_single_calls_from_concurrent_python_threads_do_not_mix():
    """Each thread has its own call buffers (ctypes releases the GIL during the call)."""
    pts = physical_points(400, seed=22)
    want = g.dynamics(pts["x"], pts["u"], pts["p"], pts["d"])

    def work(k: int) -> bool:
        return all(np.array_equal(g.dynamics(pts["x"][i], pts["u"][i], pts["p"][i],
                                             pts["d"][i]), want[i])
                   for i in range(k % 2, 400, 2) for _ in range(3))

    with ThreadPoolExecutor(4) as ex:
        assert all(ex.map(work, range(8)))


def test_empty_batch():
    pts = physical_points(3, seed=1)
    out = g.dynamics(pts["x"][:0], pts["u"][0], pts["p"][0], pts["d"][0])
    assert out.shape == (0, 6)


def _wrong_shapes(rows: int, cols: int) -> list[tuple[int, ...]]:
    if rows == cols == 1:
        return [(2, 2), (3, 1, 1), (2, 3)]
    if cols == 1:
        return [(rows + 1,), (rows, rows + 1), (N, rows + 1), (N, rows, 1), (2, N, rows), ()]
    return [(rows, cols + 1), (rows * cols,), (N, rows), (N, cols, rows + 1), ()]


@pytest.mark.parametrize("name", sorted(g.SIGNATURES))
def test_every_wrong_shape_is_a_one_line_error_naming_the_argument(name):
    fn = getattr(g.model("paper"), name)
    good = [sample(arg, 1, k, rows)[0] for k, (arg, rows, _) in enumerate(fn.args)]
    for k, (arg, rows, cols) in enumerate(fn.args):
        for shape in _wrong_shapes(rows, cols):
            call = list(good)
            call[k] = np.zeros(shape)
            with pytest.raises(ValueError) as err:
                fn(*call)
            msg = str(err.value)
            assert "\n" not in msg
            assert msg.startswith(f"{name}: argument {arg!r} has shape {shape}, expected ")
            assert "for N points" in msg


def test_batch_sizes_must_agree():
    pts = physical_points(5, seed=2)
    with pytest.raises(ValueError, match=re.escape(
            "dynamics: argument 'u' has shape (4, 2), 4 points, but 'x' has 5; batched "
            "arguments must have the same N")):
        g.dynamics(pts["x"], pts["u"][:4], pts["p"], pts["d"])


def test_bad_thread_count_and_argument_count():
    pts = physical_points(5, seed=2)
    with pytest.raises(ValueError, match="dynamics: threads must be a positive integer, got 0"):
        g.dynamics(pts["x"], pts["u"], pts["p"], pts["d"], threads=0)
    with pytest.raises(TypeError, match=re.escape("rk4_step() takes 5 arguments (x, u, p, d, "
                                                  "dt), got 4")):
        g.rk4_step(pts["x"], pts["u"], pts["p"], pts["d"])
