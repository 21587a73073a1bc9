"""`sbr-codegen calibrate [--fit ROWS] [--settings NAMES] [--out DIR] [--json]`: fit the
settings the paper leaves open to the numbers it reports, classify every claim, write
calibration.md, calibration.json and calibrated.toml (a ``--defaults`` overlay)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from sbr_codegen import atomic
from sbr_codegen.cli import progress
from sbr_codegen.cli.args import MAX_THREADS, UsageError, integer_in, out_folder, setting
from sbr_codegen.report import calibration, files
from sbr_codegen.runtime import limits
from sbr_codegen.runtime.scenario import load_case
from sbr_codegen.studies.calibration import calibrate, classify
from sbr_codegen.studies.calibration.open_settings import SETTINGS
from sbr_codegen.studies.claims import PAIR
from sbr_codegen.studies.claims.catalog import claims_of


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fit", default="default", metavar="ROWS",
                   help="claims to fit: comma-separated keys such as 3.max_delta_difference, "
                        "or 'default' (the rows that depend on open settings)")
    p.add_argument("--settings", default="all", metavar="NAMES",
                   help="open settings to fit, comma-separated (default: all)")
    p.add_argument("--out", type=Path, default=Path("results/calibration"),
                   help="folder for calibration.md, calibration.json, calibrated.toml")
    p.add_argument("--json", action="store_true", help="also print calibration.json")
    p.add_argument("--seed", type=integer_in(0, 2**32 - 1, "a seed"), default=0,
                   help="seed of the global search")
    p.add_argument("--threads", type=integer_in(1, MAX_THREADS, "a number of C threads"),
                   default=2, help="C threads for the runs")
    p.add_argument("--duration", type=setting("simulation", "duration"),
                   help="override every case's duration [s] (quick looks; the paper's "
                        "rows are 60 s runs)")


def _names(spec: str, known: list[str], option: str, default: tuple[str, ...]
           ) -> tuple[str, ...]:
    """The comma-separated names of ``spec`` (each known), or ``default``."""
    if spec in ("default", "all"):
        return default
    names = [s.strip() for s in spec.split(",") if s.strip()]
    unknown = [s for s in names if s not in known]
    if unknown or not names:
        raise UsageError(f"sbr-codegen calibrate: error: {option} {spec!r}: unknown "
                         f"{', '.join(unknown) or 'nothing given'}; known: {', '.join(known)}")
    return tuple(dict.fromkeys(names))


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    scenarios = {n: load_case(n) for n in calibrate.CASES}
    if args.duration is not None:
        scenarios = {n: sc.with_changes(duration=args.duration) for n, sc in scenarios.items()}
    claims = claims_of(scenarios)
    rows = _names(args.fit, [k for k, c in claims.items() if c.fittable], "--fit",
                  calibrate.DEFAULT_FIT)
    names = _names(args.settings, list(SETTINGS), "--settings", tuple(SETTINGS))
    # One evaluation runs both controllers of every case, keeping their series at once;
    # the number of evaluations is the search's (printed as it goes, ~900 by default).
    evaluation = limits.combine("one evaluation of the fit", *(
        limits.runs(sc, len(PAIR), kept=len(PAIR)) for sc in scenarios.values()))
    first = next(iter(scenarios.values()))
    limits.check(evaluation, first.limits, "calibrate", "use a shorter --duration")
    final = out_folder(args.out)

    # The bar counts up to the search's budget, so its ETA is an upper bound.
    evals_bar = progress.bar(calibrate.BUDGET, "evaluation", quiet=args.json)

    def say(msg: str) -> None:
        progress.say(evals_bar, f"[{time.perf_counter() - t0:5.1f} s] {msg}")

    with evals_bar:
        fit = calibrate.fit(rows, names, scenarios=scenarios, seed=args.seed,
                            threads=args.threads, progress=say, evaluated=evals_bar.update)
    verdicts, evidence = classify.classify(fit, claims, scenarios, args.threads)
    result = calibration.to_dict(fit, verdicts, evidence, time.perf_counter() - t0)
    with atomic.staged_folder(final) as out:
        calibration.write(out, fit, verdicts, result)
    if args.json:
        print(files.to_json(result), end="")
    counts = {k: sum(v.klass == k for v in verdicts)
              for k in ("reproduced", "explained", "contradiction")}
    say(f"{fit.n_evals} evaluations, {result['fit']['compiled_runs']} compiled runs; "
        + ", ".join(f"{n} {k}" for k, n in counts.items()) + f"; wrote {final}")
    return 0
