"""ASF/AMC reader: hand-computable forward kinematics, the shared CMU clip, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workbench.errors import MocapError
from workbench.mocap.asf_amc import DEFAULT_AMC_FPS, read_amc, read_asf

# units length 0.0254 -> 1 m per unit; one bone along +X, length 2, axis Rx(90), dof rz.
TINY_ASF = """:version 1.10
:name tiny
:units
  mass 1.0
  length 0.0254
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name arm
     direction 1 0 0
     length 2
     axis 90 0 0 XYZ
    dof rz
    limits (-180.0 180.0)
  end
:hierarchy
  begin
    root arm
  end
"""

TINY_AMC = """:FULLY-SPECIFIED
:DEGREES
1
root 1 2 3 0 0 0
arm 90
2
root 0 0 0 0 0 90
arm 0
"""


def write(tmp_path, asf=TINY_ASF, amc=TINY_AMC):
    (tmp_path / "tiny.asf").write_text(asf)
    (tmp_path / "tiny.amc").write_text(amc)
    return tmp_path / "tiny.amc", tmp_path / "tiny.asf"


def test_forward_kinematics_of_one_bone_matches_hand_computation(tmp_path):
    """Frame 1: L = Rx(90) Rz(90) Rx(-90); L (1,0,0) = (0,0,1): arm end = (1,2,3) + 2 (0,0,1) = (1,2,5).

    Frame 2: root Rz(90), arm at rest: end = Rz(90) 2 (1,0,0) = (0,2,0).  World = (file Z, X, Y); 1e-12.
    """
    amc, asf = write(tmp_path)
    motion = read_amc(amc, asf)
    assert motion.joint_names == ("root", "arm")
    assert motion.fps == DEFAULT_AMC_FPS == 120.0
    expected_file = np.array([[[1, 2, 3], [1, 2, 5]], [[0, 0, 0], [0, 2, 0]]], dtype=float)
    np.testing.assert_allclose(motion.positions, expected_file[:, :, [2, 0, 1]], atol=1e-12)


def test_fps_is_the_callers(tmp_path):
    amc, asf = write(tmp_path)
    assert read_amc(amc, asf, fps=30.0).fps == 30.0
    with pytest.raises(MocapError, match="fps"):
        read_amc(amc, asf, fps=0.0)


def test_shared_clip_parses_with_readme_frame_count(shared_mocap_dir):
    skeleton = read_asf(shared_mocap_dir / "cmu_05.asf")
    assert len(skeleton.bones) == 31
    assert skeleton.unit_m == pytest.approx(0.056444, rel=1e-5)
    motion = read_amc(shared_mocap_dir / "cmu_05_02.amc", skeleton)
    assert motion.frames == 1123
    # lfemur is 6.57749 units long: its end (knee) stays that far from its start (the end of lhipjoint); 1e-9 m
    p = motion.positions
    femur = np.linalg.norm(p[:, motion.index("lfemur")] - p[:, motion.index("lhipjoint")], axis=1)
    np.testing.assert_allclose(femur, 6.57749 * skeleton.unit_m, atol=1e-9)
    # upright: the head is above the root and the root above the ankles in every frame
    z = p[:, :, 2]
    assert np.all(z[:, motion.index("head")] > z[:, 0])
    assert np.all(z[:, 0] > np.maximum(z[:, motion.index("ltibia")], z[:, motion.index("rtibia")]))


@pytest.mark.parametrize(
    "amc_edit, words",
    [
        (lambda t: t.replace("arm 0\n", ""), ["frame 2", "incomplete", "arm"]),
        (lambda t: t.replace("arm 90", "arm 90 1"), ["line 5", "needs 1"]),
        (lambda t: t.replace("arm 90", "arm nan"), ["line 5", "not finite"]),
        (lambda t: t.replace("arm 90", "leg 90"), ["line 5", "unknown bone 'leg'"]),
        (lambda t: t.replace("\n2\n", "\n3\n"), ["frame number 3"]),
        (lambda t: t.replace("1\nroot", "root"), ["before the first frame"]),
    ],
)
def test_amc_defects_raise_mocap_error_naming_file_and_place(tmp_path, amc_edit, words):
    amc, asf = write(tmp_path, amc=amc_edit(TINY_AMC))
    with pytest.raises(MocapError) as info:
        read_amc(amc, asf)
    message = str(info.value)
    assert str(amc) in message
    for word in words:
        assert word.lower() in message.lower(), message


@pytest.mark.parametrize(
    "asf_edit, words",
    [
        (lambda t: t[: t.index(":hierarchy")], ["hierarchy"]),
        (lambda t: t.replace("root arm", "root leg"), ["unknown bone 'leg'"]),
        (lambda t: t.replace("dof rz", "dof rz l"), ["unsupported dof"]),
        (lambda t: t.replace("direction 1 0 0", "direction 0 0 0"), ["zero length"]),
        (lambda t: t.replace("length 2", "length inf"), ["not finite"]),
        (lambda t: t.replace("  end\n:hierarchy", ":hierarchy"), ["has no 'end'"]),
    ],
)
def test_asf_defects_raise_mocap_error_naming_file(tmp_path, asf_edit, words):
    amc, asf = write(tmp_path, asf=asf_edit(TINY_ASF))
    with pytest.raises(MocapError) as info:
        read_amc(amc, asf)
    message = str(info.value)
    assert str(asf) in message
    for word in words:
        assert word.lower() in message.lower(), message


_REPLACEMENTS = ["x", "\n", " ", "9", "-", ".", "nan", "inf", "begin", "end", ":", "#", "\x00", "é"]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(min_value=0, max_value=len(TINY_AMC) - 1))
def test_truncated_amc_raises_mocap_error_or_reads_whole_frames(tmp_path, cut):
    """Property: a truncated AMC is rejected with MocapError, or (cut at a frame boundary or inside the
    last number) read with at most the original frames; never another exception."""
    amc, asf = write(tmp_path, amc=TINY_AMC[:cut])
    try:
        motion = read_amc(amc, asf)
    except MocapError:
        return
    assert motion.frames <= 2 and np.all(np.isfinite(motion.positions))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.integers(min_value=0, max_value=TINY_ASF.rindex("end") + len("end") - 1))
def test_truncated_asf_raises_mocap_error(tmp_path, cut):
    """Property: an ASF cut anywhere before its final 'end' is rejected with MocapError."""
    amc, asf = write(tmp_path, asf=TINY_ASF[:cut])
    with pytest.raises(MocapError):
        read_amc(amc, asf)


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    which=st.sampled_from(["asf", "amc"]),
    position=st.integers(min_value=0, max_value=10_000),
    replacement=st.sampled_from(_REPLACEMENTS),
)
def test_corrupted_files_raise_only_mocap_error(tmp_path, which, position, replacement):
    """Property: a corrupted ASF or AMC is either read or rejected with MocapError, never another exception."""
    text = TINY_ASF if which == "asf" else TINY_AMC
    position %= len(text)
    corrupt = text[:position] + replacement + text[position + 1 :]
    amc, asf = write(tmp_path, **{which: corrupt})
    try:
        motion = read_amc(amc, asf)
    except MocapError:
        return
    assert np.all(np.isfinite(motion.positions))


def test_truncated_shared_amc_raises_mocap_error_naming_the_frame(shared_mocap_dir, tmp_path):
    text = (shared_mocap_dir / "cmu_05_02.amc").read_text()
    cut = text.index("\n", text.index("\n500\n") + 200)  # inside frame 500
    (tmp_path / "cut.amc").write_text(text[:cut])
    with pytest.raises(MocapError, match="frame 500"):
        read_amc(tmp_path / "cut.amc", shared_mocap_dir / "cmu_05.asf")
