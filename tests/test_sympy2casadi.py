"""The SymPy -> CasADi translator on its own."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from sbr_codegen.codegen.sympy2casadi import Translator, bind, to_casadi

a, b, c = sp.symbols("a b c", real=True)
LEAVES = st.sampled_from([a, b, c, sp.Integer(2), sp.Rational(1, 3), sp.Float(0.7)])


def _exprs():
    return st.recursive(
        LEAVES,
        lambda sub: st.one_of(
            st.builds(lambda x, y: x + y, sub, sub),
            st.builds(lambda x, y: x * y, sub, sub),
            st.builds(lambda x: x**2, sub),
            st.builds(lambda x: x**3, sub),
            st.builds(lambda x: 1 / (2 + x**2), sub),
            st.builds(sp.sin, sub), st.builds(sp.cos, sub), st.builds(sp.tanh, sub),
            st.builds(lambda x: sp.sec(x / 4), sub), st.builds(lambda x: sp.tan(x / 4), sub),
            st.builds(lambda x: sp.sqrt(1 + x**2), sub),
        ),
        max_leaves=12,
    )


@settings(max_examples=150, deadline=None)
@given(_exprs(), st.tuples(*[st.floats(-1.0, 1.0)] * 3))
def test_translation_agrees_with_sympy(expr, vals):
    v = ca.SX.sym("v", 3)
    f = ca.Function("f", [v], [to_casadi([expr], bind((a, b, c), v))])
    got = float(f(np.array(vals)))
    want = float(sp.N(expr.subs(dict(zip((a, b, c), vals, strict=True))), 30))
    assert got == pytest.approx(want, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("expr,form", [
    (a**-1, "(1./a)"),                 # one division
    (a**2, "sq(a)"),                   # one multiplication
    (a**3, "(a*sq(a))"),               # constpow: repeated squaring
    (a**-2, "(1./sq(a))"),
    (a**-3, "(1./(a*sq(a)))"),
    (sp.sqrt(a), "sqrt(a)"),           # not pow(a, 0.5): exact and cheaper
    (1 / sp.sqrt(a), "(1./sqrt(a))"),
    (a**sp.Rational(1, 3), "pow(a,0.333333)"),
    (a**sp.Rational(3, 2), "pow(a,1.5)"),
    (a**b, "pow(a,b)"),
])
def test_each_power_becomes_its_cheapest_exact_operation(expr, form):
    """Every power becomes the operation named (CasADi reduces constant exponents; 1/sqrt
    is the translator's own) and keeps SymPy's value (at a = 1.7, b = 0.6)."""
    v = ca.SX.sym("v", 2)
    out = Translator({a: v[0], b: v[1]})(expr)
    assert str(ca.substitute(out, v, ca.vertcat(ca.SX.sym("a"), ca.SX.sym("b")))) == form
    got = float(ca.Function("f", [v], [out])(np.array([1.7, 0.6])))
    assert got == pytest.approx(float(expr.subs({a: 1.7, b: 0.6})), rel=1e-14)


def test_shared_subexpressions_become_one_node():
    v = ca.SX.sym("v", 2)
    tr = Translator(bind((a, b), v))
    common = sp.sin(a * b)
    e1, e2 = tr(common + a), tr(common * b)
    assert ca.is_equal(tr(common), tr(sp.sin(a * b)), 0)  # depth 0: the very same node
    shared = ca.Function("f", [v], [e1, e2]).n_instructions()
    separate = ca.Function("g", [v], [Translator(bind((a, b), v))(common + a),
                                      Translator(bind((a, b), v))(common * b)],
                           {"cse": False}).n_instructions()
    assert shared < separate


def test_unbound_symbol_and_unsupported_function_are_errors():
    v = ca.SX.sym("v", 1)
    with pytest.raises(KeyError, match="symbol b has no binding"):
        to_casadi([a + b], bind((a,), v))
    with pytest.raises(NotImplementedError, match="cannot translate"):
        to_casadi([sp.besselj(0, a)], bind((a,), v))
    with pytest.raises(ValueError, match="2 symbols"):
        bind((a, b), v)
