"""Coronal projection: hand-computed headings and offsets; left is left and up is up on the real clips."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import InputError
from workbench.mocap.coronal import CoronalProjection, moving_average, pelvis_heading
from workbench.mocap.dancer_reference import load_clip


def _hips(psi):
    """Hips 0.1 m either side of the origin for a dancer facing heading psi (their left = (-sin, cos))."""
    left = np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], axis=1)
    return 0.1 * left, -0.1 * left


def test_heading_from_hips_is_the_facing_direction():
    psi = np.array([0.0, 0.5, 1.0, 3.0, 3.5])  # crosses pi: unwrapped, not folded back
    left, right = _hips(psi)
    np.testing.assert_allclose(pelvis_heading(left, right), psi, atol=1e-12)


@pytest.mark.parametrize("psi", [0.0, np.pi / 2, -2.0])
def test_a_point_on_the_dancers_left_projects_to_positive_x(psi):
    """A point 0.3 m along the dancer's left and 1.2 m up maps to (x, z) = (0.3, 1.2), any heading; 1e-12."""
    n = 5
    heading = np.full(n, psi)
    left_hip, right_hip = _hips(heading)
    point = 0.3 * (left_hip / 0.1) + np.array([0.0, 0.0, 1.2])
    pelvis = np.zeros((n, 3))
    for projection in (CoronalProjection("follow"), CoronalProjection("fixed"), CoronalProjection("fixed", psi)):
        planar = projection.project(point[:, None, :], left_hip, right_hip, pelvis, 30.0)
        np.testing.assert_allclose(planar[:, 0], np.tile([0.3, 1.2], (n, 1)), atol=1e-12)


def test_travel_removal_pins_a_travelling_pelvis_and_keeps_it_otherwise():
    n = 31
    left_hip, right_hip = _hips(np.zeros(n))
    pelvis = np.stack([np.zeros(n), np.linspace(0.0, 3.0, n), np.full(n, 0.9)], axis=1)  # walks to its left
    points = pelvis[:, None, :]
    pinned = CoronalProjection(travel_window_s=0.0).project(points, left_hip + pelvis, right_hip + pelvis, pelvis, 10.0)
    np.testing.assert_allclose(pinned[:, 0, 0], 0.0, atol=1e-12)
    kept = CoronalProjection(remove_travel=False).project(points, left_hip + pelvis, right_hip + pelvis, pelvis, 10.0)
    np.testing.assert_allclose(kept[:, 0, 0], np.linspace(0.0, 3.0, n), atol=1e-12)


def test_moving_average_keeps_a_line_away_from_the_ends():
    line = np.arange(20.0)
    np.testing.assert_allclose(moving_average(line, 5)[2:-2], line[2:-2], atol=1e-12)


def test_bad_settings_are_refused():
    with pytest.raises(InputError, match="heading"):
        CoronalProjection("sideways")
    with pytest.raises(InputError, match="travel_window_s"):
        CoronalProjection(travel_window_s=-1.0)


@pytest.mark.parametrize("clip", ["bvh", "amc"])
def test_real_clips_project_upright_with_left_on_the_audiences_right(shared_mocap_dir, clip):
    """The dancer's left hand/elbow/knee lie at larger x than the right ones in most frames; head above pelvis above feet.

    Not the feet: the modern dance (05_02) stands with crossed feet in ~60 % of its frames (its knees are
    uncrossed in all of them, so the crossing is the dance, not a swapped chain).
    """
    if clip == "bvh":
        trajectory = load_clip(shared_mocap_dir / "cmu_94_05_indian_dance_30fps.bvh")
    else:
        trajectory = load_clip(shared_mocap_dir / "cmu_05_02.amc", asf=shared_mocap_dir / "cmu_05.asf")
    p = trajectory.points
    for left, right in ((1, 3), (2, 4), (6, 7)):
        assert np.mean(p[:, left, 0] > p[:, right, 0]) > 0.95
    assert np.all(p[:, 0, 1] > p[:, 5, 1])
    assert np.mean(p[:, 5, 1] > np.maximum(p[:, 8, 1], p[:, 9, 1])) > 0.99
    assert "mocap.cs.cmu.edu" in trajectory.acknowledgement
