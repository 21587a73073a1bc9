"""The API reference pages: one page per module of the runtime, and the packages of lazy
names, each the module's docstring and its public members (autodoc + numpydoc), written at
every build so a new module gets its page without anyone typing it."""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

#: The packages of lazy names, documented by a table of links to where each name is defined.
PUBLIC = ("sbr_codegen", "sbr_codegen.runtime")


def modules() -> list[str]:
    """Every module of the API reference, in page order: the packages of :data:`PUBLIC`,
    then every documented module of ``sbr_codegen.runtime`` (found by walking the package,
    so a new module gets its page and its docstring test without anyone listing it).

    Returns
    -------
    list of str
        Module names.
    """
    runtime = importlib.import_module("sbr_codegen.runtime")
    found = sorted(m.name for m in pkgutil.walk_packages(runtime.__path__, "sbr_codegen.runtime.")
                   if not m.name.rsplit(".", 1)[-1].startswith("_"))
    # a package of data files only (scenarios/) has no docstring and nothing to document
    return [*PUBLIC, *(m for m in found if importlib.import_module(m).__doc__)]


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
