"""The golden-file comparison itself: text must be equal, numbers equal to their last
printed digit."""

import pytest

from tests.golden import same_to_printed_digits


@pytest.mark.parametrize("old,new,same", [
    ("fell at 6.92 s", "fell at 6.92 s", True),
    ("fell at 6.92 s", "fell at 6.93 s", True),     # one unit in the last printed digit
    ("fell at 6.92 s", "fell at 6.94 s", False),    # two
    ("err 1.5e-07 rad", "err 1.6e-07 rad", True),
    ("err 1.5e-07 rad", "err 1.7e-07 rad", False),
    ("err 1.5e-07 rad", "err 1.5e-06 rad", False),  # another exponent
    ("case 1: upright", "case 1: fell", False),     # text
    ("12 of 24", "12 of 24 rows", False),
    ("| 3 | 4 |", "| 3 | 4 | 5 |", False),
])
def test_same_to_printed_digits(old, new, same):
    assert same_to_printed_digits(old, new) is same
