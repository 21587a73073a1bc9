"""`sbr-codegen export`: the ESMC controller step as a self-contained C99 package.

The package (``FILES``) is the controller of the simulations, cut out for a
microcontroller: ``sbr_esmc_math.c`` holds the SMC law and the EKF of the model's
generated code (the same CasADi Functions as ``generated/``, from
:func:`sbr_codegen.codegen.emit.build_functions`), printed by :mod:`cprint` in double or
float32; ``sbr_esmc.c`` (from a template) carries the EKF between steps in the order of
``sbr_closed_loop_step`` (runtime/csrc/rollout.c) and holds the defaults, read here from
the single sources (the symbol table and the scenario files) and written in as literals.

Every file says it is generated and from what; the bytes depend only on the derivation,
the settings, the precision and these sources (never on the output path or the time),
except the optional measured section of the README.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
import textwrap
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from string import Template

import casadi as ca
import numpy as np
import sympy as sp

from sbr_codegen.codegen import cprint
from sbr_codegen.codegen import functions as F
from sbr_codegen.codegen.emit import ROOT, build_functions, sources_sha256
from sbr_codegen.codegen.models import MODELS, ModelSource
from sbr_codegen.derivation import symbols as S

FILES = ("sbr_esmc.h", "sbr_esmc.c", "sbr_esmc_math.h", "sbr_esmc_math.c", "main.c",
         "Makefile", "README.md")
PRECISIONS = tuple(cprint.PRECISIONS)
#: models that carry a controller (the SMC law and the EKF are designed on them)
CONTROLLER_MODELS = tuple(name for name, m in MODELS.items() if m.controller)
#: in the order of one step; the EKF update is one of the first two (diagonal R: channel by
#: channel, as in the simulations)
STEP_FUNCTIONS = ("ekf_update", "ekf_update_diagonal", "smc", "ekf_predict")
_TEMPLATES = "export_templates"
_GENERATOR = ("sbr_codegen/codegen/export.py", "sbr_codegen/codegen/cprint.py")

#: units and meaning of the signals (state, reference, input) in the exported header
SIGNALS: dict[str, tuple[str, str]] = {
    "theta_p": ("rad", "pitch angle of the chassis"),
    "theta_p_dot": ("rad/s", "pitch rate"),
    "x_wm": ("m", "mean wheel travel (Eq 20)"),
    "x_wm_dot": ("m/s", "mean wheel speed"),
    "delta": ("rad", "yaw angle (Eq 22)"),
    "delta_dot": ("rad/s", "yaw rate"),
    "theta_d": ("rad", "pitch reference (0 in the paper)"),
    "theta_d_dot": ("rad/s", "its first derivative"),
    "theta_d_ddot": ("rad/s^2", "its second derivative"),
    "delta_d": ("rad", "yaw reference"),
    "delta_d_dot": ("rad/s", "its first derivative"),
    "delta_d_ddot": ("rad/s^2", "its second derivative"),
    "v_theta": ("V", "v_l + v_r, the pitch/travel voltage (Eqs 50-51)"),
    "v_delta": ("V", "v_l - v_r, the yaw voltage (Eqs 50-51)"),
}


class ExportError(ValueError):
    """A bad export request: one line naming what is wrong."""


@dataclass(frozen=True)
class ControllerSettings:
    """Every number the exported controller starts from; matrices column-major
    (:func:`sbr_codegen.bench.firmware.controller_settings` reads them from a
    scenario)."""

    p: tuple[float, ...]      # PARAMS order; M_R, L_r are the EKF's initial rider
    gains: tuple[float, ...]  # GAINS order
    P0: tuple[float, ...]     # 8x8
    Q: tuple[float, ...]      # 8x8
    R: tuple[float, ...]      # 6x6
    Ts: float
    saturate: bool
    v_max: float
    origin: str               # where the values come from, for the generated comments

    def sha256(self) -> str:
        values = (self.p, self.gains, self.P0, self.Q, self.R, self.Ts, self.saturate,
                  self.v_max)
        return hashlib.sha256(repr(values).encode()).hexdigest()


@cache
def controller_functions(model: str) -> dict[str, ca.Function]:
    """The model's generated SMC and EKF Functions (those of ``generated/``), by short
    name (built once per process; printing only reads them)."""
    src = MODELS[model]
    funcs = {f.name().removeprefix(src.prefix + "_"): f for f in build_functions(src)}
    return {name: funcs[name] for name in STEP_FUNCTIONS}


def _template(name: str) -> str:
    return (resources.files("sbr_codegen.codegen") / _TEMPLATES / name).read_text()


def _generator_sha256() -> str:
    h = hashlib.sha256()
    for rel in _GENERATOR:
        h.update(rel.encode() + b"\0" + (ROOT / rel).read_bytes())
    folder = resources.files("sbr_codegen.codegen") / _TEMPLATES
    for name in sorted(p.name for p in folder.iterdir()):
        h.update(name.encode() + b"\0" + (folder / name).read_bytes())
    return h.hexdigest()


def regenerate_command(precision: str, model: str) -> str:
    return f"sbr-codegen export --out <this folder> --precision {precision} --model {model}"


def header_lines(model: ModelSource, settings: ControllerSettings, precision: str) -> list[str]:
    return [
        f"Code generated by sbr_codegen (sbr-codegen export) from {', '.join(model.sources)} "
        "and sbr_codegen/codegen/functions.py, measurement_update.py; DO NOT EDIT.",
        f"Settings: {settings.origin}.",
        f"Regenerate with: {regenerate_command(precision, model.name)}",
        f"SymPy {sp.__version__}, CasADi {ca.__version__}; precision: {precision}",
        f"derivation sha256: {sources_sha256(model)}",
        f"settings sha256: {settings.sha256()}",
        f"generator sha256: {_generator_sha256()}",
    ]


def _wrap(text: str, prefix: str) -> str:
    """``text`` as comment lines of at most 90 characters, each starting with ``prefix``."""
    return "\n".join(textwrap.wrap(text, 90, initial_indent=prefix, subsequent_indent=prefix))


def _c_comment(lines: list[str]) -> str:
    return "/*\n" + "".join(f" * {line}\n" for line in lines) + " */"


def _hash_comment(lines: list[str]) -> str:
    return "".join(f"# {line}\n" for line in lines)


def _values(prec: cprint.Precision, values: tuple[float, ...], per_line: int = 8) -> str:
    lits = [prec.literal(v) for v in values]
    rows = [", ".join(lits[i:i + per_line]) for i in range(0, len(lits), per_line)]
    return "{" + (",\n      ".join(rows)) + "}"


def _default_config(prec: cprint.Precision, st: ControllerSettings) -> str:
    fields = [(".p", _values(prec, st.p, 7)), (".gains", _values(prec, st.gains)),
              (".P0", _values(prec, st.P0)), (".Q", _values(prec, st.Q)),
              (".R", _values(prec, st.R, 6)), (".Ts", prec.literal(st.Ts)),
              (".saturate", str(int(st.saturate))), (".v_max", prec.literal(st.v_max))]
    return ",\n".join(f"    {name} = {value}" for name, value in fields)


def _signal_rows(vector: str, names: tuple[str, ...]) -> list[tuple[str, str, str]]:
    return [(f"{vector}[{i}]", n, *SIGNALS[n]) for i, n in enumerate(names)]


def _tables() -> dict[str, list[tuple[str, ...]]]:
    signals = (_signal_rows("y", S.names(S.STATE)) + _signal_rows("ref", S.names(S.REFERENCE))
               + _signal_rows("u", S.names(S.INPUT)))
    params = [(f"p[{i}]", c.name, repr(c.nominal), c.unit, c.meaning)
              for i, c in enumerate(S.TABLE)]
    return {"signals": signals, "params": params}


def _index_defines() -> str:
    """``#define SBR_ESMC_<GROUP>_<name> <index>`` for every named entry of the API's arrays."""
    groups = (("Y", S.STATE), ("REF", S.REFERENCE), ("U", S.INPUT), ("P", S.PARAMS),
              ("GAINS", S.GAINS))
    return "\n".join(f"#define SBR_ESMC_{group}_{name} {i}" for group, vec in groups
                     for i, name in enumerate(S.names(vec)))


