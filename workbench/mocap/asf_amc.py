"""Acclaim ASF (skeleton) + AMC (motion) reader: bone end points over time, in world metres.

Forward kinematics (column vectors) of the Acclaim convention.  Each bone ``b``
has a unit ``direction`` d_b and ``length`` l_b given in the skeleton's rest frame,
and an ``axis`` (angles a, order o1 o2 o3) giving ``C_b = R_o3(a_3) R_o2(a_2) R_o1(a_1)``.
A frame's dof values (order d1, d2, ...) give ``M_b = ... R_d2 R_d1``.  Then::

    L_b = C_b M_b C_b^-1,   W_b = W_parent L_b,   x_b = x_parent + l_b W_b d_b

where ``x_b`` is the bone's *end* point.  The root's ``x`` is its translation (plus
the ASF ``position``), its ``C`` comes from ``orientation`` with the ``:root axis``
order.  AMC files store no frame rate: ``fps`` is the caller's, default 120 Hz
(CMU's capture rate).

Lengths are scaled by ``unit_m`` metres per unit; by default it is derived from the
ASF's ``:units length L`` as ``0.0254 / L`` (CMU: ``L = 0.45`` -> 0.056444 m).  Axes
are mapped from the file's Y-up frame into the z-up world of
:mod:`workbench.mocap.skeleton_motion`.  Every defect raises :class:`MocapError` naming
the file and line (and frame, for AMC).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from workbench.errors import MocapError
from workbench.mocap.skeleton_motion import SkeletonMotion, axis_rotations, file_to_world

__all__ = ["AsfBone", "AsfSkeleton", "read_asf", "read_amc", "DEFAULT_AMC_FPS"]

#: frame rate assumed for AMC files (which store none): CMU captured at 120 Hz.
DEFAULT_AMC_FPS = 120.0

_ROT_DOFS = ("rx", "ry", "rz")
_ROOT_ORDER = {"tx", "ty", "tz", "rx", "ry", "rz"}


@dataclass
class AsfBone:
    """One ASF bone: unit ``direction`` (3,), ``length`` (file units), axis angles (deg) and order, dofs."""

    name: str
    direction: np.ndarray
    length: float
    axis_angles: np.ndarray
    axis_order: str
    dofs: tuple[str, ...]
    line: int
    parent: str | None = None
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class AsfSkeleton:
    """An ASF skeleton: bones in parent-first order (``bones[0]`` is the root), units, root order."""

    path: Path
    bones: list[AsfBone]
    unit_m: float
    angle_unit: str
    root_order: tuple[str, ...]
    children: dict[str, list[str]] = field(default_factory=dict)

    def bone(self, name: str) -> AsfBone:
        for b in self.bones:
            if b.name == name:
                return b
        raise MocapError(f"{self.path}: no bone named {name!r}")


def _read_lines(path: Path) -> list[str]:
    try:
        return path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise MocapError(f"{path}: not a text file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise MocapError(f"{path}: cannot read ({exc.strerror or exc})") from None


def _floats(path: Path, number: int, words: list[str], count: int, what: str) -> np.ndarray:
    if len(words) != count:
        raise MocapError(f"{path}: line {number}: {what} needs {count} numbers, found {len(words)}")
    try:
        values = np.array([float(w) for w in words])
    except ValueError:
        raise MocapError(f"{path}: line {number}: {what}: {' '.join(words)!r} is not all numbers") from None
    if not np.all(np.isfinite(values)):
        raise MocapError(f"{path}: line {number}: {what} is not finite ({' '.join(words)!r})")
    return values


def _rotation_order(path: Path, number: int, word: str) -> str:
    order = word.lower()
    if len(order) != 3 or sorted(order) != ["x", "y", "z"]:
        raise MocapError(f"{path}: line {number}: axis order must be a permutation of XYZ, found {word!r}")
    return order


def read_asf(path: str | os.PathLike, *, unit_m: float | None = None) -> AsfSkeleton:
    """Parse an ASF skeleton file.  ``unit_m`` overrides the unit derived from ``:units length``."""
    path = Path(path)
    lines = _read_lines(path)
    section = None
    length_unit, angle_unit = None, "deg"
    root_order: tuple[str, ...] | None = None
    root_axis, root_position, root_orientation = "xyz", np.zeros(3), np.zeros(3)
    bones: list[AsfBone] = []
    current: dict | None = None
    hierarchy: list[tuple[int, list[str]]] = []
    in_hierarchy_block = False
    hierarchy_closed = False
    for number, raw in enumerate(lines, start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        words = line.split()
        key = words[0].lower()
        if key.startswith(":"):
            if current is not None:
                raise MocapError(f"{path}: line {number}: bone {current.get('name')!r} has no 'end'")
            section = key[1:]
            if section in ("version", "name", "units", "documentation", "root", "bonedata", "hierarchy", "skin"):
                continue
            raise MocapError(f"{path}: line {number}: unknown section {words[0]!r}")
        if section == "units":
            if key == "length":
                value = _floats(path, number, words[1:], 1, "units length")[0]
                if value <= 0:
                    raise MocapError(f"{path}: line {number}: units length must be positive, got {value}")
                length_unit = value
            elif key == "angle":
                if len(words) != 2 or words[1].lower() not in ("deg", "rad"):
                    raise MocapError(f"{path}: line {number}: units angle must be 'deg' or 'rad', found {line!r}")
                angle_unit = words[1].lower()
        elif section == "root":
            if key == "order":
                order = tuple(w.lower() for w in words[1:])
                if sorted(order) != sorted(_ROOT_ORDER):
                    raise MocapError(f"{path}: line {number}: root order must list TX TY TZ RX RY RZ, found {line!r}")
                root_order = order
            elif key == "axis":
                if len(words) != 2:
                    raise MocapError(f"{path}: line {number}: root axis needs one order word, found {line!r}")
                root_axis = _rotation_order(path, number, words[1])
            elif key == "position":
                root_position = _floats(path, number, words[1:], 3, "root position")
            elif key == "orientation":
                root_orientation = _floats(path, number, words[1:], 3, "root orientation")
        elif section == "bonedata":
            if key == "begin":
                if current is not None:
                    raise MocapError(f"{path}: line {number}: 'begin' inside bone {current.get('name')!r}")
                current = {"line": number, "dofs": ()}
            elif current is None:
                if key != "limits" and not key.startswith("("):
                    raise MocapError(f"{path}: line {number}: {words[0]!r} outside a bone's begin/end")
            elif key == "end":
                for needed in ("name", "direction", "length", "axis"):
                    if needed not in current:
                        raise MocapError(f"{path}: line {current['line']}: bone lacks {needed!r}")
                if any(b.name == current["name"] for b in bones) or current["name"] == "root":
                    raise MocapError(f"{path}: line {current['line']}: bone name {current['name']!r} is used twice")
                bones.append(
                    AsfBone(
                        current["name"],
                        current["direction"],
                        current["length"],
                        current["axis"][0],
                        current["axis"][1],
                        current["dofs"],
                        current["line"],
                    )
                )
                current = None
            elif key == "name":
                if len(words) != 2:
                    raise MocapError(f"{path}: line {number}: a bone name is one word, found {line!r}")
                current["name"] = words[1]
            elif key == "direction":
                d = _floats(path, number, words[1:], 3, "direction")
                norm = float(np.linalg.norm(d))
                if not norm > 1e-9:
                    raise MocapError(f"{path}: line {number}: direction has zero length")
                current["direction"] = d / norm
            elif key == "length":
                value = _floats(path, number, words[1:], 1, "length")[0]
                if value < 0:
                    raise MocapError(f"{path}: line {number}: bone length must be non-negative, got {value}")
                current["length"] = value
            elif key == "axis":
                if len(words) != 5:
                    raise MocapError(f"{path}: line {number}: axis needs three angles and an order, found {line!r}")
                current["axis"] = (
                    _floats(path, number, words[1:4], 3, "axis"),
                    _rotation_order(path, number, words[4]),
                )
            elif key == "dof":
                dofs = tuple(w.lower() for w in words[1:])
                for dof in dofs:
                    if dof not in _ROT_DOFS:
                        raise MocapError(f"{path}: line {number}: unsupported dof {dof!r} (only rx, ry, rz)")
                if len(set(dofs)) != len(dofs):
                    raise MocapError(f"{path}: line {number}: a dof is listed twice: {line!r}")
                current["dofs"] = dofs
            # 'id', 'limits', 'bodymass', 'cofmass' do not enter the kinematics
        elif section == "hierarchy":
            if key == "begin":
                in_hierarchy_block = True
            elif key == "end":
                in_hierarchy_block, hierarchy_closed = False, True
            elif in_hierarchy_block:
                hierarchy.append((number, words))
            else:
                raise MocapError(f"{path}: line {number}: {line!r} outside the hierarchy's begin/end")
    if current is not None:
        raise MocapError(f"{path}: line {len(lines)}: file ends inside bone {current.get('name')!r}")
    if root_order is None:
        raise MocapError(f"{path}: line {len(lines)}: no ':root order' found (truncated?)")
    if not hierarchy_closed:
        raise MocapError(f"{path}: line {len(lines)}: file ends before the hierarchy's 'end' (truncated?)")
    if length_unit is None and unit_m is None:
        raise MocapError(f"{path}: no ':units length' and no unit_m given")
    scale = unit_m if unit_m is not None else 0.0254 / float(length_unit)  # type: ignore[arg-type]  # not None: checked above
    if not (math.isfinite(scale) and scale > 0):
        raise MocapError(f"{path}: unit_m must be positive and finite, got {scale}")
    root = AsfBone("root", np.zeros(3), 0.0, root_orientation, root_axis, (), 0, position=root_position)
    by_name = {b.name: b for b in bones}
    children: dict[str, list[str]] = {}
    for number, words in hierarchy:
        parent = words[0]
        if parent != "root" and parent not in by_name:
            raise MocapError(f"{path}: line {number}: hierarchy names unknown bone {parent!r}")
        for child in words[1:]:
            if child not in by_name:
                raise MocapError(f"{path}: line {number}: hierarchy names unknown bone {child!r}")
            if by_name[child].parent is not None:
                raise MocapError(f"{path}: line {number}: bone {child!r} has two parents")
            by_name[child].parent = parent
            children.setdefault(parent, []).append(child)
    ordered = [root]
    queue = ["root"]
    seen = {"root"}
    while queue:
        name = queue.pop(0)
        for child in children.get(name, []):
            if child in seen:
                raise MocapError(f"{path}: hierarchy has a cycle through {child!r}")
            seen.add(child)
            ordered.append(by_name[child])
            queue.append(child)
    missing = [b.name for b in bones if b.name not in seen]
    if missing:
        raise MocapError(f"{path}: line {by_name[missing[0]].line}: bone(s) not connected to the root: {missing}")
    return AsfSkeleton(path, ordered, scale, angle_unit, root_order, children)


def _euler_columns(order: str, angles_rad: np.ndarray) -> np.ndarray:
    """``R_o[-1](a[-1]) ... R_o[0](a[0])``: rotations applied in listed order; angles ``(..., k)``."""
    result = np.broadcast_to(np.eye(3), angles_rad.shape[:-1] + (3, 3)).copy()
    for k, axis in enumerate(order):
        result = axis_rotations(axis, angles_rad[..., k]) @ result
    return result


def read_amc(
    amc_path: str | os.PathLike,
    skeleton: AsfSkeleton | str | os.PathLike,
    *,
    fps: float = DEFAULT_AMC_FPS,
) -> SkeletonMotion:
    """Read an AMC motion for an ASF skeleton (a path or a parsed :class:`AsfSkeleton`).

    Returns bone end points (the root: its translation) in world metres, one joint per
    bone named as in the ASF, at ``fps`` frames per second (AMC stores no rate).
    """
    amc_path = Path(amc_path)
    if not isinstance(skeleton, AsfSkeleton):
        skeleton = read_asf(skeleton)
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise MocapError(f"{amc_path}: fps must be positive and finite, got {fps!r}")
    to_rad = (math.pi / 180.0) if skeleton.angle_unit == "deg" else 1.0
    lines = _read_lines(amc_path)
    expected = {b.name: (len(skeleton.root_order) if b.name == "root" else len(b.dofs)) for b in skeleton.bones}
    required = {name for name, count in expected.items() if count > 0}
    frames: list[dict[str, np.ndarray]] = []
    frame_lines: list[int] = []
    previous_number = 0
    current: dict[str, np.ndarray] | None = None

    def close(number: int) -> None:
        if current is None:
            return
        missing = sorted(required - current.keys())
        if missing:
            raise MocapError(
                f"{amc_path}: line {number}: frame {len(frames) + 1} (from line {frame_lines[-1]}) "
                f"is incomplete (truncated?): no values for {', '.join(missing)}"
            )
        frames.append(current)

    for number, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if line.startswith(":"):
            if current is not None or frames:
                raise MocapError(f"{amc_path}: line {number}: header line {line!r} after the first frame")
            word = line.lower()
            if (
                word == ":radians"
                and skeleton.angle_unit == "deg"
                or word == ":degrees"
                and skeleton.angle_unit == "rad"
            ):
                raise MocapError(f"{amc_path}: line {number}: {line} disagrees with the ASF angle unit")
            continue
        words = line.split()
        if len(words) == 1 and words[0].isdigit():
            close(number)
            frame_number = int(words[0])
            if frame_lines and frame_number != previous_number + 1:
                raise MocapError(
                    f"{amc_path}: line {number}: frame number {frame_number} does not follow {previous_number}"
                )
            previous_number = frame_number
            frame_lines.append(number)
            current = {}
            continue
        if current is None:
            raise MocapError(f"{amc_path}: line {number}: {words[0]!r} before the first frame number")
        name = words[0]
        if name not in expected:
            raise MocapError(
                f"{amc_path}: line {number}: frame {len(frames) + 1}: unknown bone {name!r} (not in {skeleton.path})"
            )
        if name in current:
            raise MocapError(f"{amc_path}: line {number}: frame {len(frames) + 1}: bone {name!r} appears twice")
        current[name] = _floats(amc_path, number, words[1:], expected[name], f"frame {len(frames) + 1}: {name}")
    close(len(lines))
    if not frames:
        raise MocapError(f"{amc_path}: line {len(lines)}: no frames")
    positions = _forward_kinematics(skeleton, frames, to_rad)
    return SkeletonMotion(
        joint_names=tuple(b.name for b in skeleton.bones),
        parents=tuple(
            -1 if b.parent is None else [x.name for x in skeleton.bones].index(b.parent) for b in skeleton.bones
        ),
        positions=file_to_world(positions * skeleton.unit_m),
        fps=float(fps),
        source=str(amc_path),
    )


def _forward_kinematics(skeleton: AsfSkeleton, frames: list[dict[str, np.ndarray]], to_rad: float) -> np.ndarray:
    """Bone end points ``(N, B, 3)`` in file units and axes."""
    n = len(frames)
    index = {b.name: i for i, b in enumerate(skeleton.bones)}
    world_r = np.empty((len(skeleton.bones), n, 3, 3))
    world_x = np.empty((len(skeleton.bones), n, 3))
    for i, bone in enumerate(skeleton.bones):
        c = _euler_columns(bone.axis_order, bone.axis_angles * to_rad)
        if bone.name == "root":
            values = np.stack([f["root"] for f in frames])
            order = skeleton.root_order
            rot_order = "".join(d[1] for d in order if d.startswith("r"))
            rot = values[:, [order.index(f"r{a}") for a in rot_order]] * to_rad
            m = _euler_columns(rot_order, rot)
            world_r[i] = c @ m @ c.T
            world_x[i] = values[:, [order.index(t) for t in ("tx", "ty", "tz")]] + bone.position
            continue
        p = index[bone.parent]  # type: ignore[index]  # only the root has no parent, handled above
        if bone.dofs:
            angles = np.stack([f[bone.name] for f in frames]) * to_rad
            m = _euler_columns("".join(d[1] for d in bone.dofs), angles)
            local = c @ m @ c.T
        else:
            local = np.broadcast_to(np.eye(3), (n, 3, 3))
        world_r[i] = world_r[p] @ local
        world_x[i] = world_x[p] + bone.length * (world_r[i] @ bone.direction)
    return np.transpose(world_x, (1, 0, 2))
