"""Shared fixtures: the (cached) derivation results, computed once per session."""

import pytest


@pytest.fixture(scope="session")
def diff_results():
    from derivation import check

    return {r.name: r for r in check.compare()}
