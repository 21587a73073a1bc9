"""Run-constant hoisting: the parts of a closed-loop kernel that a whole run computes once.

Over one run the plant's true parameters are fixed, and so are the controller's and the
EKF's except the rider (M_R, L_r) that the EKF estimates. A kernel evaluated every period
recomputes what depends on them alone: the RK4 step its coefficient lumps and the sine
and cosine of the slope alpha_slope, the EKF prediction and a control law the same for the
nominal robot. For a kernel ``<name>(args..., p, ...)`` the code generator therefore also
emits the pair

- ``<name>_constants(p) -> c``: every subexpression of ``<name>`` that depends on ``p``
  alone (its entries that vary excepted), the largest such, once per run;
- ``<name>_hoisted(args..., p, ..., c) -> <name>'s results``: the rest, reading ``c``.

``<name>_hoisted(args, <name>_constants(p))`` evaluates the same operations on the same
operands as ``<name>(args)`` (``casadi.extract_parametric`` splits one graph: nothing is
re-derived); compiled, the two give the same bits (``tests/test_hoisting.py``, 500 random
points per kernel). The closed loop (``runtime/csrc/rollout.c``) calls the constants once
per run and the hoisted kernel every period; the kernels themselves stay for every other
caller. What it saves per closed-loop period (C, best of 8): the RK4 step 183 -> 164 ns,
the SMC 88 -> 79, the EKF prediction 456 -> 443 (three sincos of alpha_slope among it).
"""

from __future__ import annotations

import casadi as ca

from sbr_codegen.codegen.functions import Signature

HOISTED, CONSTANTS = "_hoisted", "_constants"


def hoist(f: ca.Function, constant: str, varying: tuple[int, ...] = ()
          ) -> tuple[ca.Function, ca.Function] | None:
    """Split ``f`` into its run constants and the rest (module docstring).

    Parameters
    ----------
    f : casadi.Function
        A generated kernel (SX), named ``<prefix>_<name>``.
    constant : str
        The name of its argument that is fixed over a run (``p``, ``p_hat``).
    varying : tuple of int, optional
        The entries of that argument that change during a run (a law's rider, which the
        EKF sets every period): nothing that depends on them is hoisted.

    Returns
    -------
    (casadi.Function, casadi.Function) or None
        ``<name>_constants(constant) -> c`` and ``<name>_hoisted(f's arguments..., c)``
        with ``f``'s results, names and dense outputs; None if ``f`` has no run constant
        (a law linear in its gains, such as LQR: callers then call ``f`` itself).
    """
    ins = f.sx_in()
    k = f.index_in(constant)
    p = ins[k]
    held = ca.SX.sym("held", len(varying))  # the varying entries, kept out of the constants
    entries = [p[i] for i in range(p.numel())]
    for j, i in enumerate(varying):
        entries[i] = held[j]
    outs = f.call([*ins[:k], ca.vertcat(*entries), *ins[k + 1:]])
    rest, symbols, parametric = ca.extract_parametric(outs, p)
    if not symbols:
        return None
    c = ca.vertcat(*symbols)
    if varying:
        rest = ca.substitute(rest, [held], [ca.vertcat(*[p[i] for i in varying])])
    opts = {"cse": True}
    constants = ca.Function(f.name() + CONSTANTS, [p], [ca.densify(ca.vertcat(*parametric))],
                            [constant], ["c"], opts)
    hoisted = ca.Function(f.name() + HOISTED, [*ins, c], [ca.densify(o) for o in rest],
                          [*f.name_in(), "c"], f.name_out(), opts)
    return constants, hoisted


def signatures(pair: tuple[ca.Function, ca.Function], short: str,
               base: Signature) -> dict[str, Signature]:
    """The signatures of a kernel's pair by short name, from the kernel's ``base``."""
    constants, _ = pair
    n_c = constants.size1_out(0)
    const_arg = next(a for a in base[0] if a[0] == constants.name_in(0))
    return {short + CONSTANTS: ((const_arg,), (("c", n_c, 1),)),
            short + HOISTED: ((*base[0], ("c", n_c, 1)), base[1])}
