import numpy as np
import pytest

from gazeiga.values import is_number, is_unit, is_whole


@pytest.mark.parametrize("value, minimum, expected", [
    (0, None, True), (3, 1, True), (np.int64(3), 1, True), (0, 1, False), (-1, 0, False),
    (True, None, False), (False, 0, False), (np.True_, None, False), (2.0, None, False), ("2", None, False),
])
def test_a_whole_number_is_an_integer_and_never_a_bool(value, minimum, expected):
    assert is_whole(value, minimum) is expected


@pytest.mark.parametrize("value, expected", [
    (0, True), (2.5, True), (np.float32(1.5), True), (-1e300, True), (10**400, False), (float("nan"), False),
    (float("inf"), False), (True, False), (None, False), ("1", False),
])
def test_a_number_is_finite_and_never_a_bool(value, expected):
    assert is_number(value) is expected


@pytest.mark.parametrize("value, expected", [(0, True), (1.0, True), (0.5, True), (1.0001, False), (-0.0001, False),
                                             (True, False)])
def test_a_unit_number_is_in_zero_one(value, expected):
    assert is_unit(value) is expected
