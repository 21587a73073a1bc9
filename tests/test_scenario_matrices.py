"""The [ekf] matrices' definiteness, at the edges the other tests do not reach: an all-zero
matrix (its largest entry, the scale of the eigenvalue check, is 0) and the smallest
eigenvalue a refusal quotes for a matrix whose entries are not of order 1."""

import numpy as np
import pytest

from sbr_codegen.runtime.scenario import ScenarioError, load_case


@pytest.mark.parametrize("key,n", [("P0", 8), ("R", 6)])
def test_a_zero_covariance_is_not_positive_definite(key, n):
    with pytest.raises(ScenarioError) as err:
        load_case(1).with_changes(**{key: np.zeros((n, n))})
    assert str(err.value).startswith(
        f"case1.toml: ekf.{key} = <a matrix with smallest eigenvalue 0> is not allowed")


def test_a_zero_process_noise_is_positive_semidefinite():
    np.testing.assert_array_equal(load_case(1).with_changes(Q=np.zeros((8, 8))).ekf.Q,
                                  np.zeros((8, 8)))


@pytest.mark.parametrize("scale", [1e-9, 4.0, 1e6])
def test_the_refusal_quotes_the_smallest_eigenvalue_itself(scale):
    """diag(-scale / 2, scale, ..., scale): the smallest eigenvalue is -scale / 2, whatever
    the scale the check normalises by (the largest entry, scale)."""
    R = np.diag([-scale / 2] + [scale] * 5)
    with pytest.raises(ScenarioError) as err:
        load_case(1).with_changes(R=R)
    assert f"<a matrix with smallest eigenvalue {-scale / 2:.3g}>" in str(err.value)
