"""`make mutate` stays runnable as the code changes: every module and test it names exists,
every hand-written mutant still applies (its text occurs exactly once) and every entry of
the equivalent-mutant list is well formed. (Running the mutants is `make mutate`.)"""

import re
from pathlib import Path

import pytest

from tests.mutation import equivalent, hand, plan

ROOT = Path(__file__).resolve().parents[1]
CORE = sorted({*ROOT.glob("derivation/*.py"), *ROOT.glob("sbr_codegen/codegen/*.py"),
               *ROOT.glob("sbr_codegen/studies/**/*.py"),
               *ROOT.glob("sbr_codegen/runtime/scenario/*.py"),
               *(ROOT / "sbr_codegen/runtime" / f"{m}.py"
                 for m in ("sim", "metrics", "signals", "compiled"))})


def _test_exists(spec: str) -> bool:
    path, _, name = spec.partition("::")
    file = ROOT / path
    return file.is_file() and (not name or re.search(rf"^def {name}\(", file.read_text(),
                                                     re.M) is not None)


def test_every_core_module_is_mutated_or_left_out_with_a_reason():
    named = set(plan.MODULES) | set(plan.LEFT_OUT)
    missing = [str(p.relative_to(ROOT)) for p in CORE
               if (p.name != "__init__.py" or p.parent.name == "scenario")
               and str(p.relative_to(ROOT)) not in named]
    assert not missing
    assert not set(plan.MODULES) & set(plan.LEFT_OUT)
    assert all(plan.LEFT_OUT.values())


@pytest.mark.parametrize("module", sorted(plan.MODULES))
def test_module_and_its_tests_exist(module):
    assert (ROOT / module).is_file()
    assert plan.MODULES[module] and all(_test_exists(t) for t in plan.MODULES[module])


@pytest.mark.parametrize("m", hand.MUTANTS, ids=[m.id for m in hand.MUTANTS])
def test_hand_mutant_still_applies(m):
    assert (ROOT / m.path).read_text().count(m.old) == 1, f"{m.id}: update its text"
    assert m.old != m.new and m.tests and all(_test_exists(t) for t in m.tests)


def test_hand_mutant_ids_are_unique():
    assert len({m.id for m in hand.MUTANTS}) == len(hand.MUTANTS)


def test_equivalent_list_is_well_formed():
    entries = equivalent.load()
    assert all(e.module in plan.MODULES and e.reason for e in entries)
    assert len(set(entries)) == len(entries)


def test_equivalent_list_rejects_a_malformed_entry(tmp_path):
    bad = tmp_path / "e.md"
    bad.write_text("## sbr_codegen/runtime/metrics.py\n\n- `f`: `a` -> `b` because\n")
    with pytest.raises(ValueError, match="e.md:3"):
        equivalent.load(bad)
    good = tmp_path / "g.md"
    good.write_text("## sbr_codegen/runtime/metrics.py\n\n- `f`: `a` → `b` — why\n")
    (e,) = equivalent.load(good)
    assert equivalent.explain([e], e.module, "f", "x = a + 1", "x = b + 1") == "why"
    assert equivalent.explain([e], e.module, "g", "x = a + 1", "x = b + 1") is None
    # another mutant of the same line is not covered
    assert equivalent.explain([e], e.module, "f", "x = a + 1", "x = a - 1") is None
    assert equivalent.changed("f(y, dtype=float)", "f(y, )") == ("dtype=float", "")


def test_sampled_score_interval_and_draw():
    """--sample: the Wilson interval of 9 killed of 10 is the textbook 0.596-0.982; a draw is
    a fixed subset for a module, another for another module."""
    from tests.mutation.__main__ import wilson
    from tests.mutation.mutmut_run import sample_of
    lo, hi = wilson(9, 10)
    assert (round(lo, 3), round(hi, 3)) == (0.596, 0.982)
    assert wilson(0, 0) == (0.0, 1.0)
    names = [f"m.x_f__mutmut_{i}" for i in range(200)]
    draw = sample_of(names, 60, "derivation/check.py")
    assert len(set(draw)) == 60 and set(draw) <= set(names) and draw == sorted(draw)
    assert draw == sample_of(list(reversed(names)), 60, "derivation/check.py")
    assert draw != sample_of(names, 60, "derivation/observability.py")


def test_a_derivation_module_is_mutated_where_the_tests_import_it(tmp_path):
    """The tests import the derivation as sbr_codegen.derivation: a copy mutates it there,
    in a real folder (mutmut's own copy drops the link, and the editable install would then
    import the checkout's unmutated derivation/), and names its mutants by that package."""
    from tests.mutation.mutmut_run import mutant_names, mutated_path, prepare
    work = prepare(ROOT, tmp_path / "w", "derivation/smc.py", ["tests/test_derivation.py"])
    folder = work / "sbr_codegen" / "derivation"
    assert folder.is_dir() and not folder.is_symlink()
    assert (folder / "smc.py").read_text() == (ROOT / "derivation" / "smc.py").read_text()
    assert mutated_path("derivation/smc.py") == "sbr_codegen/derivation/smc.py"
    assert mutated_path("sbr_codegen/runtime/sim.py") == "sbr_codegen/runtime/sim.py"
    config = (work / "pyproject.toml").read_text()
    assert 'only_mutate = ["sbr_codegen/derivation/smc.py"]' in config
    names = mutant_names(work, "derivation/smc.py")
    assert names and all(n.startswith("sbr_codegen.derivation.smc.") for n in names)


def test_a_package_init_is_named_by_its_package(tmp_path):
    """mutmut names the mutants of a package's __init__.py by the package
    (``pkg.x_load__mutmut_1``, no ``.__init__``): --sample and --mutants pass those names,
    which it refuses otherwise ("nothing matches")."""
    from tests.mutation.mutmut_run import mutant_names, prepare
    module = "sbr_codegen/runtime/scenario/__init__.py"
    work = prepare(ROOT, tmp_path / "w", module, ["tests/test_scenarios.py"])
    names = mutant_names(work, module)
    assert names and all(n.startswith("sbr_codegen.runtime.scenario.x") for n in names)
