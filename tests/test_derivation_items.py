"""The derivation's bookkeeping: each derived item is filed under its name with the paper's
equation number, agreeing with the transcription of the paper (derivation/printed.py) on
every item both have, and an item solved for a symbol is free of it."""

import pytest
import sympy as sp

from sbr_codegen.derivation import printed
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.check import derived_items
from sbr_codegen.derivation.newton import solve_for


@pytest.fixture(scope="module")
def items():
    return derived_items().items


def test_items_are_filed_under_their_names(items):
    assert all(item.name == name for name, item in items.items())


def test_equation_numbers_agree_with_the_transcription(items):
    shared = [p for p in printed.ITEMS if p.name in items]
    assert len(shared) >= 20
    assert {p.name: p.equation for p in shared} == {p.name: items[p.name].equation
                                                    for p in shared}


def test_an_item_solved_for_a_symbol_is_free_of_it(items):
    solved = [i for i in items.values() if i.solved_for is not None]
    assert {i.name for i in solved} >= {"eq32"}
    assert items["eq32"].solved_for == S.theta_p_ddot
    for i in solved:
        assert isinstance(i.solved_for, sp.Symbol) and not i.expr.has(i.solved_for), i.name


def test_solve_for_a_linear_unknown():
    x, a, b = sp.symbols("x a b")
    assert sp.simplify(solve_for(sp.Eq(a * x + b, 3), x) - (3 - b) / a) == 0


@pytest.mark.parametrize("eq", ["x**2 + x", "sin(x)", "a + b"])
def test_solve_for_refuses_what_is_not_linear_in_the_unknown(eq):
    x = sp.Symbol("x")
    equation = sp.Eq(sp.sympify(eq), 1)
    with pytest.raises(ValueError) as err:
        solve_for(equation, x)
    assert str(err.value) == f"equation is not linear in x: {equation}"


def test_closed_forms_are_filed_under_the_equation_they_are_printed_below():
    """The paper prints A, B1, C1, M1, M2, D_theta below Eq 52, B2, C2, D_x below Eq 53 and
    A3, B3, M3, D_delta below Eq 58 (the numbers `sbr-codegen diff` shows)."""
    below = {"52": {"A", "B1", "C1", "M1", "M2", "D_theta"}, "53": {"B2", "C2", "D_x"},
             "58": {"A3", "B3", "M3", "D_delta"}}
    for eq, names in below.items():
        assert {printed.BY_NAME[n].equation for n in names} == {eq}
