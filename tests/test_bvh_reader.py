"""BVH reader: forward kinematics on hand-computable files, the shared CMU clip, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workbench.errors import MocapError
from workbench.mocap.bvh import read_bvh

# root at file (1, 2, 3), Zrotation 90; child offset (1, 0, 0) with rotations (a, b) in `order`;
# End Site offset (0, 1, 0).
TINY = """HIERARCHY
ROOT Base
{{
  OFFSET 0 0 0
  CHANNELS 4 Xposition Yposition Zposition Zrotation
  JOINT Arm
  {{
    OFFSET 1 0 0
    CHANNELS 2 {order}
    End Site
    {{
      OFFSET 0 1 0
    }}
  }}
}}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 90 90 90
0 0 0 0 0 0
"""


def tiny(tmp_path, order="Zrotation Xrotation", text=None):
    path = tmp_path / "tiny.bvh"
    path.write_text(TINY.format(order=order) if text is None else text)
    return path


def test_forward_kinematics_of_a_two_joint_chain_matches_hand_computation(tmp_path):
    """Arm = root + Rz(90)(1,0,0) = (1,3,3); tip = Arm + Rz(90) Rz(90) Rx(90) (0,1,0) = Arm + (0,0,1).

    World = (file Z, file X, file Y).  Tolerance 1e-12: a few rotations of unit vectors in double precision.
    """
    motion = read_bvh(tiny(tmp_path), unit_m=1.0)
    assert motion.joint_names == ("Base", "Arm", "Arm_End")
    assert motion.parents == (-1, 0, 1)
    assert motion.fps == pytest.approx(2.0)
    expected_file = np.array([[1, 2, 3], [1, 3, 3], [1, 3, 4]], dtype=float)
    np.testing.assert_allclose(motion.positions[0], expected_file[:, [2, 0, 1]], atol=1e-12)
    # frame 1: all zero channels: the rest pose, offsets summed
    rest_file = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0]], dtype=float)
    np.testing.assert_allclose(motion.positions[1], rest_file[:, [2, 0, 1]], atol=1e-12)


def test_channel_order_sets_the_composition_order(tmp_path):
    """Channels "X Z" compose as Rx Rz: tip offset Rz(90) Rx(90) Rz(90) (0,1,0) = Rz(90) (-1,0,0) = (0,-1,0)."""
    motion = read_bvh(tiny(tmp_path, order="Xrotation Zrotation"), unit_m=1.0)
    tip_file = np.array([1, 3, 3]) + np.array([0, -1, 0])
    np.testing.assert_allclose(motion.positions[0, 2], tip_file[[2, 0, 1]], atol=1e-12)


def test_unit_scales_positions_and_first_frame_can_be_skipped(tmp_path):
    one = read_bvh(tiny(tmp_path), unit_m=1.0)
    cm = read_bvh(tiny(tmp_path), unit_m=0.01, skip_first_frame=True)
    assert cm.frames == 1
    np.testing.assert_allclose(cm.positions[0], 0.01 * one.positions[1], atol=1e-15)


def test_shared_clip_parses_with_readme_frame_count(shared_mocap_dir):
    motion = read_bvh(shared_mocap_dir / "cmu_94_05_indian_dance_30fps.bvh")
    assert motion.frames == 1319
    assert motion.fps == pytest.approx(30.0, rel=1e-4)  # Frame Time .0333332
    assert len(motion.joint_names) == 31 + 7  # joints with channels plus End Sites
    assert read_bvh(shared_mocap_dir / "cmu_94_05_indian_dance_30fps.bvh", skip_first_frame=True).frames == 1318
    # rigid bones: every bone keeps its length over the clip (FK is rotations of fixed offsets); 1e-9 m
    p = motion.positions
    for parent, child in motion.bones():
        length = np.linalg.norm(p[:, child] - p[:, parent], axis=1)
        assert np.ptp(length) < 1e-9, motion.joint_names[child]
    # the Hips start at Y = 12.7416 units, i.e. world z = 0.719 m
    assert motion.positions[0, 0, 2] == pytest.approx(12.7416 * 0.056444, rel=1e-4)


@pytest.mark.parametrize(
    "edit, words",
    [
        (
            lambda t: t.replace("CHANNELS 2 Zrotation Xrotation", "CHANNELS 3 Zrotation Xrotation"),
            ["line 10", "declares 3 channels"],
        ),
        (lambda t: t.replace("0 0 0 0 0 0", "0 0 0 0 0"), ["line 20", "frame 1", "6 channels"]),
        (lambda t: t.replace("1 2 3 90 90 90", "1 2 3 nan 90 90"), ["line 19", "frame 0", "not finite"]),
        (lambda t: t.replace("1 2 3 90 90 90", "1 2 3 ninety 90 90"), ["line 19", "not a number"]),
        (lambda t: t.replace("Frames: 2", "Frames: 3"), ["truncated"]),
        (lambda t: t[: t.index("MOTION")], ["MOTION"]),
        (lambda t: t[: t.index("End Site")], ["ends inside the hierarchy"]),
        (lambda t: t.replace("Frame Time: 0.5", "Frame Time: 0"), ["frame time"]),
    ],
)
def test_defects_raise_mocap_error_naming_file_and_place(tmp_path, edit, words):
    path = tiny(tmp_path, text=edit(TINY.format(order="Zrotation Xrotation")))
    with pytest.raises(MocapError) as info:
        read_bvh(path)
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word.lower() in message.lower(), message


def test_missing_file_is_a_mocap_error(tmp_path):
    with pytest.raises(MocapError, match="cannot read"):
        read_bvh(tmp_path / "absent.bvh")


_TEXT = TINY.format(order="Zrotation Xrotation")
_LAST_LINE_START = _TEXT.rstrip("\n").rindex("\n") + 1


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(min_value=0, max_value=len(_TEXT) - 1))
def test_truncated_file_raises_mocap_error_unless_only_the_last_line_was_cut(tmp_path, cut):
    """Property: any truncation raises MocapError, except inside the final frame line (undetectable when a number is cut)."""
    path = tiny(tmp_path, text=_TEXT[:cut])
    try:
        read_bvh(path)
    except MocapError:
        return
    assert cut > _LAST_LINE_START, f"truncation at {cut} was accepted"


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    position=st.integers(min_value=0, max_value=len(_TEXT) - 1),
    replacement=st.sampled_from(["x", "{", "}", "\n", " ", "9", "-", ".", "nan", "inf", "JOINT", "\x00", "é", "1e999"]),
)
def test_corrupted_file_raises_only_mocap_error(tmp_path, position, replacement):
    """Property: a corrupted file is either read or rejected with MocapError, never another exception."""
    path = tiny(tmp_path, text=_TEXT[:position] + replacement + _TEXT[position + 1 :])
    try:
        motion = read_bvh(path)
    except MocapError:
        return
    assert np.all(np.isfinite(motion.positions))