def _c_table(rows: list[tuple[str, ...]]) -> str:
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]) - 1)]
    return "\n".join(" *   " + "  ".join(v.ljust(w) for v, w in zip(r, widths, strict=False))
                     + "  " + r[-1] for r in rows)


def _md_table(head: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(f"`{v}`" if k < 2 else v for k, v in enumerate(r)) + " |"
              for r in rows]
    return "\n".join(lines)


def state_reals() -> int:
    """Size of the opaque state in reals: xa, P, started, p, gains, Q, R, Ts, saturate, v_max."""
    return F.NXA + F.NXA**2 + 1 + F.NP + F.NGAINS + F.NXA**2 + F.NX**2 + 3


def real_bytes(precision: str) -> int:
    return {"double": 8, "float": 4}[precision]


def state_bytes(precision: str) -> int:
    return state_reals() * real_bytes(precision)


def _math_files(funcs: dict[str, ca.Function], prec: cprint.Precision,
                comment: str) -> tuple[str, str]:
    protos, bodies = [], []
    for short, f in funcs.items():
        name = f"sbr_esmc_{short}"
        protos.append(f"/* {cprint.shape_comment(f)} */\n{cprint.signature(f, name)};\n")
        bodies.append(cprint.print_function(f, name, prec))
    header = (f"{comment}\n/* The model's SMC law and EKF, printed from its CasADi Functions "
              "(outputs must not alias inputs). */\n#ifndef SBR_ESMC_MATH_H\n"
              "#define SBR_ESMC_MATH_H\n\n#include \"sbr_esmc.h\"\n\n" + "\n".join(protos)
              + "\n#endif /* SBR_ESMC_MATH_H */\n")
    source = (f"{comment}\n#include <math.h>\n\n#include \"sbr_esmc_math.h\"\n\n"
              + "\n".join(bodies))
    return header, source


