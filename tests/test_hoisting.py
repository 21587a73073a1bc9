"""Run-constant hoisting (codegen/hoisting.py): ``<k>_hoisted(args, <k>_constants(p))``
is ``<k>(args)``, on CasADi's graphs and in the compiled library the rollout calls."""

import casadi as ca
import numpy as np
import pytest

from sbr_codegen.codegen import hoisting as H
from sbr_codegen.runtime import compiled as g


def toy_kernel() -> ca.Function:
    """y = sin(p0) x + p1 p2 x^2 / p3 + p3: p3 plays the rider, set every period."""
    x, p = ca.SX.sym("x"), ca.SX.sym("p", 4)
    y = ca.sin(p[0]) * x + p[1] * p[2] * x ** 2 / p[3] + p[3]
    return ca.Function("toy", [x, p], [y], ["x", "p"], ["y"])


def test_the_split_gives_the_kernel_and_keeps_the_varying_entry_out_of_the_constants():
    constants, hoisted = H.hoist(toy_kernel(), "p", varying=(3,))
    assert constants.name() == "toy_constants" and hoisted.name() == "toy_hoisted"
    assert hoisted.name_in() == ["x", "p", "c"] and hoisted.name_out() == ["y"]
    assert constants.size1_out(0) == 2  # sin(p0) and p1 p2; nothing of p3
    p = np.array([0.3, 2.0, 5.0, 7.0])
    c = constants(p)
    for x in (0.0, -1.5, 2.25):
        assert float(hoisted(x, p, c)) == float(toy_kernel()(x, p))
    moved = p.copy()
    moved[3] = -4.0  # the varying entry changes, the constants stay those of p
    assert float(hoisted(1.5, moved, c)) == float(toy_kernel()(1.5, moved))
    moved[0] = 1.0  # a constant entry changes: the stale constants no longer fit
    assert float(hoisted(1.5, moved, c)) != float(toy_kernel()(1.5, moved))


def test_arguments_after_the_constant_one_keep_their_place():
    """p between two arguments, two varying entries: the split reads each argument."""
    x, p, z = ca.SX.sym("x"), ca.SX.sym("p", 3), ca.SX.sym("z", 2)
    y = ca.exp(p[0]) * x + p[1] * z[0] - p[2] * z[1] + p[1] * p[2]
    f = ca.Function("mid", [x, p, z], [y], ["x", "p", "z"], ["y"])
    constants, hoisted = H.hoist(f, "p", varying=(1, 2))
    assert constants.size1_out(0) == 1  # exp(p0): p1 and p2 vary
    p_value, z_value = np.array([0.5, -2.0, 3.0]), np.array([1.5, -0.25])
    c = constants(p_value)
    for p_now in (p_value, np.array([0.5, 4.0, -1.0])):  # the varying entries move
        assert float(hoisted(2.0, p_now, z_value, c)) == float(f(2.0, p_now, z_value))


def _count(f: ca.Function, op: int) -> int:
    return sum(f.instruction_id(k) == op for k in range(f.n_instructions()))


def test_each_part_computes_a_repeated_subexpression_once():
    """A kernel built without common-subexpression elimination: its two copies of
    sin(p0) p1 and of sin(x) are computed once each in the pair."""
    x, p = ca.SX.sym("x"), ca.SX.sym("p", 2)
    y = ca.sin(p[0]) * p[1] * x + ca.sin(p[0]) * p[1] * x ** 2 + ca.sin(x) + ca.sin(x) * x
    f = ca.Function("dup", [x, p], [y], ["x", "p"], ["y"])
    assert _count(f, ca.OP_SIN) == 4
    constants, hoisted = H.hoist(f, "p")
    assert constants.name_in() == ["p"] and constants.name_out() == ["c"]
    assert _count(constants, ca.OP_SIN) == 1 and _count(hoisted, ca.OP_SIN) == 1
    p_value = np.array([0.7, 1.5])
    assert float(hoisted(0.3, p_value, constants(p_value))) == float(f(0.3, p_value))


