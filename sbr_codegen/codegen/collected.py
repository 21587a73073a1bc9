"""The model's rows in the form the closed loop evaluates: the state-dependent work small,
the parameter-dependent work done once per call.

The EKF's prediction evaluates x_dot = f(x, u, p) and its Jacobians at the four RK4 stages
of every step (:meth:`~sbr_codegen.codegen.functions.Plant.rk4_augmented`), with d = 0
(the paper's EKF assumes no disturbance) and the rider (M_R, L_r) an estimated state; the
plant's own rk4_step evaluates f four times per period (with d). Each row (Eqs 52, 53, 58
and the kinematic rows) is rewritten, exactly, as N / D with

- the rider's lumped quantities of Eqs 24, 26, 27 (M, M L, J: every place the rider enters
  the rows) as symbols while the row is rearranged, so its coefficients come out factored
  in them;
- sin and cos of a state reduced with sin^2 + cos^2 = 1 (N and D of degree <= 1 in cos);
- N and D polynomials in the state-dependent atoms (sin, cos, tan of a state, the states,
  the inputs), Horner-nested, each coefficient a symbol ``kappa<k>`` bound to its
  expression in the parameters (and the rider): CasADi then computes a coefficient and its
  derivative with respect to the rider once per call, where the rows as derived
  interleave parameter and state factors at every stage.

A control law's voltages take the same form (:func:`collected_law`).

The rows agree with the derived ones in exact arithmetic (tests/test_collected.py, to 30
digits) and round differently only at the last bits (tests/test_ekf_predict.py).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import sympy as sp

from sbr_codegen.derivation import symbols as S


def rider_lumps(geometry: Mapping[str, sp.Expr]) -> dict[sp.Symbol, sp.Expr]:
    """The lumped quantities the rider enters the rows by: M (below Eq 27), M L (Eq 27's
    numerator) and J (Eq 24), each as a new symbol -> its expression in the table's
    constants.

    Parameters
    ----------
    geometry : mapping
        ``M``, ``L`` and ``J`` of :func:`sbr_codegen.codegen.models.geometry`.

    Returns
    -------
    dict
        Symbol -> expression (substituted into the rows as written, back afterwards).
    """
    M_, ML_, J_ = sp.symbols("lump_M lump_ML lump_J")
    return {M_: geometry["M"], ML_: sp.cancel(geometry["M"] * geometry["L"]),
            J_: geometry["J"]}


def undisturbed_rows(x_dot: Sequence[sp.Expr], state: Sequence[sp.Symbol],
                     lumps: Mapping[sp.Symbol, sp.Expr]
                     ) -> tuple[list[sp.Expr], dict[sp.Symbol, sp.Expr]]:
    """The rows at d = 0 (the EKF's model) in the collected form (module docstring).

    Parameters
    ----------
    x_dot, state, lumps
        As for :func:`collected_rows`.

    Returns
    -------
    (rows, coefficients)
        As :func:`collected_rows` gives them, polynomials in the inputs.
    """
    no_d = {d: 0 for d in S.DISTURBANCE}
    return collected_rows([row.subs(no_d) for row in x_dot], state, lumps, S.INPUT)


def collected_law(voltages: Sequence[sp.Expr], gains: Sequence[sp.Symbol],
                  lumps: Mapping[sp.Symbol, sp.Expr]
                  ) -> tuple[list[sp.Expr], dict[sp.Symbol, sp.Expr]]:
    """A control law's two voltages (v_theta, v_delta) in the collected form: the rows'
    form (module docstring) with the law's own variables, the reference and the gains, as
    polynomial variables beside the state, and each tanh of the state (SMC's reaching
    law, Eqs 63-64) as one more. The law runs once per period with p_hat the EKF's
    estimate, so its coefficients are computed at every call, but in the collected form
    (one fraction, factored coefficients) the SMC's function takes 207 operations where
    the law as derived (Eqs 69-70) takes 304
    (:func:`~sbr_codegen.codegen.functions.controller_function` keeps the shorter).

    Parameters
    ----------
    voltages : sequence of sympy.Expr
        v_theta and v_delta as the law gives them.
    gains : sequence of sympy.Symbol
        The law's gain symbols.
    lumps : mapping
        Symbol -> expression of :func:`rider_lumps`.

    Returns
    -------
    (voltages, coefficients)
        As :func:`collected_rows` gives its rows; a law that is no polynomial in these
        atoms (say with a |x|) as given, with no coefficients.
    """
    tanhs = sorted({a for e in voltages for a in e.atoms(sp.tanh)}, key=sp.default_sort_key)
    marks = sp.symbols(f"tanh_0:{len(tanhs)}")
    to_mark = dict(zip(tanhs, marks, strict=True))
    try:
        rows, coefficients = collected_rows([e.subs(to_mark) for e in voltages], S.STATE,
                                            lumps, (*marks, *S.REFERENCE, *gains))
    except sp.PolynomialError:  # a user's law not polynomial in these (|x|, sign(x), ...)
        return list(voltages), {}
    back = {m: t for t, m in to_mark.items()}
    return [row.subs(back) for row in rows], coefficients


def collected_rows(x_dot: Sequence[sp.Expr], state: Sequence[sp.Symbol],
                   lumps: Mapping[sp.Symbol, sp.Expr], variables: Sequence[sp.Symbol]
                   ) -> tuple[list[sp.Expr], dict[sp.Symbol, sp.Expr]]:
    """The rows in the collected form (module docstring), polynomials in the trigonometric
    atoms of the state, the state and ``variables``.

    Parameters
    ----------
    x_dot : sequence of sympy.Expr
        The model's rows, in ``state`` order.
    state : sequence of sympy.Symbol
        The model's state.
    lumps : mapping
        Symbol -> expression of :func:`rider_lumps` (empty: none).
    variables : sequence of sympy.Symbol
        The other arguments the rows are polynomial in (the inputs; the disturbances for
        the plant's own step).

    Returns
    -------
    (rows, coefficients)
        The rows in the states, ``variables`` and coefficient symbols ``kappa<k>``, and
        each coefficient symbol -> its expression in the table's constants.
    """
    coefficients: dict[sp.Symbol, sp.Expr] = {}
    rows = []
    for row in x_dot:
        atoms, back = _trig_atoms(state)
        e = row.subs({v: k for k, v in back.items()})
        e = e.subs({v: k for k, v in lumps.items()})
        num, den = sp.fraction(sp.cancel(sp.together(e)))
        gens: list[sp.Symbol] = []
        for s_, c_, t_ in atoms:
            if num.has(s_) or den.has(s_):  # sin^2 + cos^2 = 1: degree <= 1 in cos
                num = sp.rem(sp.expand(num), c_**2 + s_**2 - 1, c_)
                den = sp.rem(sp.expand(den), c_**2 + s_**2 - 1, c_)
            gens += [a for a in (s_, c_, t_) if num.has(a) or den.has(a)]
        gens += [a for a in (*state, *variables) if num.has(a) or den.has(a)]
        parts = [_horner(q, gens, coefficients, lumps).subs(back) for q in (num, den)]
        rows.append(parts[0] / parts[1])
    return rows, coefficients


def _trig_atoms(state: Sequence[sp.Symbol]):
    """One (sin, cos, tan) symbol triple per state, and each symbol -> the function of its
    state it stands for."""
    atoms, back = [], {}
    for j, x in enumerate(state):
        triple = sp.symbols(f"sin_{j} cos_{j} tan_{j}")
        atoms.append(triple)
        back.update(zip(triple, (sp.sin(x), sp.cos(x), sp.tan(x)), strict=True))
    return atoms, back


def _horner(q: sp.Expr, gens: list[sp.Symbol], coefficients: dict[sp.Symbol, sp.Expr],
            lumps: Mapping[sp.Symbol, sp.Expr]) -> sp.Expr:
    """q as a Horner-nested polynomial in ``gens`` whose coefficients are new ``kappa``
    symbols (recorded in ``coefficients``, factored, the lumps expanded)."""
    poly = sp.Poly(q, *gens)
    terms = []
    for monomial, coefficient in poly.terms():
        kappa = sp.Symbol(f"kappa{len(coefficients)}")
        coefficients[kappa] = sp.factor(coefficient).subs(lumps)
        terms.append(kappa * sp.Mul(*[g**k for g, k in zip(gens, monomial, strict=True)]))
    return sp.horner(sp.Add(*terms), *gens) if gens else sp.Add(*terms)
