"""The self-description block of a generated header (acados' ``{MODEL}_NX``, SymForce's docs).

Dimensions and the index of every named entry are emitted as ``#define``s, so that
hand-written C (the rollout driver, an exported controller) includes them instead of
re-typing numbers; each function gets a comment with its argument order, names, shapes
and entry names. Everything comes from ``derivation/symbols.py`` and
:data:`sbr_codegen.codegen.functions.SIGNATURES`.
"""

from __future__ import annotations

import re

import casadi as ca

from sbr_codegen.codegen.functions import Signature
from sbr_codegen.codegen.hoisting import CONSTANTS
from sbr_codegen.codegen.models import ModelSource
from sbr_codegen.derivation import symbols as S
from sbr_codegen.derivation.controllers import ControlLaw
from sbr_codegen.derivation.sensors import SensorSet

#: Vectors whose entries have names, by the argument names that carry them (a model's own
#: state, for x, x_next and x_dot, comes first: :func:`_entries`).
_ENTRIES: dict[str, tuple[str, ...]] = {
    "x": S.names(S.STATE), "y": S.names(S.STATE), "x_dot": S.names(S.STATE_DOT),
    "x_next": S.names(S.STATE), "xa": S.names(S.STATE + S.ESTIMATED),
    "xa_pred": S.names(S.STATE + S.ESTIMATED), "u": S.names(S.INPUT),
    "d": S.names(S.DISTURBANCE), "p": S.names(S.PARAMS), "p_hat": S.names(S.PARAMS),
    "ref": S.names(S.REFERENCE), "gains": S.names(S.GAINS),
    "innovation": S.names(S.STATE), "r_meas": S.names(S.STATE),
}
_INDEX_GROUPS = (("U", S.INPUT), ("D", S.DISTURBANCE), ("P", S.PARAMS),
                 ("REF", S.REFERENCE), ("GAINS", S.GAINS))


def _shape(rows: int, cols: int) -> str:
    return f"[{rows}]" if cols == 1 else f"[{rows}x{cols}, column-major]"


def _sensor_entries(short: str, sets: dict[str, SensorSet]) -> dict[str, tuple[str, ...]]:
    """The named entries of a sensor set's function (its channels, its longer xa)."""
    for name, sset in sets.items():
        if short.endswith((f"_{name}", f"_{name}_bias")):
            z = tuple(c.name for c in sset.channels)
            xa = S.names(S.STATE + S.ESTIMATED) + (
                S.names(sset.bias_symbols) if short.endswith("_bias") or
                short.startswith(("measure_", "replay_measure_")) else ())
            return {"z": z, "r_meas": z, "valid": z, "innovation": z, "xa": xa,
                    "xa_pred": xa, "x_dot": S.names(S.STATE_DOT)}
    return {}


def _entries(model: ModelSource, name: str, rows: int) -> tuple[str, ...] | None:
    """The entry names of a vector argument of ``rows`` entries: the model's own state
    (x, x_next, x_dot, and x_qs its states beyond the paper's), else the shared vectors."""
    own = {"x": S.names(model.state), "x_next": S.names(model.state),
           "x_dot": S.names(model.state_dot), "x_qs": S.names(model.state[len(S.STATE):])}
    for entries in (own.get(name), _ENTRIES.get(name)):
        if entries is not None and len(entries) == rows:
            return entries
    return None


def _function_doc(model: ModelSource, full_name: str, sig: Signature,
                  laws: dict[str, ControlLaw], sets: dict[str, SensorSet]) -> list[str]:
    args, outs = sig
    short = full_name.removeprefix(model.prefix + "_")
    own = {"gains": S.names(laws[short].gains)} if short in laws else \
        _sensor_entries(short, sets)
    lines = [f" * int {full_name}(const casadi_real **arg, casadi_real **res, "
             "casadi_int *iw, casadi_real *w, int mem)"]
    for label, items in (("arg", args), ("res", outs)):
        for k, (name, rows, cols) in enumerate(items):
            entries = own.get(name) or _entries(model, name, rows)
            what = f" = ({', '.join(entries)})" if entries and cols == 1 and rows > 1 else ""
            lines.append(f" *   {label}[{k}] {name}{_shape(rows, cols)}{what}")
    return lines


