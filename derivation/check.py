"""Exact comparison of the derived results with the paper's printed forms.

Decision procedure (exact, no sampling): both sides are written in the table constants
(derived quantities M, L, J, J_r, J_w, J_delta expanded), tan and sec are written with
sin and cos, sin/cos of theta_p and delta become the polynomial variables s, c and
s_d, c_d, and the difference is put over one denominator. Its numerator is reduced
modulo the ideal (s^2 + c^2 - 1, s_d^2 + c_d^2 - 1): the remainder is the unique normal
form, and it is zero exactly when the difference vanishes wherever both sides are
defined (the ideal is prime, so this is an if-and-only-if).

Status of an item:
- ``match``    derived == printed;
- ``misprint`` derived != printed, but every printed item downstream of it matches the
               derivation (the paper's later results used the correct form);
- ``differs``  anything else.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp

from sbr_codegen.derivation import printed as printed_forms
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.newton import (
    AUX,
    Derivation,
    J_delta,
    J_w,
    derive,
    expand_aux,
    solve_for,
)
from sbr_codegen.derivation.printed import Printed
from sbr_codegen.derivation.smc import derive_smc

#: What the paper assumes when it prints its closed forms (motor friction K_f = 0).
PAPER_ASSUMPTIONS = {S.K_f: 0, S.alpha_slope: 0}

s_t, c_t, s_d, c_d = sp.symbols("s_theta c_theta s_delta c_delta", real=True)
_TRIG = {
    sp.sin(S.theta_p): s_t,
    sp.cos(S.theta_p): c_t,
    sp.sin(S.delta): s_d,
    sp.cos(S.delta): c_d,
}
_UNTRIG = {v: k for k, v in _TRIG.items()}
_CIRCLES = ((s_t, c_t), (s_d, c_d))


def _sin_cos(expr: sp.Expr) -> sp.Expr:
    expr = expr.replace(sp.tan, lambda a: sp.sin(a) / sp.cos(a))
    expr = expr.replace(sp.sec, lambda a: 1 / sp.cos(a))
    return expr.subs(_TRIG)


def _reduce(poly: sp.Expr) -> sp.Expr:
    """Normal form of a polynomial in (s, c) modulo s^2 + c^2 - 1, for both angles."""
    poly = sp.expand(poly)
    for s, c in _CIRCLES:
        if poly.has(s):
            poly = sp.expand(sp.rem(poly, s**2 + c**2 - 1, s))
    return poly


def normal_form(expr: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """(numerator, denominator) of ``expr`` with the numerator in normal form."""
    num, den = sp.fraction(sp.together(_sin_cos(expand_aux(expr))))
    return _reduce(num), den


def is_zero(expr: sp.Expr) -> bool:
    """Exact decision whether ``expr`` vanishes identically (see module docstring)."""
    return normal_form(expr)[0] == 0


def tidy(expr: sp.Expr) -> sp.Expr:
    """A readable form in the paper's vocabulary (M, L, J kept; wheel inertias expanded).

    Trig powers are reduced (cos^2 theta_p -> 1 - sin^2 theta_p, sin^2 delta ->
    1 - cos^2 delta), the result cancelled and its common factors pulled out.
    """
    expr = expr.subs({J_w: AUX[J_w], J_delta: AUX[J_delta]})
    num, den = sp.fraction(sp.cancel(sp.together(_sin_cos(expr))))
    num, den = (_tidy_poly(p) for p in (num, den))
    return sp.factor_terms((num / den).subs(_UNTRIG))


def _tidy_poly(p: sp.Expr) -> sp.Expr:
    p = sp.expand(p)
    p = sp.expand(sp.rem(p, s_t**2 + c_t**2 - 1, c_t)) if p.has(c_t) else p
    p = sp.expand(sp.rem(p, s_d**2 + c_d**2 - 1, s_d)) if p.has(s_d) else p
    return sp.factor_terms(sp.collect(p, [s_t, c_t, s_d, c_d]))


@dataclass
class Result:
    name: str
    equation: str
    status: str  # "match" | "misprint" | "differs"
    derived: sp.Expr
    printed: sp.Expr
    difference: sp.Expr  # derived - printed (zero for a match)
    documented: bool

    def as_json(self) -> dict[str, str]:
        return {
            "name": self.name,
            "equation": self.equation,
            "status": self.status,
            "derived": str(self.derived),
            "printed": str(self.printed),
            "difference": str(self.difference),
        }


@cache
def derived_items() -> Derivation:
    """All derived items: the dynamics (Eqs 32-58) and the SMC law (Eqs 69-70)."""
    both = Derivation()
    both.items.update(derive().items)
    both.items.update(derive_smc().items)
    return both


def printed_value(item: Printed) -> sp.Expr:
    """The printed item as an expression (an equation solved for its unknown)."""
    if isinstance(item.expr, sp.Equality):
        return solve_for(item.expr, item.solved_for)
    return item.expr


def compare(printed: tuple[Printed, ...] | None = None,
            errata: dict[str, str] | None = None) -> list[Result]:
    """Compare every printed item with its derived counterpart and classify it.

    ``printed`` defaults to the transcription of :mod:`sbr_codegen.derivation.printed`, ``errata``
    to its documented misprints (looked up at call time).
    """
    printed = printed_forms.ITEMS if printed is None else printed
    errata = printed_forms.DOCUMENTED_ERRATA if errata is None else errata
    compared = {item.name: _compared(item) for item in printed}
    equal = {name: c[3] for name, c in compared.items()}
    by_name = {p.name: p for p in printed}

    def downstream_ok(name: str, seen: frozenset = frozenset()) -> bool:
        nxt = [n for n in by_name[name].downstream if n in by_name and n not in seen]
        return bool(by_name[name].downstream) and all(
            equal[n] and (not by_name[n].downstream or downstream_ok(n, seen | {name}))
            for n in nxt)

    results = []
    for item in printed:
        der, pri, diff, _ = compared[item.name]
        if equal[item.name]:
            status, diff = "match", sp.Integer(0)
        else:
            status = "misprint" if downstream_ok(item.name) else "differs"
            diff = _tidied(diff)
        results.append(Result(item.name, item.equation, status, _tidied(der), pri, diff,
                              item.name in errata))
    return results


@cache
def _compared(item: Printed) -> tuple[sp.Expr, sp.Expr, sp.Expr, bool]:
    """(derived, printed, derived - printed, whether it vanishes) of one printed item;
    cached, as it depends on the item alone (a changed transcription is a new item)."""
    der = derived_items()[item.name].subs(PAPER_ASSUMPTIONS)
    pri = printed_value(item)
    diff = der - pri
    return der, pri, diff, is_zero(diff)


_tidied = cache(tidy)


def verdict(results: list[Result], errata: dict[str, str] | None = None) -> int:
    """0 if everything matches or is a documented misprint, else 1."""
    errata = printed_forms.DOCUMENTED_ERRATA if errata is None else errata
    bad = [r for r in results
           if r.status == "differs" or (r.status == "misprint" and r.name not in errata)]
    return 1 if bad else 0


__all__ = ["Result", "compare", "is_zero", "normal_form", "tidy", "verdict"]
