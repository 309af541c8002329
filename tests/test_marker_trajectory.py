"""MarkerTrajectory: shapes, point-major flattening, exact linear resampling, refused knots."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import DimensionError, InputError
from workbench.mocap.marker_trajectory import MarkerTrajectory


def _linear(n=11):
    """points = a + b t: linear interpolation reproduces it exactly (up to round-off, 1e-12)."""
    rng = np.random.default_rng(5)
    a, b = rng.normal(size=(10, 2)), rng.normal(size=(10, 2))
    times = np.linspace(0.0, 2.0, n)
    return MarkerTrajectory(times, a + b * times[:, None, None], "test"), a, b


def test_as_reference_is_point_major():
    trajectory, _, _ = _linear()
    times, values = trajectory.as_reference()
    assert values.shape == (11, 20)
    for i in range(10):
        np.testing.assert_array_equal(values[:, 2 * i], trajectory.points[:, i, 0])
        np.testing.assert_array_equal(values[:, 2 * i + 1], trajectory.points[:, i, 1])
    np.testing.assert_array_equal(times, trajectory.times)


def test_resample_of_a_linear_motion_is_exact():
    trajectory, a, b = _linear()
    knots = np.array([0.0, 0.05, 0.7, 1.333, 2.0])
    resampled = trajectory.resample(knots)
    np.testing.assert_allclose(resampled.points, a + b * knots[:, None, None], atol=1e-12)
    assert resampled.source == "test"


def test_knots_outside_the_reference_or_unordered_are_refused():
    trajectory, _, _ = _linear()
    with pytest.raises(InputError, match="outside"):
        trajectory.resample(np.array([0.0, 2.5]))
    with pytest.raises(InputError, match="increase"):
        trajectory.resample(np.array([1.0, 0.5]))


def test_bad_shapes_and_times_are_refused():
    with pytest.raises(DimensionError, match="points"):
        MarkerTrajectory(np.arange(3.0), np.zeros((3, 9, 2)), "x")
    with pytest.raises(InputError, match="strictly"):
        MarkerTrajectory(np.array([0.0, 0.0, 1.0]), np.zeros((3, 10, 2)), "x")


def test_nan_fraction_counts_frames_with_any_missing_marker():
    points = np.zeros((4, 10, 2))
    points[1, 3, 0] = np.nan
    points[2, 0, 1] = np.inf
    assert MarkerTrajectory(np.arange(4.0), points, "x").nan_fraction == 0.5
