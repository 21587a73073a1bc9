"""Sphinx extension of the site: the pages generated from the code, and the results runs.

At ``builder-inited`` it writes ``docs/_generated/`` (never committed): the CLI reference
(from the argparse parsers), the scenario reference (section dataclasses + defaults.toml),
the generated functions (manifest.json + headers), the module, test and Makefile lists, and
the calibration's provenance; and it starts `reproduce` and `audit` in the background. The
pages that include their outputs are read last (``env-before-read-docs``), after waiting
for the runs (``source-read``), so the runs overlap the tutorials' execution.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from sbr_docs import api_ref, cli_ref, generated_ref, json_schema, results, scenario_ref, tree_ref

GEN = Path(__file__).resolve().parents[2] / "_generated"
#: Pages that include the results runs' outputs: docname -> the runs they need.
WAITING = {"index": ("reproduce",), "results/reproduction": ("reproduce",),
           "results/audit": ("audit",),
           "howto/read-outputs": ("reproduce",)}

_runs: dict[str, results.Run] = {}


def _write(name: str, text: str) -> None:
    (GEN / name).write_text(text, encoding="utf-8")


def _generate(app) -> None:
    shutil.rmtree(GEN, ignore_errors=True)
    GEN.mkdir(parents=True)
    api_ref.write(GEN.parent / "reference" / "api")
    _write("cli.md", cli_ref.render())
    _write("scenario.md", scenario_ref.render())
    _write("generated_functions.md", generated_ref.render())
    _write("modules.md", tree_ref.modules())
    _write("tests.md", tree_ref.tests())
    _write("make_targets.md", tree_ref.make_targets())
    for name in results.COMMITTED:
        _write(f"{name}_provenance.md", results.provenance(name) + "\n")
    _write("calibration_schema.md",
           json_schema.render(results.CALIBRATION / "calibration.json"))
    _runs.update(results.start(GEN / "results"))


def _read_last(app, env, docnames: list[str]) -> None:
    waiting = [d for d in docnames if d in WAITING]
    docnames[:] = [d for d in docnames if d not in WAITING] + waiting


def _wait(app, docname: str, source: list[str]) -> None:
    for name in WAITING.get(docname, ()):
        run = _runs[name]
        if run.seconds is None:
            run.wait()
            _write(f"{name}_provenance.md", run.provenance() + "\n")
            if name == "reproduce":
                _write("summary_schema.md", json_schema.render(run.out / "summary.json"))


def _stop(app, exc) -> None:
    for run in _runs.values():  # a build that failed early leaves no command running
        if run.process.poll() is None:
            run.process.kill()
            run.process.wait()


def setup(app) -> dict:
    app.connect("builder-inited", _generate)
    app.connect("env-before-read-docs", _read_last)
    app.connect("source-read", _wait)
    app.connect("build-finished", _stop)
    return {"version": "1", "parallel_read_safe": False, "parallel_write_safe": True}
