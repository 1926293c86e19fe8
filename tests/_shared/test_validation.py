"""Checks at the library boundary (_shared/validation.py)."""

import numpy as np
import pytest

from photolattice import InputError
from photolattice._shared.validation import whole_number


@pytest.mark.parametrize("value", [0, 3, np.int64(7), np.int32(2)])
def test_whole_numbers_pass_as_ints(value):
    out = whole_number(value, "n")
    assert out == value and type(out) is int


@pytest.mark.parametrize("value, least", [(-1, 0), (0, 1), (True, 0), (2.0, 0), ("3", 0), (None, 0)])
def test_other_values_are_refused_with_the_name_and_the_bound(value, least):
    with pytest.raises(InputError, match=rf"count: must be a whole number >= {least}, got"):
        whole_number(value, "count", least=least)
