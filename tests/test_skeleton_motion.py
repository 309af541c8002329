"""SkeletonMotion and the rotation helpers: hand-checked matrices and refused inputs."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import MocapError
from workbench.mocap.skeleton_motion import CMU_UNIT_M, SkeletonMotion, axis_rotations, euler_rotations, file_to_world


def test_rotations_by_a_quarter_turn():
    """R_z(90) x = y, R_x(90) y = z, R_y(90) z = x (right-handed, active); 1e-15."""
    e = np.eye(3)
    np.testing.assert_allclose(axis_rotations("z", np.pi / 2) @ e[0], e[1], atol=1e-15)
    np.testing.assert_allclose(axis_rotations("x", np.pi / 2) @ e[1], e[2], atol=1e-15)
    np.testing.assert_allclose(axis_rotations("y", np.pi / 2) @ e[2], e[0], atol=1e-15)
    np.testing.assert_allclose(
        euler_rotations("zx", np.array([90.0, 90.0])),
        axis_rotations("z", np.pi / 2) @ axis_rotations("x", np.pi / 2),
        atol=1e-15,
    )


def test_file_axes_map_cyclically_and_unit_is_cmus():
    np.testing.assert_array_equal(file_to_world(np.array([1.0, 2.0, 3.0])), [3.0, 1.0, 2.0])
    assert CMU_UNIT_M == pytest.approx(0.056444, rel=1e-5)


def test_inconsistent_motion_is_refused():
    with pytest.raises(MocapError, match="parent"):
        SkeletonMotion(("a", "b"), (1, 0), np.zeros((2, 2, 3)), 30.0, "s")
    with pytest.raises(MocapError, match="frame rate"):
        SkeletonMotion(("a",), (-1,), np.zeros((2, 1, 3)), 0.0, "s")
    with pytest.raises(MocapError, match="no joint named"):
        SkeletonMotion(("a",), (-1,), np.zeros((2, 1, 3)), 30.0, "s").index("b")
