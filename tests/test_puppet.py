"""The puppet problem's pieces: the dancer's normalisation, the starts, and the reach report."""

import doctest
import os

import numpy as np
import pytest

import workbench.puppet.problem as puppet
from workbench.errors import InputError
from workbench.marionette.body_plan import ROOT
from workbench.mocap.builtin import builtin_dancer
from workbench.mocap.dancer_reference import load_clip
from workbench.mocap.marker_trajectory import MarkerTrajectory
from workbench.puppet.problem import (
    REACH_TOLERANCE,
    build_puppet_problem,
    dancer_stature,
    figure_height,
    sinusoid_inputs,
    tracking_error,
)

#: the study's --quick window: 1.5 s on 31 knots; the issue's breakdance case starts it at 3 s.
QUICK_SECONDS, QUICK_KNOTS, OFFSET = 1.5, 31, 3.0


def rotated_in(clip: MarkerTrajectory, start: float, stop: float, angle_deg: float) -> MarkerTrajectory:
    """``clip`` with its frames in ``[start, stop]`` s (clip time) turned by ``angle_deg`` in the plane about
    each frame's pelvis: 180 stands her on her head, 90 lays her down.  A rigid motion of each frame, so
    every distance between her points is kept (up to round-off of the rotation about the pelvis)."""
    a = np.deg2rad(angle_deg)
    rotation = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    points = clip.points.copy()
    t = clip.times - clip.times[0]
    inside = (t >= start - 1e-9) & (t <= stop + 1e-9)
    pelvis = points[inside, ROOT][:, None, :]
    points[inside] = (points[inside] - pelvis) @ rotation.T + pelvis
    return MarkerTrajectory(clip.times, points, clip.source, clip.acknowledgement)


def quick_window(clip: MarkerTrajectory) -> np.ndarray:
    """The dancer's points (31, 10, 2) [m] in the quick window from 3 s, before any normalisation."""
    return clip.resample(clip.times[0] + OFFSET + np.linspace(0.0, QUICK_SECONDS, QUICK_KNOTS)).points


def test_docstring_examples_hold():
    assert doctest.testmod(puppet).failed == 0


def test_tracking_error_weights_time_not_knots():
    """A graded mesh's many knots at the start count for their duration: 0.3 m off on [0, 0.1] s only."""
    tau = np.concatenate([np.linspace(0.0, 0.1, 41), np.linspace(0.1, 1.0, 10)[1:]])
    target = np.zeros((tau.size, 10, 2))
    points = target.copy()
    points[tau <= 0.1, :, 0] = 0.3  # and 0 from the next knot, 0.2 s, on
    # Trapezoid in time: 0.1 s at 0.09 m^2, then the interval [0.1, 0.2] s at (0.09 + 0) / 2; per knot it
    # would be 41 of 50 knots at 0.09 m^2 (0.27 m RMS instead of 0.116 m).
    assert tracking_error(points, target, tau, 1.0)["rms"] == pytest.approx(np.sqrt(0.009 + 0.0045), rel=1e-12)


def test_tracking_error_is_zero_on_the_target_and_flags_an_unreachable_one():
    tau = np.linspace(0.0, 1.0, 5)
    target = np.random.default_rng(0).standard_normal((5, 10, 2))
    same = tracking_error(target, target, tau, height=1.0)
    assert same["rms"] == 0.0 and same["max"] == 0.0 and same["reachable"]
    # Every point 0.2 m off along x, one point 0.5 m at the interior knot 3, whose trapezoid weight is 1/4 of
    # the span: rms^2 = 3/4 0.04 + 1/4 (9 * 0.04 + 0.25) / 10.
    points = target.copy()
    points[..., 0] += 0.2
    points[3, 6, 0] += 0.3
    error = tracking_error(points, target, tau, height=0.5)
    assert error["rms"] == pytest.approx(np.sqrt(0.75 * 0.04 + 0.25 * (9 * 0.04 + 0.25) / 10), rel=1e-12)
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


@pytest.mark.parametrize("angle_deg", [180.0, 90.0, -90.0])
def test_the_dancer_upside_down_or_lying_keeps_her_upright_scale(angle_deg):
    upright = builtin_dancer()
    turned = rotated_in(upright, OFFSET, OFFSET + QUICK_SECONDS, angle_deg)
    if angle_deg == 180.0:
        # The case: her head below her feet in the window, so the old measure (median head height
        # above the feet) was negative and the old scale flipped her.
        assert figure_height(quick_window(turned)) < 0
    reference = build_puppet_problem(upright, QUICK_SECONDS, QUICK_KNOTS, start_offset=OFFSET)
    setup = build_puppet_problem(turned, QUICK_SECONDS, QUICK_KNOTS, start_offset=OFFSET)
    # Rotations keep every rod's length; what differs is the round-off of turning about the pelvis
    # (~1e-16 m on metre-sized rods), so 1e-12 relative leaves four orders to spare.
    assert setup.scale > 0 and np.isfinite(setup.scale)
    assert setup.scale == pytest.approx(reference.scale, rel=1e-12)
    # Not enlarged: her rods come out as long as the upright dancer's, pelvis to head for one.
    trunk = np.linalg.norm(setup.dancer_points[:, 0] - setup.dancer_points[:, ROOT], axis=1)
    upright_trunk = np.linalg.norm(reference.dancer_points[:, 0] - reference.dancer_points[:, ROOT], axis=1)
    np.testing.assert_allclose(trunk, upright_trunk, rtol=1e-9)


