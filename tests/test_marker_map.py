"""The joint map: one table for BVH, ASF and the built-in skeleton; unknown skeletons are refused."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import MocapError
from workbench.marionette.body_plan import POINT_NAMES
from workbench.mocap.asf_amc import read_amc
from workbench.mocap.bvh import read_bvh
from workbench.mocap.marker_map import FORMATS, JOINT_MAP, detect_format, hip_positions, marker_positions
from workbench.mocap.skeleton_motion import SkeletonMotion


def test_table_rows_are_the_body_plan_points_then_the_hips():
    assert tuple(JOINT_MAP)[:10] == POINT_NAMES
    assert tuple(JOINT_MAP)[10:] == ("left_hip", "right_hip")
    assert all(len(row) == len(FORMATS) for row in JOINT_MAP.values())


def test_unknown_joint_names_raise_mocap_error_naming_the_missing_joints():
    motion = SkeletonMotion(("a", "b"), (-1, 0), np.zeros((3, 2, 3)), 30.0, "odd.bvh")
    with pytest.raises(MocapError) as info:
        marker_positions(motion)
    assert "odd.bvh" in str(info.value) and "lacks joints" in str(info.value)
    with pytest.raises(MocapError, match="unknown skeleton format"):
        marker_positions(motion, "c3d")


def test_a_skeleton_missing_one_mapped_joint_is_refused_naming_it(shared_mocap_dir):
    motion = read_bvh(shared_mocap_dir / "cmu_94_05_indian_dance_30fps.bvh")
    names = tuple("Skull" if n == "Head_End" else n for n in motion.joint_names)
    renamed = SkeletonMotion(names, motion.parents, motion.positions, motion.fps, motion.source)
    with pytest.raises(MocapError, match="Head_End"):
        marker_positions(renamed)


@pytest.mark.parametrize("clip", ["bvh", "amc"])
def test_both_clips_map_to_ten_points_with_rigid_forearms_and_shins(shared_mocap_dir, clip):
    """Elbow-hand and knee-foot are single bones (or a fixed pair) in both skeletons: constant length, 1e-9 m."""
    if clip == "bvh":
        motion = read_bvh(shared_mocap_dir / "cmu_94_05_indian_dance_30fps.bvh")
    else:
        motion = read_amc(shared_mocap_dir / "cmu_05_02.amc", shared_mocap_dir / "cmu_05.asf")
    assert detect_format(motion) == ("bvh" if clip == "bvh" else "asf")
    points = marker_positions(motion)
    assert points.shape == (motion.frames, 10, 3)
    for parent, child in ((6, 8), (7, 9)):
        length = np.linalg.norm(points[:, child] - points[:, parent], axis=1)
        assert np.ptp(length) < 1e-9 and 0.3 < length[0] < 0.5  # a shank of a 1.5 m person
    hips = hip_positions(motion)
    width = np.linalg.norm(hips[:, 0] - hips[:, 1], axis=1)
    assert 0.1 < np.median(width) < 0.3  # hip joint centres are 10-30 cm apart
