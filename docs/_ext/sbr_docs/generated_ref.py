"""The generated functions' reference, read off ``generated/``: the models, their functions
and signatures from ``manifest.json``, each argument's entries from the generated header's
own documentation block, the dimensions and indices from its ``#define`` block, and the
parameter vector from the derivation's table of constants.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from sbr_codegen.derivation import symbols as S
from sbr_codegen.runtime.build import generated_dir

#: The paper's functions that sbr_codegen.runtime.compiled also names at module level.
PAPER_NAMES = ("dynamics", "dynamics_jacobians", "rk4_step", "smc", "ekf_predict", "ekf_update",
               "geometry")
_FUNCTION = re.compile(r"^ \* int (\w+)\(")
_ARG = re.compile(r"^ \*   (arg|res)\[(\d+)\] (\w+)\[([^\]]+)\](?: = \((.*)\))?$")


def header_docs(header: str) -> dict[str, list[tuple[str, int, str, str, str]]]:
    """The documentation block of a generated header: function -> its arguments and
    results as (``arg`` or ``res``, position, name, shape, entries).

    Parameters
    ----------
    header : str
        The text of ``generated/<prefix>.h``.

    Returns
    -------
    dict of str to list of tuple
        One entry per documented function, in the header's order.
    """
    out: dict[str, list] = {}
    current = None
    for line in header.splitlines():
        m = _FUNCTION.match(line)
        if m:
            current = out.setdefault(m.group(1), [])
            continue
        m = _ARG.match(line)
        if m and current is not None:
            kind, k, name, shape, entries = m.groups()
            current.append((kind, int(k), name, shape, entries or ""))
        elif current is not None and not line.startswith(" *   "):
            current = None
    return out


def _defines(header: str, prefix: str) -> str:
    """The header's block of dimensions and indices (``#ifndef <PREFIX>_DIMENSIONS``)."""
    up = prefix.upper()
    start = header.index(f"#ifndef {up}_DIMENSIONS")
    return header[start:header.index("#endif", start) + len("#endif")]


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def render(folder: Path | None = None) -> str:
    """The page body (Markdown).

    Parameters
    ----------
    folder : Path, optional
        The generated folder (default: the one the runtime loads).

    Returns
    -------
    str
        Markdown; KeyError if the manifest lists a function the header does not document.
    """
    folder = Path(folder or generated_dir())
    manifest = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    out = ["`generated/manifest.json` (versions: "
           + ", ".join(f"{k} {v}" for k, v in manifest["versions"].items())
           + f"; regenerate with `{manifest['regenerate']}`).", "",
           "## The parameter vector `p`", "",
           "Every generated function takes every constant of the table "
           "(`derivation/symbols.py`), in this order:", "",
           "| index | name | nominal | unit | meaning |", "|---|---|---|---|---|"]
    units = dict(zip(manifest["param_names"], manifest["units"], strict=True))
    nominal = dict(zip(manifest["param_names"], manifest["nominal"], strict=True))
    for k, name in enumerate(manifest["param_names"]):
        c = S.constant(name)
        out.append(f"| {k} | `{name}` | {nominal[name]:g} | {units[name]} | {_cell(c.meaning)} |")
    out.append("")
    for model in manifest["model_names"]:  # the paper's first
        info = manifest["models"][model]
        prefix = info["prefix"]
        header = (folder / f"{prefix}.h").read_text(encoding="utf-8")
        docs = header_docs(header)
        out += [f"## Model `{model}` (`{prefix}_*`)", "",
                "Derived from " + ", ".join(f"`{s}`" for s in info["sources"]) + ".", ""]
        for full in info["functions"]:
            short = full.removeprefix(prefix + "_")
            sig = info["signatures"][short]
            args = ", ".join(a for a, _, _ in sig["args"])
            outs = ", ".join(o for o, _, _ in sig["outs"])
            outs = f"({outs})" if len(sig["outs"]) > 1 else outs
            alias = f", or `compiled.{short}`" if model == "paper" and short in PAPER_NAMES else ""
            out += [f"### `{full}`", "",
                    f"Python: `compiled.model({model!r}).{short}({args}) -> {outs}`{alias}", "",
                    "| C | name | shape | entries |", "|---|---|---|---|"]
            for kind, k, name, shape, entries in docs[full]:
                out.append(f"| `{kind}[{k}]` | `{name}` | {_cell(shape)} | {_cell(entries)} |")
            out.append("")
        out += [f"### Dimensions and indices of `{prefix}.h`", "", "```c",
                _defines(header, prefix), "```", ""]
    laws = manifest.get("controllers", {})
    if laws:
        out += ["## Control laws", "", "| law | function | gains | design | uses the rider |",
                "|---|---|---|---|---|"]
        for law, c in laws.items():
            out.append(f"| `{law}` | `{c['function']}` | {', '.join(c['gains'])} | "
                       f"{c['design']} | {'yes' if c['uses_rider'] else 'no'} |")
        out.append("")
    sensors = manifest.get("sensors", {})
    if sensors:
        out += ["## Sensor sets", "", "| set | channel | unit | kind | MuJoCo element | "
                "axis and sign |", "|---|---|---|---|---|---|"]
        for name, s in sensors.items():
            for c, u, k, el, meaning in zip(s["channels"], s["units"], s["kinds"],
                                            s["elements"], s["meanings"], strict=True):
                element = f"`{el[0]}` {el[1]}" if el else "(the six states)"
                out.append(f"| `{name}` | `{c}` | {u} | {k} | {element} | {meaning or c} |")
        out += ["", "| set | bias states | generated functions |", "|---|---|---|"]
        for name, s in sensors.items():
            biases = ", ".join(f"`{b['name']}` (on `{b['channel']}`)" for b in s["biases"])
            funcs = ", ".join(f"`{f}`" for f in s["functions"].values())
            out.append(f"| `{name}` | {biases or 'none'} | {funcs} |")
        out.append("")
    return "\n".join(out)