def test_the_scale_is_a_property_of_the_clip_not_of_the_window():
    dancer = builtin_dancer()
    scales = [
        build_puppet_problem(dancer, QUICK_SECONDS, QUICK_KNOTS, start_offset=offset).scale
        for offset in (0.0, 1.0, OFFSET, 6.0)
    ]
    assert scales == [scales[0]] * len(scales)  # the same clip, the same size: exactly


def test_the_built_in_dancers_scale_stays_the_ratio_of_standing_heights():
    # The default study's dancer is upright throughout, so the old measure (her median head height above
    # her feet, 1.633 m) was right for her; the rods give 1.643 m, longer by the thigh rod's slant
    # w^2 / (2 t) = 0.5 % (dancer_stature's docstring) plus < 0.1 % of knee dips.  1 % bounds both.
    dancer = builtin_dancer()
    setup = build_puppet_problem(dancer, 6.0, 201)
    puppet_points = np.asarray(setup.system.points(setup.x0[:11])).reshape(1, 10, 2)
    old_scale = figure_height(puppet_points) / figure_height(dancer.points)
    assert setup.scale == pytest.approx(old_scale, rel=0.01)
    assert setup.scale == pytest.approx(figure_height(puppet_points) / dancer_stature(dancer.points), rel=1e-12)


def test_a_dancer_with_no_size_is_refused_in_one_line_naming_the_clip_and_window():
    dancer = builtin_dancer()
    collapsed = np.repeat(dancer.points[:, ROOT : ROOT + 1], 10, axis=1)  # every point on the pelvis
    clip = MarkerTrajectory(dancer.times, collapsed, "collapsed.bvh")
    with pytest.raises(InputError) as error:
        build_puppet_problem(clip, QUICK_SECONDS, QUICK_KNOTS, start_offset=OFFSET)
    message = str(error.value)
    assert "\n" not in message
    assert "collapsed.bvh" in message and "window [3.000, 4.500] s" in message and "0 m" in message


def test_a_shared_clip_head_down_in_the_quick_window_keeps_its_upright_scale(shared_mocap_dir):
    # No breakdance clip is shared; this stands the CMU 94_05 dancer on her head for exactly the window the
    # issue's breakdance run used (--offset 3 --quick).
    upright = load_clip(shared_mocap_dir / "cmu_94_05_indian_dance_30fps.bvh")
    turned = rotated_in(upright, OFFSET, OFFSET + QUICK_SECONDS, 180.0)
    assert figure_height(quick_window(turned)) < 0  # where the old scale came out negative
    reference = build_puppet_problem(upright, QUICK_SECONDS, QUICK_KNOTS, start_offset=0.0)
    setup = build_puppet_problem(turned, QUICK_SECONDS, QUICK_KNOTS, start_offset=OFFSET)
    # Same rod lengths in every frame up to round-off (see the built-in case): 1e-12 relative.
    assert setup.scale > 0 and setup.scale == pytest.approx(reference.scale, rel=1e-12)
    # Her rods (1.30 m head-pelvis-knee-foot) against the puppet's 0.48 m height: 0.37, where the
    # old per-window measure gave 0.39-0.44 upright (her knees are bent) and a negative one here.
    assert 0.3 < setup.scale < 0.45


def test_an_amc_setup_names_the_asf_it_was_read_with(shared_mocap_dir):
    asf = shared_mocap_dir / "cmu_05.asf"
    amc = load_clip(shared_mocap_dir / "cmu_05_02.amc", asf=asf)
    setup = build_puppet_problem(amc, QUICK_SECONDS, QUICK_KNOTS)
    assert setup.asf == str(asf.absolute()) and os.path.isabs(setup.asf)
    assert setup.source == str(shared_mocap_dir / "cmu_05_02.amc")
    bvh = load_clip(shared_mocap_dir / "cmu_94_05_indian_dance_30fps.bvh")
    assert bvh.asf is None and build_puppet_problem(bvh, QUICK_SECONDS, QUICK_KNOTS).asf is None
    assert build_puppet_problem(builtin_dancer(), QUICK_SECONDS, QUICK_KNOTS).asf is None
