"""From a motion-capture file (or a skeleton motion) to a planar ten-point reference.

``load_clip(path)`` = read (BVH, or AMC with its ASF) -> the joint map's ten points
and hips (:mod:`workbench.mocap.marker_map`) -> coronal projection
(:mod:`workbench.mocap.coronal`) -> :class:`MocapClip` (a :class:`MarkerTrajectory` that also
names the ASF an AMC was read with) with ``times = k / fps``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from workbench.errors import MocapError
from workbench.mocap.asf_amc import DEFAULT_AMC_FPS, read_amc
from workbench.mocap.bvh import read_bvh
from workbench.mocap.coronal import CoronalProjection
from workbench.mocap.marker_map import hip_positions, marker_positions
from workbench.mocap.marker_trajectory import CMU_ACKNOWLEDGEMENT, MarkerTrajectory
from workbench.mocap.skeleton_motion import SkeletonMotion

__all__ = ["load_motion", "load_clip", "project_motion", "is_cmu_clip"]


@dataclass(frozen=True)
class MocapClip(MarkerTrajectory):
    """A :class:`MarkerTrajectory` read from a file by :func:`load_clip`.

    Attributes (besides the trajectory's):
        asf: the ASF skeleton file an AMC motion was read with, as an absolute path; None for a BVH,
            which carries its own skeleton.  An AMC names bones and gives their angles; the bone lengths
            and axes are the ASF's, so another subject's ASF with the same bone names reads without
            complaint into a differently built dancer: this records which one it was.

    :meth:`resample` returns a plain :class:`MarkerTrajectory` (a window, not the clip).
    """

    asf: str | None = None


def is_cmu_clip(path: str | os.PathLike) -> bool:
    """Whether a file is CMU data: its name contains ``cmu`` or a README beside it cites mocap.cs.cmu.edu."""
    path = Path(path)
    if "cmu" in path.name.lower():
        return True
    readme = path.parent / "README.md"
    try:
        return readme.is_file() and "mocap.cs.cmu.edu" in readme.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return False


def load_motion(
    path: str | os.PathLike,
    *,
    asf: str | os.PathLike | None = None,
    fps: float | None = None,
    skip_first_frame: bool | None = None,
) -> SkeletonMotion:
    """Read ``.bvh`` (fps from the file) or ``.amc`` (needs ``asf``; ``fps`` default 120).

    ``skip_first_frame`` defaults to True for BVH (CMU conversions prepend a T-pose)
    and False for AMC.  ``fps`` given for a BVH overrides its ``Frame Time``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".bvh":
        if asf is not None:
            raise MocapError(f"{path}: a BVH file carries its own skeleton; do not pass an ASF ({asf})")
        motion = read_bvh(path, skip_first_frame=True if skip_first_frame is None else skip_first_frame)
        if fps is not None:
            motion = SkeletonMotion(motion.joint_names, motion.parents, motion.positions, float(fps), motion.source)
        return motion
    if suffix == ".amc":
        if asf is None:
            raise MocapError(f"{path}: an AMC motion needs its ASF skeleton (pass asf=...)")
        motion = read_amc(path, asf, fps=DEFAULT_AMC_FPS if fps is None else fps)
        return motion.without_first_frame() if skip_first_frame else motion
    raise MocapError(f"{path}: unknown motion-capture format {suffix!r} (expected .bvh or .amc)")


def project_motion(
    motion: SkeletonMotion,
    projection: CoronalProjection = CoronalProjection(),
    *,
    acknowledgement: str | None = None,
) -> MarkerTrajectory:
    """The ten points of ``motion`` projected on its coronal plane, as a :class:`MarkerTrajectory`."""
    points = marker_positions(motion)
    hips = hip_positions(motion)
    planar = projection.project(points, hips[:, 0], hips[:, 1], points[:, 5], motion.fps)
    return MarkerTrajectory(motion.times, planar, motion.source, acknowledgement)


def load_clip(
    path: str | os.PathLike,
    *,
    asf: str | os.PathLike | None = None,
    fps: float | None = None,
    projection: CoronalProjection = CoronalProjection(),
    skip_first_frame: bool | None = None,
    acknowledgement: str | None = "auto",
) -> MocapClip:
    """Load a clip as a planar ten-point reference.

    ``acknowledgement="auto"`` attaches the CMU line when :func:`is_cmu_clip` says so
    (for an AMC, either the AMC or its ASF); pass a string or None to choose.  The
    result's ``asf`` is the ASF file used (absolute path), None for a BVH.
    """
    motion = load_motion(path, asf=asf, fps=fps, skip_first_frame=skip_first_frame)
    if acknowledgement == "auto":
        cmu = is_cmu_clip(path) or (asf is not None and is_cmu_clip(asf))
        acknowledgement = CMU_ACKNOWLEDGEMENT if cmu else None
    trajectory = project_motion(motion, projection, acknowledgement=acknowledgement)
    return MocapClip(
        trajectory.times,
        trajectory.points,
        trajectory.source,
        trajectory.acknowledgement,
        asf=None if asf is None else str(Path(asf).resolve()),
    )
