"""`sbr-codegen` command line: one thin module per subcommand, exit 0 ok / 1 check failed /
2 bad usage (one line on stderr, nothing written).

Each subcommand module has ``add_arguments(parser)`` and ``run(args) -> int``: it parses,
calls a study, hands the result to the report writers. Bad usage anywhere raises
:class:`~sbr_codegen.cli.args.UsageError` (or a scenario's ``ScenarioError``), turned into
the one-line refusal here, once. Every other failure is one line too: a system error
(a disk full, a file that vanished) exits 1 naming it; an internal error (a bug) exits 1
with the traceback saved to a log file (``--debug`` shows it instead). Ctrl-C (exit 130)
and SIGTERM (exit 143) unwind the command: nothing is left behind.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import tempfile
import threading
import traceback
from collections.abc import Iterator

from sbr_codegen.cli.args import UsageError
from sbr_codegen.runtime.scenario import ScenarioError

PROG = "sbr-codegen"
MAX_LINE = 2000  # characters of the one stderr line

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
    "crosscheck": "the MuJoCo twin beside the generated models: do the conclusions hold?",
    "replay": "the rider (and the robot's constants) from a recorded log",
    "inductance": "the largest motor inductance at which each controller still holds",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise UsageError(f"{self.prog}: error: {message}")


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every subcommand; given ``argv``, only the subcommand it names (its
    first word that is not an option) gets its module imported and its arguments, so a
    command does not pay for the others' imports (SymPy for export, ...)."""
    words = [a for a in argv or () if not a.startswith("-")]
    chosen = words[0] if argv is not None and words and words[0] in COMMANDS else None
    parser = _Parser(prog=PROG, description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an internal error instead of logging it")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, help_ in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        if chosen in (None, name):
            module = importlib.import_module(f"sbr_codegen.cli.{name}")
            module.add_arguments(p)
            p.set_defaults(_run=module.run)
    return parser


def _say(message: str) -> None:
    """One line on stderr, whatever the message holds."""
    line = " ".join(str(message).split())
    print(line if len(line) <= MAX_LINE else line[:MAX_LINE - 3] + "...", file=sys.stderr)


def _log(exc: BaseException) -> str:
    """The traceback of ``exc`` in a new log file; its path."""
    fd, path = tempfile.mkstemp(prefix=f"{PROG}-error-", suffix=".log")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(f"{PROG} {' '.join(sys.argv[1:])}\n{''.join(traceback.format_exception(exc))}")
    return path


class Terminated(BaseException):
    """SIGTERM (``timeout``, ``kill``): unwinds like Ctrl-C (staged folders, workers go)."""


def _terminated(signum: int, frame) -> None:
    raise Terminated


@contextlib.contextmanager
def _sigterm_unwinds() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` in the main thread while the block runs (the
    previous handler is restored after; off the main thread nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: list[str] | None = None) -> int:
    with _sigterm_unwinds():
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    debug = False
    try:
        argv = sys.argv[1:] if argv is None else argv
        args = build_parser(argv).parse_args(argv)
        debug = args.debug
        return args._run(args)
    except (UsageError, ScenarioError) as exc:
        text = str(exc)
        _say(text if text.startswith(PROG) else f"{PROG}: error: {text}")
        return 2
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else 2
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (silence the flush at exit)
        return 0
    except KeyboardInterrupt:
        _say(f"{PROG}: interrupted; nothing written")
        return 130
    except Terminated:
        _say(f"{PROG}: terminated (SIGTERM); nothing written")
        return 128 + signal.SIGTERM
    except MemoryError:
        _say(f"{PROG}: error: out of memory; nothing written (lower [limits] max_memory_gb "
             "of the scenario, or ask for less)")
        return 1
    except OSError as exc:  # the system failed (a disk full, a file gone): not a bug
        if debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        _say(f"{PROG}: error: {where}{exc.strerror or exc}; nothing written")
        return 1
    except Exception as exc:
        if debug:
            raise
        _say(f"{PROG}: internal error ({type(exc).__name__}: {exc}); this is a bug, please "
             f"report it with the traceback saved in {_log(exc)} (or rerun with --debug)")
        return 1
