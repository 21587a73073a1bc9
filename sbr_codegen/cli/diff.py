"""`sbr-codegen diff [--item NAME] [--json] [--against-generated]`: the derived equations
against the paper's printed closed forms. Exit 0 when every item matches or is a documented
misprint (ERRATA.md), 1 when an undocumented difference appears, 2 for bad usage."""

from __future__ import annotations

import argparse
import json

from sbr_codegen.cli.args import UsageError
from sbr_codegen.runtime.textfile import show


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--item", metavar="NAME", help="show one item in full (e.g. B1, eq42)")
    p.add_argument("--json", action="store_true", help="print a JSON list of items")
    p.add_argument("--against-generated", action="store_true",
                   help="compare the current derivation with generated/manifest.json "
                        "coefficient by coefficient (what `make regenerate` would change)")


def run(args: argparse.Namespace) -> int:
    from sbr_codegen.derivation import check, printed
    from sbr_codegen.report import diff_text

    if args.against_generated:
        from sbr_codegen.codegen.changes import changes

        rows = changes(args.item)
        if args.item is not None and not rows:
            raise UsageError(f"sbr-codegen diff: error: unknown generated item {show(args.item)}")
        print(json.dumps(rows, indent=2, allow_nan=False) if args.json
              else diff_text.changes_table(rows))
        return 1 if any(r["status"] != "unchanged" for r in rows) else 0
    if args.item is not None and args.item not in printed.BY_NAME:
        raise UsageError(f"sbr-codegen diff: error: unknown item {show(args.item)}; known: "
                         f"{', '.join(printed.BY_NAME)}")
    results = check.compare()
    shown = [r for r in results if args.item in (None, r.name)]
    if args.json:
        print(json.dumps([r.as_json() for r in shown], indent=2, allow_nan=False))
    elif args.item is not None:
        print(diff_text.item(shown[0]))
    else:
        print(diff_text.table(shown))
    return check.verdict(results)
