"""`make mutate`: mutation scores of the core, per module, and the hand-written mutants.

Usage: python -m tests.mutation [--modules metrics,scenario] [--all] [--no-hand | --hand-only]
                                [--hand IDS] [--hand-tests own|suite] [--jobs 2]
                                [--sample N | --mutants NAMES] [--source DIR] [--work DIR]
                                [--json FILE]
       python -m tests.mutation --report saved.json [more.json ...]

Exit 0 when every mutant is killed or listed as equivalent (tests/mutation/equivalent.md),
1 when one survives unexplained (its diff is printed), 2 for bad usage.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from tests.mutation import equivalent, hand, plan
from tests.mutation.mutmut_run import MUTMUT, ModuleResult, Survivor, run_module
from tests.mutation.workspace import ROOT

TARGET = 0.90


def _args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m tests.mutation",
                                description=__doc__.splitlines()[0])
    p.add_argument("--modules", help="comma-separated module stems (default: all but the slow "
                   f"ones: {', '.join(plan.SLOW)}); known: {', '.join(plan.SHORT)}")
    p.add_argument("--all", action="store_true", help="every module, the slow ones included")
    p.add_argument("--hand", help="comma-separated hand mutant ids (default: all)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--no-hand", action="store_true", help="mutmut only")
    mode.add_argument("--hand-only", action="store_true", help="hand-written mutants only")
    p.add_argument("--hand-tests", choices=("own", "suite"), default="own",
                   help="run each hand mutant's own tests (default) or the whole suite "
                        "(minus the wheel and bench tests; to measure an older suite)")
    p.add_argument("--jobs", type=int, default=2, help="mutants run at once (default 2)")
    p.add_argument("--sample", type=int, metavar="N",
                   help="run N mutants of each module that has more, drawn with a fixed seed "
                        "(the score is then an estimate, with its 95 %% interval)")
    p.add_argument("--mutants", metavar="NAMES",
                   help="comma-separated mutmut names (pkg.mod.x_func__mutmut_3) to run, and "
                        "only those, in the one module given (e.g. the survivors of a saved "
                        "--sample run, again after new tests)")
    p.add_argument("--source", type=Path, default=ROOT, help="the checkout to mutate")
    p.add_argument("--work", type=Path, default=ROOT / "build" / "mutation",
                   help="where the copies go (default build/mutation)")
    p.add_argument("--json", type=Path, help="also write the results as JSON")
    p.add_argument("--report", type=Path, nargs="+", metavar="JSON",
                   help="run nothing: the tables of saved --json results (later files win), "
                        "explained with the current equivalent.md")
    a = p.parse_args(argv)
    if a.jobs < 1:
        p.error("--jobs must be >= 1")
    if a.sample is not None and a.sample < 1:
        p.error("--sample must be >= 1")
    if not a.report and not a.hand_only and not MUTMUT.is_file():
        p.error(f"mutmut is not installed in this environment ({MUTMUT}); `make mutate` "
                "installs it (the [mutate] extra)")
    if a.mutants and (a.sample is not None or not a.modules or "," in a.modules):
        p.error("--mutants needs one module (--modules NAME) and no --sample")
    if a.modules:
        unknown = [m for m in a.modules.split(",") if m not in plan.SHORT]
        if unknown:
            p.error(f"unknown module {unknown[0]!r}; known: {', '.join(plan.SHORT)}")
    if a.hand:
        ids = {m.id for m in hand.MUTANTS}
        unknown = [h for h in a.hand.split(",") if h not in ids]
        if unknown:
            p.error(f"unknown hand mutant {unknown[0]!r}")
    return a


def _selected(a: argparse.Namespace) -> list[str]:
    if a.modules:
        return [plan.SHORT[m] for m in a.modules.split(",")]
    return [path for stem, path in plan.SHORT.items() if a.all or stem not in plan.SLOW]


def _pct(num: int, den: int) -> str:
    return f"{100 * num / den:.1f} %" if den else "-"


def module_table(results: list[ModuleResult]) -> str:
    rows = ["| module | mutants | killed | survived (equivalent) | not tested | score | "
            "score without equivalent |", "|---|---|---|---|---|---|---|"]
    tot = {"n": 0, "k": 0, "s": 0, "e": 0, "z": 0}
    for r in results:
        if r.error:
            rows.append(f"| {r.module} | error: {r.error} | | | | | |")
            continue
        s, e, z = len(r.survivors), r.equivalent, r.total - r.killed - len(r.survivors)
        n = f"{r.total} of {r.population} (sample)" if r.population else f"{r.total}"
        score = _pct(r.killed, r.total - e)
        if r.population:
            lo, hi = wilson(r.killed, r.total - e)
            score += f" ({100 * lo:.0f}-{100 * hi:.0f} %)"
        rows.append(f"| {r.module} | {n} | {r.killed} | {s} ({e}) | {z} | "
                    f"{_pct(r.killed, r.total)} | {score} |")
        for k, v in zip("nksez", (r.total, r.killed, s, e, z), strict=True):
            tot[k] += v
    rows.append(f"| all | {tot['n']} | {tot['k']} | {tot['s']} ({tot['e']}) | {tot['z']} | "
                f"{_pct(tot['k'], tot['n'])} | {_pct(tot['k'], tot['n'] - tot['e'])} |")
    return "\n".join(rows)


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of a proportion k / n (a sampled mutation score)."""
    if n == 0:
        return 0.0, 1.0
    p, d = k / n, 1 + z * z / n
    mid, half = p + z * z / (2 * n), z * (p * (1 - p) / n + z * z / (4 * n * n)) ** 0.5
    return (mid - half) / d, (mid + half) / d


