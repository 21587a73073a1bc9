"""`sbr-codegen` command line: one subcommand per module, exit 0 ok / 1 check failed / 2 usage."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

#: subcommand -> (module, one-line help). Each module has add_arguments(p) and run(args).
COMMANDS: dict[str, tuple[str, str]] = {
    "diff": ("sbr_codegen.diff", "compare the derived equations with the paper's printed forms"),
    "simulate": ("sbr_codegen.simulate", "run one case or scenario: ESMC and SMC side by side"),
    "reproduce": ("sbr_codegen.reproduce", "run the paper's seven cases and write a report"),
    "audit": ("sbr_codegen.audit",
              "audit the paper's model against the independent Lagrangian model"),
    "sweep": ("sbr_codegen.sweep", "stability maps of SMC and ESMC over (M_R, L_r)"),
    "bench": ("sbr_codegen.bench", "benchmarks: generated code against a NumPy baseline"),
}


class UsageError(Exception):
    """Bad usage: reported as one line on stderr with exit status 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise UsageError(f"{self.prog}: error: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sbr-codegen", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (module, help_) in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        importlib.import_module(module).add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return importlib.import_module(args._module).run(args)
    except UsageError as exc:
        print(exc, file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (silence the flush at exit)
        return 0