def render(settings: ControllerSettings, precision: str = "double", model: str = "paper",
           measured: str | None = None) -> dict[str, str]:
    """The exported files by name. ``measured`` (markdown) fills the README's measured
    section; without it every byte is deterministic."""
    if precision not in PRECISIONS:
        raise ExportError(f"--precision {precision!r} is not allowed; expected one of "
                          f"{', '.join(PRECISIONS)}")
    if model not in CONTROLLER_MODELS:
        raise ExportError(f"--model {model!r} is not allowed; expected one of "
                          f"{', '.join(CONTROLLER_MODELS)} (models with a controller)")
    src, prec = MODELS[model], cprint.PRECISIONS[precision]
    funcs = controller_functions(model)
    head = header_lines(src, settings, precision)
    comment = _c_comment(head)
    tables = _tables()
    idx_m_r, idx_l_r = F.EST_INDEX
    positive = [c.name for c in S.TABLE if c.symbol.is_positive]
    n_reals, n_bytes = state_reals(), real_bytes(precision)
    work = {k: f.sz_w() for k, f in funcs.items()}
    subs = dict(
        header=comment, precision=precision, ctype=prec.ctype,
        digits=17 if precision == "double" else 9, nx=F.NX, nref=F.NREF, nu=F.NU, np=F.NP,
        nxa=F.NXA, ngains=F.NGAINS, state_reals=n_reals, idx_m_r=idx_m_r, idx_l_r=idx_l_r,
        index_defines=_index_defines(), signal_table=_c_table(tables["signals"]),
        param_table=_c_table(tables["params"]),
        gain_names=", ".join(S.names(S.GAINS)), settings_origin=settings.origin,
        c_settings_origin=_wrap(settings.origin, " * "),
        c_positive_names=_wrap(", ".join(positive), " *   "),
        param_positive=", ".join(str(int(bool(c.symbol.is_positive))) for c in S.TABLE),
        default_config=_default_config(prec, settings),
        fmin=prec.libm("fmin"), fmax=prec.libm("fmax"),
        model=model, regenerate=regenerate_command(precision, model),
        state_bytes=state_bytes(precision), real_bytes=n_bytes,
        md_signals=_md_table(("array", "name", "unit", "meaning"), tables["signals"]),
        md_params=_md_table(("array", "name", "nominal", "unit", "meaning"), tables["params"]),
        md_defaults=_md_defaults(settings),
        md_operations=_md_operations(funcs, n_bytes),
        work_bytes=max(work.values()) * n_bytes,
        measured=measured or _NOT_MEASURED,
        precision_note=_SUBNORMALS if precision == "float" else "",
    )
    math_h, math_c = _math_files(funcs, prec, comment)
    readme_head = "<!--\n" + "\n".join(head) + "\n-->\n"
    return {
        "sbr_esmc.h": Template(_template("sbr_esmc.h.in")).substitute(subs),
        "sbr_esmc.c": Template(_template("sbr_esmc.c.in")).substitute(subs),
        "sbr_esmc_math.h": math_h,
        "sbr_esmc_math.c": math_c,
        "main.c": comment + "\n" + _template("main.c"),
        "Makefile": _hash_comment(head) + _template("Makefile"),
        "README.md": readme_head + Template(_template("README.md.in")).substitute(subs),
    }