def test_the_pairs_signatures_extend_the_kernels():
    """What the manifest records: the constants' argument as the kernel's, c of the split's
    size appended to the kernel's arguments, the kernel's results."""
    pair = H.hoist(toy_kernel(), "p", varying=(3,))
    base = ((("x", 1, 1), ("p", 4, 1)), (("y", 1, 1),))
    assert H.signatures(pair, "toy", base) == {
        "toy_constants": ((("p", 4, 1),), (("c", 2, 1),)),
        "toy_hoisted": ((("x", 1, 1), ("p", 4, 1), ("c", 2, 1)), (("y", 1, 1),)),
    }


def test_a_kernel_without_run_constants_has_no_pair():
    x, p = ca.SX.sym("x"), ca.SX.sym("p", 2)
    linear = ca.Function("linear", [x, p], [p[0] * x + p[1]], ["x", "p"], ["y"])
    assert H.hoist(linear, "p") is None


def _points(fn: g.GeneratedFunction, p: np.ndarray, n: int, seed: int) -> list:
    """n random arguments of ``fn`` about the robot of parameters ``p``."""
    rng = np.random.default_rng(seed)
    out = []
    for name, rows, cols in fn.args:
        if name in ("p", "p_hat"):
            out.append(p)
        elif name == "dt":
            out.append(1e-3)
        elif name == "xa":
            rider = np.c_[rng.uniform(0, 200, n), rng.uniform(0.5, 3, n)]
            out.append(np.c_[rng.normal(0, 0.2, (n, g.NX)), rider,
                             rng.normal(0, 0.01, (n, rows - g.NXA))])
        elif name == "P":
            A = rng.normal(size=(n, rows, rows))
            out.append(A @ A.transpose(0, 2, 1) * 1e-2 + np.eye(rows))
        elif name == "Q":
            out.append(np.eye(rows) * 1e-8)
        elif name == "gains":
            out.append(np.array([2.0, 1.0, 1.0, 1.0]))
        else:  # x, ref, u, d
            out.append(rng.normal(0, 0.5, (n, rows)) if cols == 1 else rng.normal(size=(n, rows, cols)))
    return out


KERNELS = [("paper", "rk4_step"), ("paper", "smc"), ("paper", "ekf_predict"),
           ("paper", "ekf_predict_imu_encoders_bias"), ("lagrangian", "rk4_step"),
           ("lagrangian_relative", "rk4_step"), ("paper_inductance", "rk4_step")]


@pytest.mark.parametrize("model, kernel", KERNELS)
def test_the_compiled_pair_gives_the_kernels_bits(model, kernel):
    """The rollout's hoisted kernels against the kernels themselves, 500 random points: the
    same operations on the same operands, so the same bits."""
    m = g.model(model)
    constants, hoisted = m.hoisted(kernel)
    f = getattr(m, kernel)
    # paper_inductance divides by the inductance L_i (nominal 0: the paper's model)
    p = g.params(L_i=1e-3) if model == "paper_inductance" else g.NOMINAL.copy()
    args = _points(f, p, 500, seed=len(kernel))
    if model == "paper_inductance":  # its own state: the paper's six and two currents
        args[0] = np.random.default_rng(1).normal(0, 0.5, (500, m.nx))
    c = constants(p)
    want, got = f(*args), hoisted(*args, c)
    for a, b in zip(want if isinstance(want, tuple) else (want,),
                    got if isinstance(got, tuple) else (got,), strict=True):
        assert np.array_equal(a, b)


def test_a_laws_constants_ignore_the_rider_the_ekf_sets():
    """The rollout computes the law's constants once from p_ctrl and sets the rider in
    p_hat every period: the law's value at any rider is the unsplit law's."""
    constants, hoisted = g.model("paper").hoisted("smc")
    c = constants(g.NOMINAL)
    x, ref, gains = np.full(g.NX, 0.02), np.zeros(g.NREF), np.array([2.0, 1.0, 1.0, 1.0])
    for M_R, L_r in ((0.0, 0.5), (200.0, 3.0), (37.5, 1.25)):
        p_hat = g.params(M_R=M_R, L_r=L_r)
        assert hoisted(x, ref, p_hat, gains, c) == g.smc(x, ref, p_hat, gains)


def test_lqr_is_called_as_it_is():
    """LQR is linear in its gains and the state: no run constant, no pair."""
    assert g.model("paper").hoisted("lqr") is None
    assert g.model("paper").hoisted("smc") is not None
