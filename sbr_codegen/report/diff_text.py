"""The text of `sbr-codegen diff`: derived vs printed item by item (Eq numbers, status,
difference, the corrected form), one item in full, and what a regeneration would change."""

from __future__ import annotations

import sympy as sp

from sbr_codegen.derivation import printed
from sbr_codegen.derivation.check import Result


def _display_name(name: str) -> str:
    """theta_p_ddot -> thetaddot_p, so SymPy's pretty printer shows a double dot over
    theta with subscript p (it reads a trailing "_ddot" as a subscript otherwise)."""
    for suffix in ("_ddot", "_dot"):
        if name.endswith(suffix):
            head, _, sub = name.removesuffix(suffix).partition("_")
            return head + suffix[1:] + (f"_{sub}" if sub else "")
    return name


def _pretty(expr: sp.Expr) -> str:
    shown = {s: sp.Symbol(_display_name(s.name)) for s in expr.free_symbols
             if isinstance(s, sp.Symbol) and s.name.endswith("dot")}
    return sp.pretty(expr.xreplace(shown), use_unicode=True, wrap_line=False)


def table(results: list[Result]) -> str:
    """One line per item (with the difference and corrected form where it is not a match)
    and the counts."""
    width = max(len(r.name) for r in results)
    L = [f"{'item':<{width}}  eq   status"]
    for r in results:
        flag = "" if r.status == "match" or r.documented else "  (undocumented)"
        L.append(f"{r.name:<{width}}  {r.equation:<4} {r.status}{flag}")
        if r.status != "match":
            L.append(f"{'':<{width}}    derived - printed = {r.difference}")
            L.append(f"{'':<{width}}    corrected: {r.derived}")
    counts = {s: sum(r.status == s for r in results) for s in ("match", "misprint", "differs")}
    L.append(", ".join(f"{n} {s}" for s, n in counts.items()))
    return "\n".join(L)


def item(r: Result) -> str:
    """One item in full: derived, printed, their difference and the erratum."""
    L = [f"{r.name} (Eq {r.equation}): {r.status}", "", "derived:", _pretty(r.derived), "",
         "printed:", _pretty(r.printed)]
    if r.status != "match":
        note = printed.DOCUMENTED_ERRATA.get(r.name, "undocumented difference")
        L += ["", "derived - printed:", _pretty(r.difference), "", f"erratum: {note}"]
    return "\n".join(L)


def changes_table(rows: list[dict[str, str]]) -> str:
    """What `make regenerate` would change, one line per generated expression."""
    L = []
    for r in rows:
        L.append(f"{r['model']:<10} {r['item']:<10} {r['status']}")
        if r["difference"]:
            L.append(f"{'':<21}new - generated = {r['difference']}")
    changed = [r for r in rows if r["status"] != "unchanged"]
    L.append(f"{len(changed)} of {len(rows)} generated expressions would change"
             + ("; run make regenerate" if changed else ""))
    return "\n".join(L)
