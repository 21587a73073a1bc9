"""The API reference pages: one page per public module of the runtime (the modules
``sbr_codegen.runtime`` lists in ``__all__``, and the package itself), each the module's
docstring and its public members (autodoc + numpydoc), written at every build so a new
module gets its page without anyone typing it."""

from __future__ import annotations

import importlib
from pathlib import Path

#: The packages whose public modules are documented, and the extra modules.
PUBLIC = ("sbr_codegen", "sbr_codegen.runtime")
SUBMODULES = ("sbr_codegen.runtime.scenario.rules", "sbr_codegen.runtime.scenario.sections",
              "sbr_codegen.runtime.scenario.overlays", "sbr_codegen.runtime.plants.generated")


def modules() -> list[str]:
    """Every module of the API reference, in page order.

    Returns
    -------
    list of str
        The packages of :data:`PUBLIC`, the runtime's public modules, then
        :data:`SUBMODULES`.
    """
    runtime = importlib.import_module("sbr_codegen.runtime")
    listed = sorted(f"sbr_codegen.runtime.{m}" for m in runtime._MODULES)
    return [*PUBLIC, *listed, *SUBMODULES]


def write(folder: Path) -> list[Path]:
    """Write one page per module into ``folder`` (its old pages removed first).

    Parameters
    ----------
    folder : Path
        ``docs/reference/api``.

    Returns
    -------
    list of Path
        The pages written.
    """
    for old in folder.glob("sbr_codegen*.md"):
        old.unlink()
    pages = []
    for name in modules():
        page = folder / f"{name}.md"
        text = f"# `{name}`\n\n```{{eval-rst}}\n.. automodule:: {name}\n"
        if name in PUBLIC:  # a package of lazy names: link each to where it is documented
            text += "   :no-members:\n```\n\n" + _names(name)
        else:
            text += "   :members:\n```\n"
        page.write_text(text, encoding="utf-8")
        pages.append(page)
    return pages


def _names(package: str) -> str:
    """The public names of a package of lazy names, each linked to its definition."""
    runtime = importlib.import_module("sbr_codegen.runtime")
    rows = ["| name | defined in |", "|---|---|"]
    for n in importlib.import_module(package).__all__:
        if n in runtime._MODULES:
            rows.append(f"| {{py:mod}}`{n} <sbr_codegen.runtime.{n}>` | (a module) |")
        else:
            where = getattr(runtime, n).__module__  # where it is defined (and documented)
            rows.append(f"| {{py:obj}}`{n} <{where}.{n}>` | {{py:mod}}`{where}` |")
    return "\n".join(rows) + "\n"
