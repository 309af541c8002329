"""The built-in dancer: deterministic, human-sized, rigid bones, and the phrase it promises."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import InputError
from workbench.mocap.builtin import BuiltinDancer, builtin_dancer, builtin_dancer_motion


def test_deterministic():
    one, two = builtin_dancer(), builtin_dancer()
    np.testing.assert_array_equal(one.points, two.points)
    np.testing.assert_array_equal(one.times, two.times)


def test_shape_duration_and_rate():
    trajectory = builtin_dancer()
    assert trajectory.points.shape == (481, 10, 2)  # 8 s at 60 Hz, both ends
    assert trajectory.duration == pytest.approx(8.0)
    assert trajectory.acknowledgement is None and trajectory.nan_fraction == 0.0


def test_human_sized_and_upright():
    """The crown is at the stature (1.70 m) when standing; ankles never sink below ankle height (1e-12 m)."""
    p = builtin_dancer().points
    assert p[0, 0, 1] == pytest.approx(1.70, abs=1e-12)
    assert 1.6 < np.max(p[:, 0, 1]) < 1.8
    assert np.min(p[:, 8:10, 1]) >= 0.039 * 1.70 - 1e-12
    assert np.all(p[:, 0, 1] > p[:, 5, 1]) and np.all(p[:, 5, 1] > p[:, 6:8, 1].max(axis=1))
    # left limbs on the audience's right (x > 0 side) throughout
    assert np.all(p[:, 1, 0] > p[:, 3, 0]) and np.all(p[:, 6, 0] > p[:, 7, 0])


def test_bones_keep_their_lengths_in_3d():
    """Rigid-segment FK: every bone's length is constant to 1e-12 m."""
    motion = builtin_dancer_motion()
    for parent, child in motion.bones():
        length = np.linalg.norm(motion.positions[:, child] - motion.positions[:, parent], axis=1)
        assert np.ptp(length) < 1e-12, motion.joint_names[child]


def test_the_phrase_raises_the_arms_and_alternates_knee_lifts():
    p = builtin_dancer().points
    t = builtin_dancer().times
    dancing = t > 1.5
    assert np.all(p[dancing, 1, 1] > p[dancing, 0, 1]) and np.all(
        p[dancing, 3, 1] > p[dancing, 0, 1]
    )  # hands above head
    standing_knee = p[0, 6, 1]
    left_up = p[:, 6, 1] > standing_knee + 0.15
    right_up = p[:, 7, 1] > standing_knee + 0.15
    assert left_up.any() and right_up.any() and not np.any(left_up & right_up)
    # the hands pump: their height oscillates by more than 3 cm after the intro
    assert np.ptp(p[dancing, 1, 1]) > 0.03


def test_bad_configuration_is_refused():
    with pytest.raises(InputError, match="beat_s"):
        BuiltinDancer(beat_s=0.0)
