"""Shared fixtures: the (cached) derivation results, computed once per session; the
golden-file option."""

import pytest


def pytest_addoption(parser):
    parser.addoption("--update-goldens", action="store_true",
                     help="rewrite tests/golden/ from this run's rendered outputs")


@pytest.fixture(scope="session")
def update_goldens(request) -> bool:
    return request.config.getoption("--update-goldens")


@pytest.fixture(scope="session")
def diff_results():
    from sbr_codegen.derivation import check

    return {r.name: r for r in check.compare()}