def _sensor_defines(up: str, sets: dict[str, SensorSet]) -> list[str]:
    """Each sensor set's channel count and channel indices, its bias states' indices in
    its longer xa, and the largest of each (the rollout's buffers)."""
    lines = ["/* Sensor sets (derivation/sensors/): channels z, bias states appended to xa. */"]
    nxa = len(S.STATE) + len(S.ESTIMATED)
    for name, sset in sets.items():
        lines.append(f"#define {up}_NZ_{name.upper()} {len(sset.channels)}")
        lines += [f"#define {up}_Z_{name.upper()}_{c.name} {i}"
                  for i, c in enumerate(sset.channels)]
        lines.append(f"#define {up}_NB_{name.upper()} {len(sset.biases)}")
        lines += [f"#define {up}_XA_{name.upper()}_{b.symbol.name} {nxa + k}"
                  for k, b in enumerate(sset.biases)]
    lines.append(f"#define {up}_MAX_NZ {max(len(s.channels) for s in sets.values())}")
    lines.append(f"#define {up}_MAX_NXA {nxa + max(len(s.biases) for s in sets.values())}")
    return lines


def describe(model: ModelSource, funcs: list[ca.Function], casadi_header: str,
             sigs: dict[str, Signature], laws: dict[str, ControlLaw],
             sets: dict[str, SensorSet] | None = None) -> str:
    """The C text inserted after the DO NOT EDIT comment of ``<prefix>.h``
    (``casadi_header`` is the header CasADi wrote, checked for work-memory needs; ``sigs``
    the model's signatures by short name; ``laws`` the control laws among ``funcs``,
    ``sets`` the sensor sets)."""
    sets = sets or {}
    busy = re.findall(r"#define (\w+)_SZ_I?W ([1-9]\d*)", casadi_header)
    if busy:  # rollout.c and the compiled face pass no work memory
        raise ValueError(f"generated functions need work memory: {busy}")
    up = model.prefix.upper()
    dims = {"NX": model.state, "NU": S.INPUT, "ND": S.DISTURBANCE, "NP": S.PARAMS,
            **({"NXA": S.STATE + S.ESTIMATED} if model.controller else {}),
            "NREF": S.REFERENCE, "NGAINS": S.GAINS}
    lines = ["#ifndef " + up + "_DIMENSIONS", "#define " + up + "_DIMENSIONS",
             "/* Dimensions (derivation/symbols.py order). */"]
    lines += [f"#define {up}_{k} {len(v)}" for k, v in dims.items()]
    lines.append("/* Index of each named entry in its vector (x, u, d, p, ref, gains). */")
    lines += [f"#define {up}_X_{name} {i}" for i, name in enumerate(S.names(model.state))]
    for group, vec in _INDEX_GROUPS:
        lines += [f"#define {up}_{group}_{name} {i}" for i, name in enumerate(S.names(vec))]
    nominal = ", ".join(f"{c.nominal!r}" for c in S.TABLE)
    lines += ["/* Nominal parameter vector p (derivation/symbols.py table), as an initializer. */",
              f"#define {up}_NOMINAL_P {{{nominal}}}"]
    if model.controller:
        lines.append("/* Index of the EKF's estimated parameters in the augmented state xa. */")
        lines += [f"#define {up}_XA_{s.name} {len(S.STATE) + k}"
                  for k, s in enumerate(S.ESTIMATED)]
    if laws:
        lines += ["/* Control laws (derivation/controllers/): each returns (v_theta, v_delta, "
                  f"diag[{up}_NDIAG], v_l, v_r);", " * the number of gains of each. */",
                  f"#define {up}_NDIAG 2"]
        lines += [f"#define {up}_{n.upper()}_NGAINS {len(law.gains)}" for n, law in laws.items()]
        lines.append(f"#define {up}_MAX_NGAINS {max(len(law.gains) for law in laws.values())}")
    if sets:
        lines += _sensor_defines(up, sets)
    n_c = [f.size1_out(0) for f in funcs if f.name().endswith(CONSTANTS)]
    if model.controller and n_c:
        lines += ["/* The largest run-constant vector c of a hoisted kernel (codegen/hoisting.py). */",
                  f"#define {up}_MAX_NC {max(n_c)}"]
    lines += ["#endif", "", "/* Functions (all take arguments in the order x, u, p, d, then "
              "extras; iw and w may be NULL:", " * every function needs no work memory)."]
    for f in funcs:
        lines.append(" *")
        lines += _function_doc(model, f.name(), sigs[f.name().removeprefix(model.prefix + "_")],
                               laws, sets)
    lines.append(" */")
    return "\n".join(lines) + "\n"
