"""A skeleton's joint positions over time, in the workbench's world frame.

Both motion-capture readers (BVH, ASF/AMC) and the built-in dancer produce a
:class:`SkeletonMotion`.  The world frame is Drake's: right-handed, ``z`` up, in
metres.  Motion-capture files are ``Y``-up; the readers map a file point
``(X, Y, Z)`` to the world point ``(Z, X, Y)`` (a cyclic permutation, so handedness
is kept): a dancer facing the file's ``+Z`` faces world ``+x``, their left is world
``+y`` and up is world ``+z``.

This module also holds the elementary rotation matrices both readers use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import MocapError

__all__ = [
    "SkeletonMotion",
    "axis_rotations",
    "euler_rotations",
    "file_to_world",
    "CMU_UNIT_M",
]

#: metres per CMU motion-capture length unit: (1 / 0.45) inch, i.e. (1/0.45) * 2.54 / 100.
CMU_UNIT_M = (1.0 / 0.45) * 2.54 / 100.0

# world = _FILE_TO_WORLD @ file, for Y-up files: (X, Y, Z) -> (Z, X, Y).
_FILE_TO_WORLD = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def file_to_world(points: np.ndarray) -> np.ndarray:
    """Map Y-up file coordinates ``(..., 3)`` to world (z-up) coordinates ``(..., 3)``."""
    return np.asarray(points, dtype=float) @ _FILE_TO_WORLD.T


def axis_rotations(axis: str, angles_rad: np.ndarray) -> np.ndarray:
    """Rotation matrices about a coordinate axis, shape ``angles.shape + (3, 3)``.

    ``R_x(a) = [[1,0,0],[0,c,-s],[0,s,c]]`` and its cyclic analogues (column vectors,
    active rotation by ``a`` radians about the positive axis).
    """
    a = np.asarray(angles_rad, dtype=float)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    axis = axis.lower()
    if axis == "x":
        rows = [[one, zero, zero], [zero, c, -s], [zero, s, c]]
    elif axis == "y":
        rows = [[c, zero, s], [zero, one, zero], [-s, zero, c]]
    elif axis == "z":
        rows = [[c, -s, zero], [s, c, zero], [zero, zero, one]]
    else:
        raise ValueError(f"rotation axis must be x, y or z, got {axis!r}")
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def euler_rotations(order: str, angles_deg: np.ndarray) -> np.ndarray:
    """``R = R_order[0](a_0) @ R_order[1](a_1) @ R_order[2](a_2)``, angles in degrees.

    ``angles_deg`` has shape ``(..., len(order))``; the result ``(..., 3, 3)``.  This
    is BVH's convention (channels listed left to right compose left to right).
    """
    angles = np.deg2rad(np.asarray(angles_deg, dtype=float))
    result = np.broadcast_to(np.eye(3), angles.shape[:-1] + (3, 3)).copy()
    for k, axis in enumerate(order):
        result = result @ axis_rotations(axis, angles[..., k])
    return result


@dataclass(frozen=True)
class SkeletonMotion:
    """Joint positions of one skeleton over ``N`` frames.

    Attributes:
        joint_names: ``J`` unique names, parents before children.
        parents: ``J`` parent indices (``-1`` for the root).
        positions: world positions, shape ``(N, J, 3)``, metres, z up.
        fps: frames per second (Hz).
        source: where the motion came from (a path or ``"builtin"``).
    """

    joint_names: tuple[str, ...]
    parents: tuple[int, ...]
    positions: np.ndarray
    fps: float
    source: str

    def __post_init__(self) -> None:
        positions = np.asarray(self.positions, dtype=float)
        if positions.ndim != 3 or positions.shape[2] != 3:
            raise MocapError(f"{self.source}: positions must have shape (frames, joints, 3), got {positions.shape}")
        if positions.shape[1] != len(self.joint_names) or len(self.parents) != len(self.joint_names):
            raise MocapError(
                f"{self.source}: {len(self.joint_names)} joint names, {len(self.parents)} parents, "
                f"{positions.shape[1]} joints in positions"
            )
        if len(set(self.joint_names)) != len(self.joint_names):
            raise MocapError(f"{self.source}: joint names are not unique")
        for j, p in enumerate(self.parents):
            if not -1 <= p < j:
                raise MocapError(f"{self.source}: joint {self.joint_names[j]!r} has parent index {p}, must precede it")
        if positions.shape[0] < 1:
            raise MocapError(f"{self.source}: motion has no frames")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise MocapError(f"{self.source}: frame rate must be positive and finite, got {self.fps}")
        object.__setattr__(self, "positions", positions)

    @property
    def frames(self) -> int:
        return int(self.positions.shape[0])

    @property
    def times(self) -> np.ndarray:
        """Frame times ``t_k = k / fps``, shape ``(N,)``, seconds."""
        return np.arange(self.frames) / self.fps

    def index(self, name: str) -> int:
        """Index of joint ``name``; :class:`MocapError` naming the source when unknown."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise MocapError(f"{self.source}: no joint named {name!r}") from None

    def bones(self) -> tuple[tuple[int, int], ...]:
        """``(parent, child)`` index pairs, one per non-root joint."""
        return tuple((p, j) for j, p in enumerate(self.parents) if p >= 0)

    def without_first_frame(self) -> SkeletonMotion:
        """The same motion minus frame 0 (CMU BVH conversions prepend a T-pose there)."""
        if self.frames < 2:
            raise MocapError(f"{self.source}: cannot drop the first of {self.frames} frame(s)")
        return SkeletonMotion(self.joint_names, self.parents, self.positions[1:], self.fps, self.source)
