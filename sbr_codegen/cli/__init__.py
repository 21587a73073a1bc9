"""`sbr-codegen` command line: one thin module per subcommand, exit 0 ok / 1 check failed /
2 bad usage (one line on stderr, nothing written).

Each subcommand module has ``add_arguments(parser)`` and ``run(args) -> int``: it parses,
calls a study, hands the result to the report writers. Bad usage anywhere raises
:class:`~sbr_codegen.cli.args.UsageError` (or a scenario's ``ScenarioError``), turned into
the one-line refusal here, once.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from sbr_codegen.cli.args import UsageError
from sbr_codegen.runtime.scenario import ScenarioError

#: subcommand -> one-line help; the module is sbr_codegen.cli.<subcommand>.
COMMANDS: dict[str, str] = {
    "diff": "compare the derived equations with the paper's printed forms",
    "simulate": "run one case or scenario: ESMC and SMC side by side",
    "reproduce": "run the paper's seven cases and write a report",
    "audit": "audit the paper's model against the independent Lagrangian model",
    "sweep": "stability maps of SMC and ESMC over (M_R, L_r)",
    "bench": "benchmarks: generated code against a NumPy baseline",
    "export": "the ESMC controller step as a C99 package for a microcontroller",
    "calibrate": "fit the settings the paper leaves open to the numbers it reports",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise UsageError(f"{self.prog}: error: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="sbr-codegen", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, help_ in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        module = importlib.import_module(f"sbr_codegen.cli.{name}")
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args._run(args)
    except UsageError as exc:
        print(exc, file=sys.stderr)
        return 2
    except ScenarioError as exc:
        print(f"sbr-codegen: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (silence the flush at exit)
        return 0
