"""BVH (Biovision hierarchy) reader: a skeleton and its channels to joint world positions.

Forward kinematics (column vectors): a joint ``j`` with parent ``p`` has local
translation ``t_j = offset_j + (position channels)`` and local rotation
``R_j = R_c1(a_1) R_c2(a_2) ...`` over its rotation channels in the order the file
lists them (degrees).  Then ``R^w_j = R^w_p R_j`` and ``x^w_j = x^w_p + R^w_p t_j``.
An ``End Site`` is a joint without channels named ``<parent>_End``.

Positions are scaled by ``unit_m`` (BVH stores no unit; the default is the CMU unit,
0.056444 m) and mapped from the file's Y-up frame into the z-up world frame of
:mod:`workbench.mocap.skeleton_motion`.  The frame rate is ``1 / Frame Time``.

Every defect (truncation, a channel count that disagrees with the hierarchy, a
non-number, a non-finite value, bad structure) raises :class:`MocapError` naming the
file and line.  A parser of our own, not ``bvhio`` / ``bvh``: see docs/dancer.md.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench.errors import MocapError
from workbench.mocap.skeleton_motion import CMU_UNIT_M, SkeletonMotion, euler_rotations, file_to_world

__all__ = ["read_bvh", "BvhJoint"]

_ROTATIONS = {"xrotation": "x", "yrotation": "y", "zrotation": "z"}
_POSITIONS = {"xposition": 0, "yposition": 1, "zposition": 2}


@dataclass
class BvhJoint:
    """One joint of a BVH hierarchy: offset in file units, its channels (lower-case names)."""

    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    first_channel: int = 0
    is_end: bool = False


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise MocapError(f"{path}: not a text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise MocapError(f"{path}: cannot read ({exc.strerror or exc})") from None


class _Tokens:
    """Whitespace tokens of the hierarchy with their line numbers (1-based)."""

    def __init__(self, path: Path, lines: list[str]):
        self.path = path
        self.items: list[tuple[str, int]] = []
        self.motion_line: int | None = None
        for number, line in enumerate(lines, start=1):
            words = line.split()
            if words and words[0].upper() == "MOTION":
                self.motion_line = number
                break
            self.items.extend((w, number) for w in words)
        self.pos = 0
        self.last_line = len(lines)

    def fail(self, message: str, line: int | None = None) -> MocapError:
        if line is None:
            line = self.items[self.pos][1] if self.pos < len(self.items) else self.last_line
        return MocapError(f"{self.path}: line {line}: {message}")

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.fail(f"file ends inside the hierarchy, expected {what}")
        item = self.items[self.pos]
        self.pos += 1
        return item

    def expect(self, word: str) -> int:
        token, line = self.next(repr(word))
        if token.upper() != word.upper():
            raise self.fail(f"expected {word!r}, found {token!r}", line)
        return line

    def number(self, what: str) -> float:
        token, line = self.next(what)
        try:
            value = float(token)
        except ValueError:
            raise self.fail(f"expected a number for {what}, found {token!r}", line) from None
        if not math.isfinite(value):
            raise self.fail(f"{what} is not finite ({token!r})", line)
        return value

    def peek(self) -> str | None:
        return self.items[self.pos][0] if self.pos < len(self.items) else None


def _parse_hierarchy(tokens: _Tokens) -> list[BvhJoint]:
    joints: list[BvhJoint] = []
    tokens.expect("HIERARCHY")
    token, line = tokens.next("'ROOT'")
    if token.upper() != "ROOT":
        raise tokens.fail(f"expected 'ROOT', found {token!r}", line)
    n_channels = 0
    # explicit stack instead of recursion, so a corrupt deep nesting cannot overflow Python's stack
    stack: list[int] = []
    pending_name, _ = tokens.next("the root's name")
    pending_parent = -1
    pending_end = False
    while True:
        # a joint header has just been read: "{ OFFSET x y z [CHANNELS n ...]"
        tokens.expect("{")
        tokens.expect("OFFSET")
        offset = np.array([tokens.number(f"OFFSET {axis} of {pending_name!r}") for axis in "xyz"])
        joint = BvhJoint(pending_name, pending_parent, offset, first_channel=n_channels, is_end=pending_end)
        if any(j.name == joint.name for j in joints):
            raise tokens.fail(f"joint name {joint.name!r} appears twice")
        if not pending_end:
            token, line = tokens.next("'CHANNELS'")
            if token.upper() != "CHANNELS":
                raise tokens.fail(f"expected 'CHANNELS' for joint {pending_name!r}, found {token!r}", line)
            token, line = tokens.next("the channel count")
            if not token.isdigit():
                raise tokens.fail(
                    f"channel count of {pending_name!r} must be a non-negative integer, found {token!r}", line
                )
            for _ in range(int(token)):
                channel, cline = tokens.next(f"a channel name of {pending_name!r}")
                name = channel.lower()
                if name not in _ROTATIONS and name not in _POSITIONS:
                    raise tokens.fail(
                        f"joint {pending_name!r} declares {token} channels but {channel!r} is not a channel name", cline
                    )
                if name in joint.channels:
                    raise tokens.fail(f"joint {pending_name!r} lists channel {channel!r} twice", cline)
                joint.channels.append(name)
            n_channels += len(joint.channels)
        joints.append(joint)
        stack.append(len(joints) - 1)
        # children or closing braces
        while True:
            token, line = tokens.next("'JOINT', 'End Site' or '}'")
            upper = token.upper()
            if upper == "}":
                stack.pop()
                if not stack:
                    if tokens.peek() is not None:
                        raise tokens.fail(f"unexpected {tokens.peek()!r} after the root joint (only one ROOT is read)")
                    return joints
                continue
            if upper == "JOINT":
                if joints[stack[-1]].is_end:
                    raise tokens.fail("an End Site cannot have children", line)
                pending_name, _ = tokens.next("a joint name")
                pending_parent, pending_end = stack[-1], False
                break
            if upper == "END":
                if joints[stack[-1]].is_end:
                    raise tokens.fail("an End Site cannot have children", line)
                tokens.expect("Site")
                pending_parent, pending_end = stack[-1], True
                pending_name = f"{joints[stack[-1]].name}_End"
                break
            raise tokens.fail(f"expected 'JOINT', 'End Site' or '}}', found {token!r}", line)


def _parse_motion(path: Path, lines: list[str], start: int, n_channels: int) -> tuple[np.ndarray, float]:
    """Parse ``Frames:`` / ``Frame Time:`` and the frame lines after MOTION (line ``start``, 1-based)."""
    body = [(number, line) for number, line in enumerate(lines[start:], start=start + 1) if line.strip()]
    if len(body) < 2:
        raise MocapError(f"{path}: line {len(lines)}: file ends before 'Frames:' and 'Frame Time:'")
    (n1, frames_line), (n2, time_line) = body[0], body[1]
    words = frames_line.split()
    if len(words) != 2 or words[0].lower() != "frames:" or not words[1].isdigit():
        raise MocapError(f"{path}: line {n1}: expected 'Frames: <count>', found {frames_line.strip()!r}")
    n_frames = int(words[1])
    words = time_line.split()
    if len(words) != 3 or [w.lower() for w in words[:2]] != ["frame", "time:"]:
        raise MocapError(f"{path}: line {n2}: expected 'Frame Time: <seconds>', found {time_line.strip()!r}")
    try:
        dt = float(words[2])
    except ValueError:
        raise MocapError(f"{path}: line {n2}: frame time {words[2]!r} is not a number") from None
    if not (math.isfinite(dt) and dt > 0):
        raise MocapError(f"{path}: line {n2}: frame time must be positive and finite, got {words[2]!r}")
    if n_frames < 1:
        raise MocapError(f"{path}: line {n1}: the file declares {n_frames} frames")
    data = body[2:]
    if len(data) < n_frames:
        raise MocapError(
            f"{path}: line {len(lines)}: file is truncated: 'Frames: {n_frames}' but only {len(data)} frame lines"
        )
    if len(data) > n_frames:
        raise MocapError(f"{path}: line {data[n_frames][0]}: more frame lines than 'Frames: {n_frames}'")
    values = np.empty((n_frames, n_channels))
    for k, (number, line) in enumerate(data):
        words = line.split()
        if len(words) != n_channels:
            raise MocapError(
                f"{path}: line {number} (frame {k}): {len(words)} values, but the hierarchy has {n_channels} channels"
            )
        try:
            row = [float(w) for w in words]
        except ValueError:
            bad = next(w for w in words if not _is_float(w))
            raise MocapError(f"{path}: line {number} (frame {k}): {bad!r} is not a number") from None
        values[k] = row
        if not np.all(np.isfinite(values[k])):
            c = int(np.flatnonzero(~np.isfinite(values[k]))[0])
            raise MocapError(f"{path}: line {number} (frame {k}): channel {c} is not finite ({words[c]!r})")
    return values, dt


def _is_float(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def read_bvh(path: str | os.PathLike, *, unit_m: float = CMU_UNIT_M, skip_first_frame: bool = False) -> SkeletonMotion:
    """Read a BVH file into a :class:`SkeletonMotion` (world frame, metres, fps from ``Frame Time``).

    Args:
        path: the ``.bvh`` file.
        unit_m: metres per file unit (default: the CMU unit, 0.056444 m; 0.01 for centimetre files).
        skip_first_frame: drop frame 0 (CMU BVH conversions prepend a T-pose there).
    """
    path = Path(path)
    if not (math.isfinite(unit_m) and unit_m > 0):
        raise MocapError(f"{path}: unit_m must be positive and finite, got {unit_m}")
    lines = _read_text(path).splitlines()
    tokens = _Tokens(path, lines)
    joints = _parse_hierarchy(tokens)
    if tokens.motion_line is None:
        raise MocapError(f"{path}: line {len(lines)}: file ends without a MOTION section")
    n_channels = sum(len(j.channels) for j in joints)
    values, dt = _parse_motion(path, lines, tokens.motion_line, n_channels)
    positions = _forward_kinematics(joints, values) * unit_m
    motion = SkeletonMotion(
        joint_names=tuple(j.name for j in joints),
        parents=tuple(j.parent for j in joints),
        positions=file_to_world(positions),
        fps=1.0 / dt,
        source=str(path),
    )
    return motion.without_first_frame() if skip_first_frame else motion


def _forward_kinematics(joints: list[BvhJoint], values: np.ndarray) -> np.ndarray:
    """Joint positions ``(N, J, 3)`` in file units and axes from channel values ``(N, C)``."""
    n = values.shape[0]
    rot_w = np.empty((len(joints), n, 3, 3))
    pos_w = np.empty((len(joints), n, 3))
    for j, joint in enumerate(joints):
        t = np.broadcast_to(joint.offset, (n, 3)).copy()
        order, angles = "", []
        for k, channel in enumerate(joint.channels):
            column = values[:, joint.first_channel + k]
            if channel in _POSITIONS:
                t[:, _POSITIONS[channel]] += column
            else:
                order += _ROTATIONS[channel]
                angles.append(column)
        r_local = euler_rotations(order, np.stack(angles, axis=-1)) if order else np.broadcast_to(np.eye(3), (n, 3, 3))
        if joint.parent < 0:
            rot_w[j], pos_w[j] = r_local, t
        else:
            p = joint.parent
            rot_w[j] = rot_w[p] @ r_local
            pos_w[j] = pos_w[p] + np.einsum("nab,nb->na", rot_w[p], t)
    return np.transpose(pos_w, (1, 0, 2))
