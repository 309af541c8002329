"""Reference signals: interpolation and every bad input named."""

import numpy as np
import pytest

from workbench.errors import DimensionError, InputError
from workbench.optim.reference import Reference


def test_linear_interpolation_between_samples():
    r = Reference(np.array([1.0, 2.0, 4.0]), np.array([[0.0, 1.0], [1.0, 1.0], [3.0, -1.0]]))
    assert r.duration == 3.0  # shifted to start at 0
    np.testing.assert_allclose(r(np.array([0.5, 2.0])), [[0.5, 1.0], [2.0, 0.0]])


@pytest.mark.parametrize(
    "times, values, message",
    [
        ([0.0, 1.0, np.nan], [0.0, 1.0, 2.0], "times has a non-finite"),
        ([0.0, 1.0, 2.0], [0.0, np.inf, 2.0], "values has a non-finite"),
        ([0.0, 1.0, 1.0], [0.0, 1.0, 2.0], "strictly increasing"),
        ([0.0, 2.0, 1.0], [0.0, 1.0, 2.0], "strictly increasing"),
    ],
)
def test_bad_samples_are_refused_with_the_field_named(times, values, message):
    with pytest.raises(InputError, match=message):
        Reference(np.array(times), np.array(values))


def test_mismatched_lengths_are_a_dimension_error():
    with pytest.raises(DimensionError):
        Reference(np.array([0.0, 1.0, 2.0]), np.zeros((2, 1)))
