"""The site's reference pages are generated from the code (docs/_ext/sbr_docs): every
scenario key with its rule, default and reason, every option of every command, every
generated function with the arguments its header documents, and the JSON schemas read
off real outputs. These tests check the generators against the sources they read, and
that defaults.toml gives every value it sets a reason (the project's rule for open
settings)."""

import argparse
import json
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
from sbr_docs import cli_ref, generated_ref, json_schema, scenario_ref, tree_ref  # noqa: E402

from sbr_codegen import cli  # noqa: E402
from sbr_codegen.runtime.scenario import defaults_path, sections  # noqa: E402

DEFAULTS = Path(str(defaults_path())).read_text(encoding="utf-8")


def test_every_value_of_defaults_toml_has_a_reason():
    commented = scenario_ref.read_comments(DEFAULTS)
    values = tomllib.loads(DEFAULTS)
    missing = [f"{s}.{k}" for s, table in values.items() for k in table
               if not any(commented.reason(s, k))]
    assert not missing, f"values of defaults.toml without a reason: {missing}"


def test_read_comments_attaches_blocks_and_inline_comments():
    text = ("# head\n\n[a]\n# block one\n# continued\nx = 1  # inline x\ny = 'a # b'\n\n"
            "z = 2\n# block two\nw = [1, 2]  # inline w\n")
    c = scenario_ref.read_comments(text)
    assert c.head == "head"
    assert c.reason("a", "x") == ("block one continued", "inline x")
    assert c.reason("a", "y") == ("block one continued", "")   # '#' inside a string
    assert c.reason("a", "z") == ("", "")                        # after a blank line
    assert c.reason("a", "w") == ("block two", "inline w")


def test_the_scenario_page_lists_every_key_with_its_rule_and_default():
    page = scenario_ref.render()
    values = tomllib.loads(DEFAULTS)
    for section, keys in scenario_ref.settable_keys().items():
        assert f"## `[{section}]`" in page
        part = page.split(f"## `[{section}]`", 1)[1].split("\n## ", 1)[0]
        rules = sections.rules(section)
        for key in keys:
            row = next((line for line in part.splitlines() if line.startswith(f"| `{key}` |")),
                       None)
            assert row is not None, f"{section}.{key} is not on the page"
            assert scenario_ref._cell(rules[key].allowed) in row
            if key in values.get(section, {}):
                assert scenario_ref._shown(values[section][key]) in row
    assert "## `[gains.<controller>]`" in page and "## `[paper]`" in page


def _options(parser: argparse.ArgumentParser) -> list[str]:
    return [f for a in parser._actions for f in a.option_strings if f not in ("-h", "--help")]


def test_the_cli_page_lists_every_command_and_option():
    page = cli_ref.render()
    parser = cli.build_parser()
    for name, sub in cli_ref._subcommands(parser).items():
        section = page.split(f"## `{cli.PROG} {name}`", 1)[1].split("\n## ", 1)[0]
        for option in _options(sub):
            assert f"| `{option}`" in section, f"{name} {option}"
    assert set(cli_ref._subcommands(parser)) == set(cli.COMMANDS)


def test_a_default_computed_from_the_core_count_is_not_stated_as_a_number():
    page = cli_ref.render()
    sweep = page.split(f"## `{cli.PROG} sweep`", 1)[1].split("\n## ", 1)[0]
    assert "| `--threads` | `THREADS` | one per core |" in sweep
    calibrate = page.split(f"## `{cli.PROG} calibrate`", 1)[1]
    assert "| `--threads` | `THREADS` | `2` |" in calibrate   # a fixed default stays


def test_the_generated_functions_page_agrees_with_manifest_and_headers():
    folder = ROOT / "generated"
    manifest = json.loads((folder / "manifest.json").read_text())
    page = generated_ref.render(folder)
    for info in manifest["models"].values():
        docs = generated_ref.header_docs((folder / f"{info['prefix']}.h").read_text())
        for full in info["functions"]:
            assert f"### `{full}`" in page
            sig = info["signatures"][full.removeprefix(info["prefix"] + "_")]
            documented = [(kind, name) for kind, _, name, _, _ in docs[full]]
            assert documented == [("arg", a) for a, _, _ in sig["args"]] + \
                [("res", o) for o, _, _ in sig["outs"]], full


def test_the_schema_collapses_maps_and_merges_types():
    doc = {"cases": {"1": {"ESMC": {"fell_at": None, "null_reasons": {"fell_at": "upright"}},
                           "SMC": {"fell_at": 6.9, "null_reasons": {}}, "comparison": {}},
                     "2": {"ESMC": {"fell_at": 1.0, "null_reasons": {}}}},
           "claims": {"1.smc_stable": {"paper": False}, "2.max_delta_difference": {"paper": 0.01}}}
    root = json_schema.schema(doc)
    case = root.children["cases"].children["<case>"]
    run = case.children["<controller>"]
    assert set(case.children) == {"<controller>", "comparison"}
    assert run.children["fell_at"].kinds == {"null", "number"}
    assert set(run.children["null_reasons"].children) == {"<metric>"}
    assert root.children["claims"].children["<claim>"].children["paper"].kinds == \
        {"boolean", "number"}


def test_first_sentence_keeps_abbreviations_and_ellipses():
    assert tree_ref.first_sentence("One, e.g. two. Three.") == "One, e.g. two."
    assert tree_ref.first_sentence("A, B, ... and C. D.") == "A, B, ... and C."
    assert tree_ref.first_sentence("No period\n\nSecond paragraph.") == "No period"
    assert tree_ref.first_sentence(None) == ""


@pytest.mark.parametrize("lister", [tree_ref.modules, tree_ref.tests])
def test_the_lists_name_every_file(lister):
    page = lister()
    folders = ["tests"] if lister is tree_ref.tests else \
        [f for _, f in tree_ref.ROOMS]
    for folder in folders:
        for path in (ROOT / folder).rglob("test_*.py" if folder == "tests" else "*.py"):
            if folder == "tests" and path.parent != ROOT / "tests":
                continue
            name = path.name if folder == "tests" else \
                path.relative_to(ROOT / folder).as_posix()
            assert f"| `{name}` |" in page, name
