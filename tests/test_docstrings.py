"""Every public function, method and class of the API reference's modules has a numpydoc
docstring whose Parameters name exactly the signature's parameters and that has a Returns
section when it returns a value: the reference pages (docs/reference/api) are generated
from these docstrings, so a missing or stale one is a hole in the site."""

import ast
import dataclasses
import importlib
import inspect
import sys
import textwrap
import warnings
from pathlib import Path

import pytest
from numpydoc.docscrape import NumpyDocString

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
from sbr_docs import api_ref  # noqa: E402  (the site's list of API modules)


def _public(module):
    """(qualified name, object) of every public function, class, method and property
    defined in ``module`` (imported names are documented where they are defined)."""
    out = []
    for name, obj in vars(module).items():
        plain = inspect.unwrap(obj) if callable(obj) else obj
        if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(plain):
            out.append((f"{module.__name__}.{name}", obj))
        elif inspect.isclass(obj):
            out.append((f"{module.__name__}.{name}", obj))
            for attr, member in vars(obj).items():
                if not attr.startswith("_") and (inspect.isfunction(member)
                                                  or isinstance(member, property)):
                    out.append((f"{module.__name__}.{name}.{attr}", member))
    return out


OBJECTS = [item for m in api_ref.modules() for item in _public(importlib.import_module(m))]


def _parsed(obj) -> NumpyDocString:
    doc = inspect.getdoc(obj)
    assert doc and doc.strip(), "no docstring"
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an unknown or malformed section is an error
        return NumpyDocString(doc)


def _documented(doc: NumpyDocString) -> list[str]:
    """Parameter names of the Parameters section ("a, b : type" names two)."""
    return [n.strip().lstrip("*") for p in doc["Parameters"] for n in p.name.split(",")]


def _signature(obj, skip_self: bool) -> list[str]:
    names = list(inspect.signature(obj).parameters)
    return names[1:] if skip_self and names and names[0] in ("self", "cls") else names


def _returns_a_value(func) -> bool:
    """Whether the function's own body (not nested functions) returns something."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(inspect.unwrap(func))))
    body = tree.body[0]
    stack = list(body.body)
    while stack:
        node = stack.pop()
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda | ast.ClassDef):
            continue
        if isinstance(node, ast.Return) and node.value is not None and not (
                isinstance(node.value, ast.Constant) and node.value.value is None):
            return True
        stack.extend(ast.iter_child_nodes(node))
    return False


def _documented_by_rules(cls) -> bool:
    """A scenario section: its fields carry their rules, and the scenario reference page
    is generated from them (documenting them here would type them twice)."""
    return dataclasses.is_dataclass(cls) and all(
        "rule" in f.metadata for f in dataclasses.fields(cls))


def test_the_api_has_public_names():
    assert len(OBJECTS) > 80  # the modules' public functions and classes were found
    names = {n for n, _ in OBJECTS}
    assert {"sbr_codegen.runtime.sim.simulate", "sbr_codegen.runtime.scenario.Scenario",
            "sbr_codegen.runtime.scenario.Scenario.with_changes"} <= names


@pytest.mark.parametrize("qualname, obj", OBJECTS, ids=[n for n, _ in OBJECTS])
def test_numpydoc_parameters_and_returns(qualname, obj):
    if isinstance(obj, property):
        assert (obj.__doc__ or "").strip(), f"{qualname}: no docstring"
        return
    doc = _parsed(obj)
    if inspect.isclass(obj):
        if issubclass(obj, BaseException) or _documented_by_rules(obj) or \
                "_fields_" in vars(obj):  # exceptions; sections; ctypes mirrors of C structs
            return
        params = _signature(obj, skip_self=False)
    else:
        params = _signature(obj, skip_self="." in qualname.removeprefix(obj.__module__ + "."))
    documented = _documented(doc)
    assert sorted(documented) == sorted(params), \
        f"{qualname}: Parameters names {documented}, the signature {params}"
    if not inspect.isclass(obj) and _returns_a_value(obj):
        assert doc["Returns"] or doc["Yields"], f"{qualname}: returns a value but has no Returns"


def test_the_check_sees_a_missing_parameter_and_a_missing_returns():
    def bad(a, b):
        """Do something.

        Parameters
        ----------
        a : int
            One.
        """
        return a + b

    assert _documented(_parsed(bad)) == ["a"] != _signature(bad, skip_self=False)
    assert _returns_a_value(bad) and not _parsed(bad)["Returns"]
