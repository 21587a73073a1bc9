"""Print a CasADi SX Function as one plain C99 function, in double or in float32.

CasADi's own code generator prints ``sin(`` and double literals whatever the real type,
so a float build silently computes in double (casadi#610, #3796; sympy#14063). This
printer walks the Function's instruction list instead (``n_instructions``,
``instruction_id/_input/_output/_constant``): the same operations in the same order as
CasADi's C, with a real type of choice, ``f``-suffixed literals and the ``f`` variants
of every libm call in float mode. Arguments are typed arrays (scalars by value), outputs
``restrict`` pointers; the work vector becomes locals ``w0..wN`` as in CasADi's C.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class Precision:
    """The real type of a printed function and how its literals and libm calls look."""

    name: str       # "double" | "float"
    ctype: str      # the C type behind sbr_real
    libm_suffix: str  # "" (sin) or "f" (sinf)

    def literal(self, value: float) -> str:
        """A C literal of this precision that reads back as the nearest value of the type."""
        if not math.isfinite(value):
            raise ValueError(f"cannot print the non-finite constant {value!r} as C")
        text = repr(float(value)) if self.name == "double" else str(np.float32(value))
        if "." not in text and "e" not in text:
            text += ".0"
        return text + ("f" if self.name == "float" else "")

    def libm(self, name: str) -> str:
        return name + self.libm_suffix


PRECISIONS: dict[str, Precision] = {
    "double": Precision("double", "double", ""),
    "float": Precision("float", "float", "f"),
}

_INFIX = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
_LIBM_UNARY = {ca.OP_SIN: "sin", ca.OP_COS: "cos", ca.OP_TAN: "tan", ca.OP_TANH: "tanh",
               ca.OP_SQRT: "sqrt", ca.OP_FABS: "fabs", ca.OP_EXP: "exp", ca.OP_LOG: "log"}
_LIBM_BINARY = {ca.OP_FMAX: "fmax", ca.OP_FMIN: "fmin"}
_OP_NAMES = {getattr(ca, n): n.removeprefix("OP_").lower() for n in dir(ca)
             if n.startswith("OP_")}


def _is_scalar(sp: ca.Sparsity) -> bool:
    return sp.size1() == sp.size2() == 1


def _dense_shapes(f: ca.Function) -> None:
    for i in range(f.n_in()):
        if not f.sparsity_in(i).is_dense():
            raise ValueError(f"{f.name()}: input {f.name_in(i)} is sparse; the printer "
                             "takes dense inputs only")
    for i in range(f.n_out()):
        if not f.sparsity_out(i).is_dense():
            raise ValueError(f"{f.name()}: output {f.name_out(i)} is sparse; build it "
                             "with densify")


def signature(f: ca.Function, name: str, real: str = "sbr_real") -> str:
    """The C prototype (without ';') of ``f`` printed as ``name``."""
    args = []
    for i in range(f.n_in()):
        sp = f.sparsity_in(i)
        args.append(f"{real} {f.name_in(i)}" if _is_scalar(sp)
                    else f"const {real} {f.name_in(i)}[{sp.numel()}]")
    for i in range(f.n_out()):
        args.append(f"{real} *restrict {f.name_out(i)}")
    lines, line = [], f"void {name}("
    for k, arg in enumerate(args):
        piece = arg + (", " if k < len(args) - 1 else ")")
        if len(line) + len(piece.rstrip()) > 92:
            lines.append(line.rstrip())
            line = "    "
        line += piece
    return "\n".join([*lines, line])


def shape_comment(f: ca.Function) -> str:
    """One-line summary, e.g. ``(x[6], P[8x8]) -> (y[6])``; matrices are column-major."""

    def one(n: str, sp: ca.Sparsity) -> str:
        r, c = sp.size1(), sp.size2()
        return n if r == c == 1 else f"{n}[{r}]" if c == 1 else f"{n}[{r}x{c}]"

    ins = ", ".join(one(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in()))
    outs = ", ".join(one(f.name_out(i), f.sparsity_out(i)) for i in range(f.n_out()))
    return f"({ins}) -> ({outs})"


def operation_counts(f: ca.Function) -> dict[str, int]:
    """How many of each arithmetic operation ``f`` performs (inputs, outputs and
    constants excluded), by CasADi operation name, sorted by name."""
    skip = {ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST}
    counts = Counter(_OP_NAMES[f.instruction_id(k)] for k in range(f.n_instructions())
                     if f.instruction_id(k) not in skip)
    return dict(sorted(counts.items()))


def _expression(f: ca.Function, k: int, prec: Precision) -> str:
    op = f.instruction_id(k)
    if op == ca.OP_CONST:
        return prec.literal(f.instruction_constant(k))
    if op == ca.OP_INPUT:
        arg, nz = f.instruction_input(k)
        return f.name_in(arg) if _is_scalar(f.sparsity_in(arg)) else f"{f.name_in(arg)}[{nz}]"
    a = [f"w{i}" for i in f.instruction_input(k)]
    if op in _INFIX:
        return f"{a[0]} {_INFIX[op]} {a[1]}"
    if op == ca.OP_NEG:
        return f"-{a[0]}"
    if op == ca.OP_SQ:
        return f"{a[0]} * {a[0]}"
    if op == ca.OP_TWICE:
        return f"{prec.literal(2.0)} * {a[0]}"
    if op == ca.OP_INV:
        return f"{prec.literal(1.0)} / {a[0]}"
    if op in _LIBM_UNARY:
        return f"{prec.libm(_LIBM_UNARY[op])}({a[0]})"
    if op in _LIBM_BINARY:
        return f"{prec.libm(_LIBM_BINARY[op])}({a[0]}, {a[1]})"
    raise ValueError(f"{f.name()}: the C printer has no rule for CasADi operation "
                     f"{_OP_NAMES.get(op, op)!r}")


def print_function(f: ca.Function, name: str, prec: Precision) -> str:
    """The C99 definition of ``f`` (an SX Function with dense arguments) as ``name``.

    Outputs must not alias inputs (they are ``restrict``): inputs are read as the
    instruction list needs them, after some outputs were written.
    """
    if not f.is_a("SXFunction"):
        raise TypeError(f"{f.name()}: the C printer needs an SX Function")
    _dense_shapes(f)
    n_w = f.sz_w()
    lines = [f"/* {f.name()}: {shape_comment(f)} */", signature(f, name) + " {"]
    names = [f"w{i}" for i in range(n_w)]
    for start in range(0, n_w, 12):
        lines.append(f"  sbr_real {', '.join(names[start:start + 12])};")
    for k in range(f.n_instructions()):
        if f.instruction_id(k) == ca.OP_OUTPUT:
            (w,), (res, nz) = f.instruction_input(k), f.instruction_output(k)
            lines.append(f"  {f.name_out(res)}[{nz}] = w{w};")
        else:
            (w,) = f.instruction_output(k)
            lines.append(f"  w{w} = {_expression(f, k, prec)};")
    lines.append("}")
    return "\n".join(lines) + "\n"
