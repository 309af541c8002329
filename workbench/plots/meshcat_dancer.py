"""A meshcat animation (static HTML) of a 3-D skeleton beside its coronal projection.

Meshcat recordings capture ``SetTransform`` with time (not ``SetLine``), so bones are
cylinders and joints spheres moved by rigid transforms.  The 3-D skeleton stands at
the origin (its first-frame pelvis moved there); the projection is drawn in the
vertical plane ``x = 0`` at ``y = offset + x_planar``, so a viewer on the ``+x`` axis
sees both as an audience would (the dancer's left on the viewer's right).  The
projection's rods change length (out-of-plane motion), so they are drawn as beads.
Frames are subsampled to at most ``max_frames`` to keep the HTML small.
"""

from __future__ import annotations

import html
import os
from pathlib import Path

import numpy as np
from pydrake.geometry import Cylinder, Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform, RotationMatrix

from workbench.marionette.body_plan import POINT_NAMES, RODS
from workbench.mocap.marker_trajectory import MarkerTrajectory
from workbench.mocap.skeleton_motion import SkeletonMotion

__all__ = ["write_meshcat_html", "insert_banner"]

_BLUE, _RED, _GREY = Rgba(0.12, 0.47, 0.71, 1.0), Rgba(0.84, 0.15, 0.16, 1.0), Rgba(0.3, 0.3, 0.3, 1.0)


def _side_colour(name: str) -> Rgba:
    lower = name.lower()
    if lower.startswith(("left", "l")) and not lower.startswith(("lower",)):
        return _BLUE
    if lower.startswith(("right", "r")) and not lower.startswith("root"):
        return _RED
    return _GREY


def insert_banner(page: str, text: str) -> str:
    """Insert a fixed ``<div>`` with ``text`` right after ``<body>`` (or at the start)."""
    div = (
        '<div style="position:fixed;bottom:6px;left:8px;right:8px;z-index:10;font:12px sans-serif;'
        'color:#222;background:rgba(255,255,255,0.8);padding:3px 6px">' + html.escape(text) + "</div>"
    )
    index = page.find("<body")
    if index < 0:
        return div + page
    close = page.find(">", index)
    return page[: close + 1] + div + page[close + 1 :]


def write_meshcat_html(
    motion: SkeletonMotion,
    trajectory: MarkerTrajectory,
    path: str | os.PathLike,
    *,
    max_frames: int = 180,
    projection_offset_m: float = 1.6,
    meshcat: Meshcat | None = None,
) -> Path:
    """Record the animation and write ``StaticHtml()`` (plus the acknowledgement, if any) to ``path``."""
    path = Path(path)
    stride = max(1, int(np.ceil(motion.frames / max_frames)))
    frames = np.arange(0, motion.frames, stride)
    meshcat = meshcat or Meshcat()
    meshcat.Delete()
    centre = motion.positions[0, 0].copy()
    centre[2] = 0.0
    positions = motion.positions - centre
    bones = [(p, c) for p, c in motion.bones() if np.linalg.norm(positions[0, c] - positions[0, p]) > 1e-4]
    # a joint at its parent's place (zero-length bone) would only duplicate a sphere
    joints = [0] + [c for _, c in bones]
    for j in joints:
        meshcat.SetObject(f"skeleton/joint_{j}", Sphere(0.025), _side_colour(motion.joint_names[j]))
    for p, c in bones:
        length = float(np.linalg.norm(positions[0, c] - positions[0, p]))
        meshcat.SetObject(f"skeleton/bone_{c}", Cylinder(0.018, length), _side_colour(motion.joint_names[c]))
    beads = 3
    for i, name in enumerate(POINT_NAMES):
        meshcat.SetObject(f"projection/point_{i}", Sphere(0.035 if i == 0 else 0.025), _side_colour(name))
    for _, child in RODS:
        for b in range(beads):
            meshcat.SetObject(f"projection/rod_{child}_{b}", Sphere(0.014), _side_colour(POINT_NAMES[child]))
    camera = np.array([4.5, 0.5 * projection_offset_m, 1.3]), np.array([0.0, 0.5 * projection_offset_m, 0.9])
    meshcat.SetCameraPose(*camera)  # type: ignore[arg-type]  # pydrake's stub wants a float64 scalar type
    meshcat.StartRecording(frames_per_second=motion.fps / stride, set_visualizations_while_recording=False)
    planar = trajectory.points
    for k, f in enumerate(frames):
        t = k * stride / motion.fps
        x = positions[f]
        for j in joints:
            meshcat.SetTransform(f"skeleton/joint_{j}", RigidTransform(x[j]), t)
        for p, c in bones:
            axis = x[c] - x[p]
            rotation = RotationMatrix.MakeFromOneVector(axis, 2)
            meshcat.SetTransform(f"skeleton/bone_{c}", RigidTransform(rotation, 0.5 * (x[c] + x[p])), t)
        q = np.stack([np.zeros(len(POINT_NAMES)), projection_offset_m + planar[f, :, 0], planar[f, :, 1]], axis=1)
        q = np.nan_to_num(q, nan=-10.0)  # a missing marker is parked out of view, not at the origin
        for i in range(len(POINT_NAMES)):
            meshcat.SetTransform(f"projection/point_{i}", RigidTransform(q[i]), t)
        for parent, child in RODS:
            for b in range(beads):
                s = (b + 1) / (beads + 1)
                meshcat.SetTransform(
                    f"projection/rod_{child}_{b}", RigidTransform((1 - s) * q[parent] + s * q[child]), t
                )
    meshcat.StopRecording()
    meshcat.PublishRecording()
    page = meshcat.StaticHtml()
    label = "left: 3-D skeleton; right: its coronal projection (blue = dancer's left)"
    page = insert_banner(page, label + (" | " + trajectory.acknowledgement if trajectory.acknowledgement else ""))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(page, encoding="utf-8")
    return path