_NOT_MEASURED = ("Not measured in this export (so that its bytes are deterministic). "
                 "`sbr-codegen export --measure` writes this machine's numbers here, "
                 "and `sbr-codegen bench --json` reports them under `\"export\"`.")


_SUBNORMALS = """
In float32, products of the EKF's smallest covariance entries (down to about 1e-32 in
the project's case 1, with the default Q and R of 1e-14) fall below 1.2e-38, into the
subnormal range, within seconds of a run. x86 processors compute far slower on
subnormals (the measured figures give the step time both ways); flushing them to zero
(x86 FTZ/DAZ, Cortex-M FPSCR.FZ) left every voltage of that run identical bit for bit.
Whether your FPU is slow on subnormals, and whether flushing is harmless on your runs,
is for you to check.
"""


def _md_defaults(st: ControllerSettings) -> str:
    def diag(m: tuple[float, ...], n: int) -> str:
        full = np.reshape(m, (n, n), order="F")
        off = not np.array_equal(full, np.diag(np.diag(full)))
        return "diag(" + ", ".join(f"{v:g}" for v in np.diag(full)) + ")" + \
            (" + off-diagonal terms" if off else "")

    rows = [("p", "nominal values of the table above"),
            ("gains", ", ".join(f"{n} = {v:g}" for n, v in
                                zip(S.names(S.GAINS), st.gains, strict=True))),
            ("P0", diag(st.P0, F.NXA)), ("Q", diag(st.Q, F.NXA)), ("R", diag(st.R, F.NX)),
            ("Ts", f"{st.Ts:g} s"), ("saturate", f"{int(st.saturate)} (v_max = {st.v_max:g} V)")]
    return "\n".join(["| setting | default |", "|---|---|"]
                     + [f"| `{k}` | {v} |" for k, v in rows])


def _md_operations(funcs: dict[str, ca.Function], real_bytes: int) -> str:
    rows = ["| function | operations | of which | locals (bytes) |", "|---|---|---|---|"]
    for short, f in funcs.items():
        ops = cprint.operation_counts(f)
        detail = ", ".join(f"{v} {k}" for k, v in ops.items())
        rows.append(f"| `sbr_esmc_{short}` | {sum(ops.values())} | {detail} | "
                    f"{f.sz_w()} ({f.sz_w() * real_bytes}) |")
    return "\n".join(rows)


def _is_previous_export(folder: Path) -> bool:
    head = folder / "sbr_esmc.h"
    if not head.is_file():
        return False
    first = head.read_text(errors="replace").splitlines()[:3]
    return any("sbr-codegen export" in line and "DO NOT EDIT" in line for line in first)


def check_out(out: Path) -> None:
    """Refuse an output path that is a file, or a folder that is neither empty nor a
    previous export (ExportError)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ExportError(f"--out {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not _is_previous_export(out):
        raise ExportError(f"--out {out}: folder is not empty and not a previous export; "
                          "refusing to replace it")


def write_folder(out: Path, files: dict[str, str]) -> None:
    """Write ``files`` as the folder ``out``, completely or not at all.

    The files go into a temporary folder next to ``out``, which is then renamed onto it;
    an existing ``out`` is replaced only if it is empty or a previous export.
    """
    out = Path(out)
    check_out(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}."))
    old: Path | None = None
    try:
        for name, text in files.items():
            (tmp / name).write_text(text)
            os.chmod(tmp / name, 0o644)
        os.chmod(tmp, 0o755)
        if out.exists():
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old."))
            os.replace(out, old)
            os.replace(tmp, out)
            shutil.rmtree(old)
        else:
            os.replace(tmp, out)
    except BaseException:
        if old is not None and old.exists() and not out.exists():
            os.replace(old, out)  # the previous export back where it was
        for folder in (tmp, old):
            if folder is not None:
                shutil.rmtree(folder, ignore_errors=True)
        raise


def export(out: Path, settings: ControllerSettings, precision: str = "double",
           model: str = "paper", measured: str | None = None) -> list[str]:
    """Render and write the package into ``out``; returns the file names."""
    files = render(settings, precision, model, measured)
    write_folder(out, files)
    return sorted(files)
