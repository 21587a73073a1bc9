"""``codegen/cprint.py``'s own texts: the shape comment above each printed function and
prototype, and its one-line refusals of what it cannot print (the rules themselves are
checked by the exported package's agreement with the compiled code, tests/test_export.py)."""

import casadi as ca
import pytest

from sbr_codegen.codegen import cprint


def test_the_shape_comment_shows_scalars_bare_vectors_and_matrices_with_their_sizes():
    """The docstring's own example: ``(x[6], P[8x8]) -> (y[6])``, a scalar by its name."""
    dt, x, P = ca.SX.sym("dt"), ca.SX.sym("x", 6), ca.SX.sym("P", 8, 8)
    f = ca.Function("f", [dt, x, P], [x * dt, P[0, 0]], ["dt", "x", "P"], ["y", "s"])
    assert cprint.shape_comment(f) == "(dt, x[6], P[8x8]) -> (y[6], s)"


@pytest.mark.parametrize("which", ["input", "output"])
def test_a_sparse_argument_is_refused_in_one_line_naming_it(which):
    v = ca.SX.sym("v", ca.Sparsity.lower(2))
    f = (ca.Function("t", [v], [ca.SX(1.0)], ["v"], ["y"]) if which == "input"
         else ca.Function("t", [ca.SX.sym("a")], [ca.SX(2, 1)], ["a"], ["y"]))
    want = {"input": "t: input v is sparse; the printer takes dense inputs only",
            "output": "t: output y is sparse; build it with densify"}[which]
    with pytest.raises(ValueError) as err:
        cprint.print_function(f, "t", cprint.PRECISIONS["double"])
    assert str(err.value) == want
