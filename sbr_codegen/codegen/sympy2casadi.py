"""A small SymPy -> CasADi SX translator.

Walks the SymPy expression tree once, memoising every sub-expression, so a shared
SymPy sub-tree becomes one shared SX node (CasADi's code generator then emits it once).
Only the operations the derivations use are supported; anything else is an error
naming the operation, never a silent approximation.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import casadi as ca
import sympy as sp

_UNARY = {
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.tanh: ca.tanh,
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.sec: lambda a: 1 / ca.cos(a),
    sp.Abs: ca.fabs,
}


class Translator:
    """Translate SymPy expressions given a symbol -> SX binding (argument order is the caller's)."""

    def __init__(self, bindings: Mapping[sp.Symbol, ca.SX]):
        self._memo: dict[sp.Basic, ca.SX] = dict(bindings)

    def __call__(self, expr: sp.Basic) -> ca.SX:
        memo = self._memo
        if expr in memo:
            return memo[expr]
        if isinstance(expr, sp.Symbol):
            raise KeyError(f"symbol {expr} has no binding (not in the declared argument vectors)")
        if expr.is_Number:
            out = ca.SX(float(expr))
        elif isinstance(expr, sp.Add):
            out = self._fold(expr.args, lambda a, b: a + b)
        elif isinstance(expr, sp.Mul):
            out = self._fold(expr.args, lambda a, b: a * b)
        elif isinstance(expr, sp.Pow):
            out = self._pow(*expr.args)
        elif expr.func in _UNARY:
            (arg,) = expr.args
            out = _UNARY[expr.func](self(arg))
        else:
            raise NotImplementedError(f"cannot translate {expr.func.__name__}: {expr}")
        memo[expr] = out
        return out

    def _fold(self, args: Sequence[sp.Basic], op) -> ca.SX:
        # sort_key gives a deterministic order independent of hashing.
        terms = [self(a) for a in sorted(args, key=sp.default_sort_key)]
        out = terms[0]
        for term in terms[1:]:
            out = op(out, term)
        return out

    def _pow(self, base: sp.Basic, exp: sp.Basic) -> ca.SX:
        b = self(base)
        if exp == sp.Rational(-1, 2):  # CasADi keeps pow(b, -0.5); 1/sqrt(b) is exact
            return 1 / ca.sqrt(b)
        # CasADi reduces a constant exponent itself: 1/x, sq(x), x*sq(x), sqrt(x), ...
        return ca.power(b, self(exp))


def to_casadi(exprs: Sequence[sp.Basic], bindings: Mapping[sp.Symbol, ca.SX]) -> ca.SX:
    """Translate a list of expressions into one SX column vector."""
    tr = Translator(bindings)
    return ca.vertcat(*[tr(e) for e in exprs])


def bind(symbols: Sequence[sp.Symbol], vector: ca.SX) -> dict[sp.Symbol, ca.SX]:
    """Bind an ordered symbol tuple to the entries of an SX vector."""
    if vector.numel() != len(symbols):
        raise ValueError(f"vector of {vector.numel()} entries for {len(symbols)} symbols")
    return {s: vector[i] for i, s in enumerate(symbols)}
