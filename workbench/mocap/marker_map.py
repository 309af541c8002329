"""The one table from skeleton joints to the marionette's ten body-plan points.

Each of the ten points (``workbench.marionette.body_plan.POINT_NAMES``) is one joint position
of the skeleton, named per format.  BVH positions are joint *origins* (an ``End
Site`` is ``<parent>_End``); ASF positions are bone *end* points, so a BVH joint
corresponds to the end of the ASF bone *before* it (BVH ``LeftForeArm``, the elbow,
is the end of ASF ``lhumerus``).  The wrist is the end of ASF ``lwrist`` (CMU splits
the forearm into ``lradius`` + ``lwrist``).  The two hip joints are not markers;
they give the pelvis heading for the coronal projection.

============  ===============  ===========  ============
point         BVH (CMU)        ASF (CMU)    built-in
============  ===============  ===========  ============
head          Head_End         head         head
left hand     LeftHand         lwrist       left_hand
left elbow    LeftForeArm      lhumerus     left_elbow
right hand    RightHand        rwrist       right_hand
right elbow   RightForeArm     rhumerus     right_elbow
pelvis        Hips             root         pelvis
left knee     LeftLeg          lfemur       left_knee
right knee    RightLeg         rfemur       right_knee
left foot     LeftFoot         ltibia       left_foot
right foot    RightFoot        rtibia       right_foot
(left hip)    LeftUpLeg        lhipjoint    left_hip
(right hip)   RightUpLeg       rhipjoint    right_hip
============  ===============  ===========  ============

The feet are the ankles in all three.
"""

from __future__ import annotations

import numpy as np

from workbench.errors import MocapError
from workbench.marionette.body_plan import POINT_NAMES
from workbench.mocap.skeleton_motion import SkeletonMotion

__all__ = ["JOINT_MAP", "HIP_POINTS", "FORMATS", "detect_format", "marker_positions", "hip_positions"]

#: the two hip landmarks that follow the ten points in each row of the table.
HIP_POINTS = ("left_hip", "right_hip")

FORMATS = ("bvh", "asf", "builtin")

#: point name -> joint name per format (column order of ``FORMATS``).
JOINT_MAP: dict[str, tuple[str, str, str]] = {
    "head": ("Head_End", "head", "head"),
    "left_hand": ("LeftHand", "lwrist", "left_hand"),
    "left_elbow": ("LeftForeArm", "lhumerus", "left_elbow"),
    "right_hand": ("RightHand", "rwrist", "right_hand"),
    "right_elbow": ("RightForeArm", "rhumerus", "right_elbow"),
    "pelvis": ("Hips", "root", "pelvis"),
    "left_knee": ("LeftLeg", "lfemur", "left_knee"),
    "right_knee": ("RightLeg", "rfemur", "right_knee"),
    "left_foot": ("LeftFoot", "ltibia", "left_foot"),
    "right_foot": ("RightFoot", "rtibia", "right_foot"),
    "left_hip": ("LeftUpLeg", "lhipjoint", "left_hip"),
    "right_hip": ("RightUpLeg", "rhipjoint", "right_hip"),
}

assert tuple(JOINT_MAP)[: len(POINT_NAMES)] == POINT_NAMES  # the table's order is the body plan's


def _names(fmt: str) -> list[str]:
    if fmt not in FORMATS:
        raise MocapError(f"unknown skeleton format {fmt!r}; known: {', '.join(FORMATS)}")
    column = FORMATS.index(fmt)
    return [row[column] for row in JOINT_MAP.values()]


def detect_format(motion: SkeletonMotion) -> str:
    """The format whose twelve joint names all occur in ``motion``; else :class:`MocapError`."""
    present = set(motion.joint_names)
    missing_by_format = {}
    for fmt in FORMATS:
        missing = [n for n in _names(fmt) if n not in present]
        if not missing:
            return fmt
        missing_by_format[fmt] = missing
    best = min(missing_by_format, key=lambda f: len(missing_by_format[f]))
    raise MocapError(
        f"{motion.source}: the joint map does not know this skeleton: closest format {best!r} "
        f"lacks joints {', '.join(missing_by_format[best])}"
    )


def _positions(motion: SkeletonMotion, fmt: str | None, points: tuple[str, ...]) -> np.ndarray:
    fmt = detect_format(motion) if fmt is None else fmt
    _names(fmt)  # validates fmt
    column = FORMATS.index(fmt)
    indices = [motion.index(JOINT_MAP[p][column]) for p in points]
    return motion.positions[:, indices, :]


def marker_positions(motion: SkeletonMotion, fmt: str | None = None) -> np.ndarray:
    """World positions of the ten points, shape ``(N, 10, 3)``, metres (format auto-detected)."""
    return _positions(motion, fmt, POINT_NAMES)


def hip_positions(motion: SkeletonMotion, fmt: str | None = None) -> np.ndarray:
    """World positions of the (left, right) hip landmarks, shape ``(N, 2, 3)``, metres."""
    return _positions(motion, fmt, HIP_POINTS)
