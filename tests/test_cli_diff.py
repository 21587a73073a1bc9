"""`sbr-codegen diff`: exit codes 0 / 1 / 2 and the JSON shape."""

import dataclasses
import json

from sbr_codegen.cli import main
from sbr_codegen.derivation import check, printed
from tests import golden


def test_diff_exits_0_and_prints_a_table(capsys):
    assert main(["diff"]) == 0
    out = capsys.readouterr().out
    assert "eq42" in out and "misprint" in out and "0 differs" in out


def test_diff_json_parses(capsys, update_goldens):
    assert main(["diff", "--json"]) == 0
    text = capsys.readouterr().out
    golden.check("diff.json", text, update_goldens)
    rows = json.loads(text)
    assert {"name", "equation", "status", "derived", "printed", "difference"} <= rows[0].keys()
    assert {r["name"]: r["status"] for r in rows}["A"] == "match"


def test_diff_one_item(capsys):
    assert main(["diff", "--item", "eq32"]) == 0
    out = capsys.readouterr().out
    assert "misprint" in out and "moment arm" in out


def test_diff_exits_1_on_undocumented_difference(monkeypatch, capsys):
    bad = tuple(dataclasses.replace(p, expr=p.expr * 2) if p.name == "C2" else p
                for p in printed.ITEMS)
    monkeypatch.setattr(printed, "ITEMS", bad)
    assert main(["diff"]) == 1
    assert "differs" in capsys.readouterr().out


def test_diff_bad_usage_exits_2_with_one_line(capsys):
    assert main(["diff", "--no-such-option"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no-such-option" in err[0]
    assert main(["diff", "--item", "B9"]) == 2
    assert "unknown item 'B9'" in capsys.readouterr().err


def test_the_table_flags_a_misprint_as_undocumented_only_when_errata_lack_it(monkeypatch,
                                                                              capsys):
    """Each result says whether its name is in the errata; the table marks the misprints
    that are not (eq42 once ERRATA.md's list loses it) and no documented one (eq32)."""
    results = {r.name: r for r in check.compare(errata={"eq32": "documented"})}
    assert results["eq32"].documented is True and results["eq42"].documented is False
    assert results["A"].documented is False  # a match is in no errata list
    monkeypatch.setattr(printed, "DOCUMENTED_ERRATA",
                        {"eq32": printed.DOCUMENTED_ERRATA["eq32"]})
    assert main(["diff"]) == 1
    lines = {ln.split()[0]: ln for ln in capsys.readouterr().out.splitlines() if ln.strip()}
    assert lines["eq42"].endswith("misprint  (undocumented)")
    assert lines["eq32"].endswith("misprint")