def hand_table(results: list[hand.HandResult]) -> str:
    rows = ["| hand mutant | file | stands for | result |", "|---|---|---|---|"]
    for r in results:
        rows.append(f"| {r.mutant.id} | {r.mutant.path} | {r.mutant.bug} | {r.status}"
                    f"{' (' + r.detail + ')' if r.status == 'error' else ''} |")
    killed = sum(r.status == "killed" for r in results)
    rows.append(f"| all | | | {killed} of {len(results)} killed |")
    return "\n".join(rows)


def _unexplained(results: list[ModuleResult]) -> list[str]:
    out = []
    for r in results:
        for s in r.survivors:
            if s.reason is None:
                out.append(f"{r.module} :: {s.function} ({s.name})\n  - {s.removed.strip()}\n"
                           f"  + {s.added.strip()}")
        out.extend(f"{r.module} :: {n}" for n in r.untested)
    return out


def _to_json(modules: list[ModuleResult], hands: list[hand.HandResult]) -> dict:
    return {"modules": [{"module": r.module, "counts": r.counts, "seconds": r.seconds,
                         "error": r.error, "untested": r.untested, "population": r.population,
                         "survivors": [vars(s) for s in r.survivors]} for r in modules],
            "hand": [{"id": h.mutant.id, "status": h.status, "seconds": h.seconds,
                      "detail": h.detail} for h in hands]}


def _from_json(paths: list[Path], entries: list[equivalent.Entry]
               ) -> tuple[list[ModuleResult], list[hand.HandResult]]:
    """Results saved by --json (a later file replaces a module or hand mutant of an earlier
    one), every survivor explained again with the current equivalent.md."""
    modules: dict[str, ModuleResult] = {}
    hands: dict[str, hand.HandResult] = {}
    by_id = {m.id: m for m in hand.MUTANTS}
    for path in paths:
        data = json.loads(path.read_text())
        for d in data["modules"]:
            r = ModuleResult(d["module"], d["counts"], seconds=d["seconds"], error=d["error"],
                             untested=d.get("untested", []), population=d.get("population"))
            for s in d["survivors"]:
                s["reason"] = equivalent.explain(entries, r.module, s["function"],
                                                 s["removed"], s["added"])
                r.survivors.append(Survivor(**s))
            modules[r.module] = r
        for h in data["hand"]:
            hands[h["id"]] = hand.HandResult(by_id[h["id"]], h["status"], h["seconds"],
                                             h["detail"])
    order = list(plan.MODULES)
    return sorted(modules.values(), key=lambda r: order.index(r.module)), list(hands.values())


def main(argv: list[str] | None = None) -> int:
    a = _args(argv)
    entries = equivalent.load()
    if a.report:
        modules, hands = _from_json(a.report, entries)
    else:
        modules, hands = _run(a, entries)
    if modules:
        print("\n" + module_table(modules))
    if hands:
        print("\n" + hand_table(hands))
    bad = _unexplained(modules) + [f"hand mutant {h.mutant.id}: {h.status} {h.detail}"
                                   for h in hands if h.status != "killed"]
    bad += [f"{r.module}: {r.error}" for r in modules if r.error]
    if bad:
        print("\nnot killed and not listed in tests/mutation/equivalent.md:")
        print("\n".join(bad))
    if a.json:
        a.json.write_text(json.dumps(_to_json(modules, hands), indent=1) + "\n")
    return 1 if bad else 0


def _run(a: argparse.Namespace, entries: list[equivalent.Entry]
         ) -> tuple[list[ModuleResult], list[hand.HandResult]]:
    a.work.mkdir(parents=True, exist_ok=True)
    modules: list[ModuleResult] = []
    if not a.hand_only:
        for module in _selected(a):
            work = a.work / Path(module).stem
            shutil.rmtree(work, ignore_errors=True)
            print(f"mutmut: {module} ...", flush=True)
            r = run_module(a.source, work, module, list(plan.MODULES[module]), a.jobs, entries,
                           a.sample, a.mutants.split(",") if a.mutants else None)
            modules.append(r)
            print(f"  {r.killed} of {r.total} killed, {len(r.survivors)} survived "
                  f"({r.equivalent} equivalent), {len(r.untested)} not tested, "
                  f"{r.seconds:.0f} s{'; ' + r.error if r.error else ''}", flush=True)
    hands: list[hand.HandResult] = []
    if not a.no_hand:
        only = tuple(a.hand.split(",")) if a.hand else None
        print(f"hand-written mutants ({len(only or hand.MUTANTS)}) ...", flush=True)
        hands = hand.run_all(a.source, a.work, a.jobs, only,
                             hand.SUITE if a.hand_tests == "suite" else None)
    return modules, hands


if __name__ == "__main__":
    sys.exit(main())
