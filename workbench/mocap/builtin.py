"""The built-in dancer: a procedurally generated, human-proportioned bhangra-like phrase.

A 1.70 m figure (segment lengths as fractions of stature ``H`` after Drillis &
Contini: thigh 0.245 H, shank 0.246 H, upper arm 0.186 H, forearm 0.146 H, ankle
height 0.039 H, hip-joint height 0.53 H, shoulder height 0.818 H) faces world
``+x`` (left = ``+y``, z up).  Rigid-segment forward kinematics in 3-D, so every
bone keeps its length exactly; the ten points then go through the same coronal
projection as motion capture.

The phrase, on a beat of period ``T`` (``beat_s``), with ``p(t) = sin^2(pi t / T)``
the beat pulse and ``E(t)`` a smoothstep over the first ``intro_s`` seconds:

* arms raised and pumping: shoulder abduction ``E (135 deg + 12 deg p)``, elbows bent
  in the frontal plane by ``E (30 deg + 25 deg p)``, forearms up (hands above head);
* shoulder bounce: each shoulder rises ``E 0.035 m p`` (clavicle elevation);
* alternating knee lifts, one leg per beat: the lifting leg's envelope
  ``s(t) = sin^2(pi t / T)`` in its beats (0 in the other's), hip flexion
  ``75 deg s``, abduction ``20 deg s``, knee flexion ``95 deg s``; the support knee
  dips ``8 deg p`` (the bounce); the pelvis height keeps the lower ankle at ankle
  height and the pelvis sways 3 cm over the support foot.

Deterministic: no randomness; a pure function of the configuration and time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import InputError
from workbench.mocap.coronal import CoronalProjection
from workbench.mocap.dancer_reference import project_motion
from workbench.mocap.marker_trajectory import MarkerTrajectory
from workbench.mocap.skeleton_motion import SkeletonMotion, axis_rotations

__all__ = ["BuiltinDancer", "builtin_dancer", "builtin_dancer_motion", "BUILTIN_JOINTS"]

#: joint names of the built-in skeleton (parents first) and their parents.
BUILTIN_JOINTS = (
    ("pelvis", None),
    ("left_hip", "pelvis"),
    ("right_hip", "pelvis"),
    ("left_knee", "left_hip"),
    ("right_knee", "right_hip"),
    ("left_foot", "left_knee"),
    ("right_foot", "right_knee"),
    ("neck", "pelvis"),
    ("head", "neck"),
    ("left_shoulder", "neck"),
    ("right_shoulder", "neck"),
    ("left_elbow", "left_shoulder"),
    ("right_elbow", "right_shoulder"),
    ("left_hand", "left_elbow"),
    ("right_hand", "right_elbow"),
)

_DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class BuiltinDancer:
    """Configuration of the built-in dancer.

    Attributes:
        height_m: stature H (m); the head point is the crown, at H when standing.
        duration_s: length of the phrase (s).
        fps: sample rate (Hz).
        beat_s: beat period T (s); 0.6 s = 100 beats per minute.
        intro_s: arms rise and knee lifts fade in over this time (s).
    """

    height_m: float = 1.70
    duration_s: float = 8.0
    fps: float = 60.0
    beat_s: float = 0.6
    intro_s: float = 1.2

    def __post_init__(self) -> None:
        for name in ("height_m", "duration_s", "fps", "beat_s", "intro_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"BuiltinDancer.{name} must be positive and finite, got {value}")


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _limb(abduction: np.ndarray, flexion: np.ndarray) -> np.ndarray:
    """Unit direction (N, 3) of a segment hanging down, flexed forward about y, then abducted about x."""
    r = axis_rotations("x", abduction) @ axis_rotations("y", -flexion)
    return r @ _DOWN


def builtin_dancer_motion(config: BuiltinDancer = BuiltinDancer()) -> SkeletonMotion:
    """The built-in dancer's 3-D skeleton motion (world frame, metres)."""
    H = config.height_m
    thigh, shank, upper_arm, forearm = 0.245 * H, 0.246 * H, 0.186 * H, 0.146 * H
    ankle_h = 0.039 * H
    hip_half, shoulder_half = 0.05 * H, 0.105 * H
    neck_rise = 0.818 * H + 0.02 * H - (ankle_h + thigh + shank)  # pelvis to neck base, standing
    shoulder_drop = 0.02 * H
    head_rise = H - (0.818 * H + 0.02 * H)  # neck base to crown
    clavicle = float(np.hypot(shoulder_half, shoulder_drop))

    t = np.arange(int(round(config.duration_s * config.fps)) + 1) / config.fps
    n = t.size
    T = config.beat_s
    pulse = np.sin(np.pi * t / T) ** 2
    intro = _smoothstep(t / config.intro_s)
    legs_on = _smoothstep((t - 0.5 * config.intro_s) / config.intro_s)
    beat_index = np.floor(t / T).astype(int)
    lift_left = np.where(beat_index % 2 == 0, pulse, 0.0) * legs_on
    lift_right = np.where(beat_index % 2 == 1, pulse, 0.0) * legs_on

    deg = np.pi / 180.0
    out = {}
    pelvis = np.zeros((n, 3))
    side = {"left": 1.0, "right": -1.0}
    for name, sgn in side.items():
        s = lift_left if name == "left" else lift_right
        other = lift_right if name == "left" else lift_left
        hip = pelvis + np.array([0.0, sgn * hip_half, 0.0])
        hip_flex = 75 * deg * s + 5 * deg * other
        abduction = sgn * 20 * deg * s
        knee_flex = 95 * deg * s + 8 * deg * pulse * legs_on * (1 - s)
        knee = hip + thigh * _limb(abduction, hip_flex)
        foot = knee + shank * _limb(abduction, hip_flex - knee_flex)
        out[f"{name}_hip"], out[f"{name}_knee"], out[f"{name}_foot"] = hip, knee, foot
    # the support (lower) ankle stays at ankle height: lift the whole body accordingly
    lift = ankle_h - np.minimum(out["left_foot"][:, 2], out["right_foot"][:, 2])
    sway = 0.03 * (lift_right - lift_left)  # the pelvis moves over the support foot
    offset = np.stack([np.zeros(n), sway, lift], axis=1)
    neck = pelvis + np.array([0.0, 0.0, neck_rise])
    head = neck + np.array([0.0, 0.0, head_rise])
    out["pelvis"], out["neck"], out["head"] = pelvis, neck, head
    elevation = np.arcsin(np.clip(0.035 * pulse * intro / clavicle, -1.0, 1.0))
    rest = np.arctan2(shoulder_drop, shoulder_half)  # clavicle slopes down to the shoulder at rest
    for name, sgn in side.items():
        angle = elevation - rest
        shoulder = neck + clavicle * np.stack([np.zeros(n), sgn * np.cos(angle), np.sin(angle)], axis=1)
        abduction = sgn * intro * (135 + 12 * pulse) * deg
        elbow_bend = sgn * intro * (30 + 25 * pulse) * deg
        flexion = intro * 10 * deg  # arms a little in front of the frontal plane
        elbow = shoulder + upper_arm * _limb(abduction, flexion)
        hand = elbow + forearm * _limb(abduction + elbow_bend, flexion)
        out[f"{name}_shoulder"], out[f"{name}_elbow"], out[f"{name}_hand"] = shoulder, elbow, hand
    names = tuple(name for name, _ in BUILTIN_JOINTS)
    parents = tuple(-1 if parent is None else names.index(parent) for _, parent in BUILTIN_JOINTS)
    positions = np.stack([out[name] + offset for name in names], axis=1)
    return SkeletonMotion(names, parents, positions, config.fps, "builtin")


def builtin_dancer(config: BuiltinDancer = BuiltinDancer()) -> MarkerTrajectory:
    """The built-in dancer's planar ten-point reference (the default of the main study).

    Projected on a fixed plane facing ``+x`` (the figure faces the audience) with the
    pelvis's floor position at ``x = 0`` at frame 0; its sway is kept.
    """
    projection = CoronalProjection(heading="fixed", fixed_heading_rad=0.0, remove_travel=False)
    return project_motion(builtin_dancer_motion(config), projection, acknowledgement=None)
