"""The puppet problem's pieces: the dancer's normalisation, the starts, and the reach report."""

import doctest

import numpy as np
import pytest

import workbench.puppet as puppet
from workbench.builtin_dancer import builtin_dancer
from workbench.errors import InputError
from workbench.puppet import (REACH_TOLERANCE, build_puppet_problem, figure_height, sinusoid_inputs,
                              tracking_error)


def test_docstring_examples_hold():
    assert doctest.testmod(puppet).failed == 0


def test_tracking_error_is_zero_on_the_target_and_flags_an_unreachable_one():
    tau = np.linspace(0.0, 1.0, 5)
    target = np.random.default_rng(0).standard_normal((5, 10, 2))
    same = tracking_error(target, target, tau, height=1.0)
    assert same["rms"] == 0.0 and same["max"] == 0.0 and same["reachable"]
    # Every point 0.2 m off along x, one point 0.5 m: rms = sqrt((49 * 0.04 + 0.25) / 50).
    points = target.copy()
    points[..., 0] += 0.2
    points[3, 6, 0] += 0.3
    error = tracking_error(points, target, tau, height=0.5)
    assert error["rms"] == pytest.approx(np.sqrt((49 * 0.04 + 0.25) / 50), rel=1e-12)
    assert error["max"] == pytest.approx(0.5, rel=1e-12)
    assert (error["worst_point"], error["worst_time"]) == ("left_knee", 0.75)
    assert error["relative_rms"] == pytest.approx(error["rms"] / 0.5)
    assert error["relative_rms"] > REACH_TOLERANCE and not error["reachable"]
    # Measured against a taller puppet the same miss is within reach.
    assert tracking_error(points, target, tau, height=10.0)["reachable"]


def test_the_dancer_is_brought_to_the_puppets_height():
    setup = build_puppet_problem(builtin_dancer(), 1.0, 11)
    puppet_points = np.asarray(setup.system.points(setup.x0[:11])).reshape(1, 10, 2)
    assert figure_height(setup.dancer_points) == pytest.approx(figure_height(puppet_points), rel=0.05)


def test_sinusoid_starts_are_seeded_and_start_the_handles_where_they_hang():
    tau = np.linspace(0.0, 2.0, 201)
    a = sinusoid_inputs(tau, np.random.default_rng(3))
    b = sinusoid_inputs(tau, np.random.default_rng(3))
    np.testing.assert_array_equal(a, b)
    assert a.shape == (201, 8)
    # The velocities of a sin(2 pi f tau + phi) - a sin(phi): bounded by a 2 pi f <= 0.06 * 2 pi * 0.8.
    assert np.max(np.abs(a)) <= 0.06 * 2 * np.pi * 0.8 + 1e-12


def test_a_clip_shorter_than_the_span_is_refused():
    with pytest.raises(InputError, match="shorter than the 20"):
        build_puppet_problem(builtin_dancer(), 20.0, 101)
