"""`sbr-codegen diff`: the derived equations against the paper's printed closed forms.

Exit status 0 when every item matches or is a documented misprint (ERRATA.md), 1 when
an undocumented difference appears, 2 for bad usage.
"""

from __future__ import annotations

import argparse
import json
import sys

import sympy as sp


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--item", metavar="NAME", help="show one item in full (e.g. B1, eq42)")
    p.add_argument("--json", action="store_true", help="print a JSON list of items")
    p.add_argument("--against-generated", action="store_true",
                   help="compare the current derivation with generated/manifest.json "
                        "coefficient by coefficient (what `make regenerate` would change)")


def _cli_usage(msg: str) -> int:
    print(f"sbr-codegen diff: error: {msg}", file=sys.stderr)
    return 2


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


def against_generated(as_json: bool, only: str | None) -> int:
    """Exit 0 if generated/ was made from the current model, 1 listing what changed."""
    from derivation import check
    from derivation import symbols as S
    from sbr_codegen.codegen.build import GENERATED
    from sbr_codegen.codegen.models import MODELS

    manifest = json.loads((GENERATED / "manifest.json").read_text())
    known = S.PARAMS + S.STATE + S.INPUT + S.DISTURBANCE + S.REFERENCE + S.GAINS
    local = {s.name: s for s in known}
    rows = []
    for name, model in MODELS.items():
        old = manifest["models"].get(name, {}).get("expressions", {})
        new = {f"x_dot[{i}]": e for i, e in enumerate(model.x_dot())}
        new.update(model.coefficients())
        for key in sorted(set(old) | set(new)):
            if only not in (None, key):
                continue
            if key not in new or key not in old:
                rows.append({"model": name, "item": key, "status": "added" if key in new
                             else "removed", "difference": ""})
                continue
            diff = new[key] - sp.sympify(old[key], locals=local)
            same = check.is_zero(diff)
            rows.append({"model": name, "item": key, "status": "unchanged" if same else "changed",
                         "difference": "" if same else str(check.tidy(diff))})
    if only is not None and not rows:
        return _cli_usage(f"unknown generated item {only!r}")
    changed = [r for r in rows if r["status"] != "unchanged"]
    if as_json:
        print(json.dumps(rows, indent=2))
    else:
        for r in rows:
            print(f"{r['model']:<10} {r['item']:<10} {r['status']}")
            if r["difference"]:
                print(f"{'':<21}new - generated = {r['difference']}")
        print(f"{len(changed)} of {len(rows)} generated expressions would change"
              + ("; run make regenerate" if changed else ""))
    return 1 if changed else 0


def run(args: argparse.Namespace) -> int:
    from derivation import check, printed

    if args.against_generated:
        return against_generated(args.json, args.item)

    if args.item is not None and args.item not in printed.BY_NAME:
        return _cli_usage(f"unknown item {args.item!r}; known: {', '.join(printed.BY_NAME)}")
    results = check.compare()
    status = check.verdict(results)
    shown = [r for r in results if args.item in (None, r.name)]
    if args.json:
        print(json.dumps([r.as_json() for r in shown], indent=2))
        return status
    if args.item is not None:
        (r,) = shown
        print(f"{r.name} (Eq {r.equation}): {r.status}")
        print("\nderived:\n" + _pretty(r.derived))
        print("\nprinted:\n" + _pretty(r.printed))
        if r.status != "match":
            print("\nderived - printed:\n" + _pretty(r.difference))
            note = printed.DOCUMENTED_ERRATA.get(r.name, "undocumented difference")
            print(f"\nerratum: {note}")
        return status
    width = max(len(r.name) for r in shown)
    print(f"{'item':<{width}}  eq   status")
    for r in shown:
        flag = "" if r.status == "match" or r.documented else "  (undocumented)"
        print(f"{r.name:<{width}}  {r.equation:<4} {r.status}{flag}")
        if r.status != "match":
            print(f"{'':<{width}}    derived - printed = {r.difference}")
            print(f"{'':<{width}}    corrected: {r.derived}")
    counts = {s: sum(r.status == s for r in shown) for s in ("match", "misprint", "differs")}
    print(", ".join(f"{n} {s}" for s, n in counts.items()))
    return status
