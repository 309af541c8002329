"""Meshcat recordings of the marionette, saved as self-contained HTML (``Meshcat.StaticHtml``).

The figure lives in meshcat's world x-z plane (y = 0), in the body-plan convention
(:mod:`workbench.marionette.body_plan`: x to the audience's right, z up, metres); the camera looks
along ``+y`` at the figure's front.  Everything that moves is a fixed object moved by
``SetTransform`` (and, for the strings, whose length changes, a ``scale`` property), both
with ``time_in_recording``: meshcat recordings capture transforms and properties, not
``SetLine``.

Objects: ten spheres (the masses), nine rod cylinders, four string cylinders, four
handle boxes ``p1..p4`` on a control bar, optionally a translucent reference dancer
(ten points + rods, e.g. the mocap subject after output warping), and optionally a faint
ghost puppet (ten points + rods + handles, e.g. the optimiser's trajectory under a
re-simulated one).  A caption (e.g. an
acknowledgement) is put into the HTML as a small ``<div>``, because meshcat draws no text.

Never imported by the maths modules.
"""

from __future__ import annotations

import html as html_lib
from pathlib import Path

import numpy as np

from workbench.errors import DimensionError
from workbench.marionette.body_plan import NUM_POINTS, RODS, STRINGS
from workbench.systems.base import check_finite

__all__ = ["record_marionette_html", "marionette_html_from_points"]

_MASS_RADIUS = 0.014  # m
_ROD_RADIUS = 0.005
_STRING_RADIUS = 0.0015
_HANDLE_SIZE = 0.03


def _segment_pose(a3, b3):
    """Pose putting a z-aligned unit cylinder centred at the origin onto segment a-b (3-vectors); and its length."""
    from pydrake.math import RigidTransform, RotationMatrix

    axis = b3 - a3
    length = float(np.linalg.norm(axis))
    if length < 1e-12:
        return RigidTransform(RotationMatrix(), 0.5 * (a3 + b3)), 0.0
    rotation = RotationMatrix.MakeFromOneVector(axis / length, 2)
    return RigidTransform(rotation, 0.5 * (a3 + b3)), length


def _xz(points):
    """(..., 2) x-z points -> (..., 3) world points with y = 0."""
    points = np.asarray(points, float)
    out = np.zeros(points.shape[:-1] + (3,))
    out[..., 0] = points[..., 0]
    out[..., 2] = points[..., 1]
    return out


def marionette_html_from_points(
    path,
    times,
    points,
    handles,
    reference_points=None,
    caption=None,
    reference_offset=(0.0, 0.0),
    frames_per_second: float = 30.0,
    bar_height: float | None = None,
    ghost_points=None,
    ghost_handles=None,
) -> Path:
    """Write a meshcat HTML animation from point trajectories.

    Args:
        path: output ``.html`` file.
        times: (N,) s, increasing.
        points: (N, 10, 2) m, the marionette's masses ``rho_1..rho_10``.
        handles: (N, 4, 2) m, the string ends ``p1..p4``.
        reference_points: optional (N, 10, 2) m, the reference dancer, drawn translucent,
            shifted by ``reference_offset`` (2,) m (``(0, 0)`` = over the puppet).
        caption: optional text shown over the scene (HTML-escaped).
        bar_height: z of the drawn control bar (default: above the highest handle).
        ghost_points: optional (N, 10, 2) m, a second puppet drawn faint (grey, mostly transparent) where
            it is, without offset: e.g. the optimiser's trajectory under its re-simulation;
            ghost_handles: optional (N, 4, 2) m, its string ends (drawn as faint boxes).
    """
    from pydrake.geometry import Box, Cylinder, Meshcat, Rgba, Sphere
    from pydrake.math import RigidTransform

    times = check_finite("times", times).ravel()
    points = check_finite("points", points)
    handles = check_finite("handles", handles)
    N = len(times)
    if points.shape != (N, NUM_POINTS, 2):
        raise DimensionError(f"points must have shape (N, 10, 2) with N = len(times) = {N}, got {points.shape}")
    if handles.shape != (N, 4, 2):
        raise DimensionError(f"handles must have shape (N, 4, 2) with N = {N}, got {handles.shape}")
    if N > 1 and np.any(np.diff(times) <= 0):
        raise DimensionError("times must be strictly increasing")
    if reference_points is not None:
        reference_points = check_finite("reference_points", reference_points)
        if reference_points.shape != (N, NUM_POINTS, 2):
            raise DimensionError(
                f"reference_points must have shape (N, 10, 2) with N = {N}, got {reference_points.shape}"
            )
        reference_points = reference_points + np.asarray(reference_offset, float)
    if ghost_points is not None:
        ghost_points = check_finite("ghost_points", ghost_points)
        if ghost_points.shape != (N, NUM_POINTS, 2):
            raise DimensionError(f"ghost_points must have shape (N, 10, 2) with N = {N}, got {ghost_points.shape}")
    if ghost_handles is not None:
        ghost_handles = check_finite("ghost_handles", ghost_handles)
        if ghost_handles.shape != (N, 4, 2):
            raise DimensionError(f"ghost_handles must have shape (N, 4, 2) with N = {N}, got {ghost_handles.shape}")

    meshcat = Meshcat()
    meshcat.Delete()
    meshcat.SetProperty("/Grid", "visible", False)
    meshcat.SetProperty("/Axes", "visible", False)
    wood, steel, thread = Rgba(0.55, 0.33, 0.16, 1.0), Rgba(0.25, 0.25, 0.3, 1.0), Rgba(0.85, 0.1, 0.1, 1.0)
    joint_colour = Rgba(0.95, 0.75, 0.2, 1.0)
    for k in range(NUM_POINTS):
        radius = 1.8 * _MASS_RADIUS if k == 0 else _MASS_RADIUS  # m1 is the head
        meshcat.SetObject(f"/puppet/mass{k + 1}", Sphere(radius), wood if k == 0 else joint_colour)
    for r in range(len(RODS)):
        meshcat.SetObject(f"/puppet/rod{r}/unit", Cylinder(_ROD_RADIUS, 1.0), wood)
    for i in range(len(STRINGS)):
        meshcat.SetObject(f"/puppet/string{i}/unit", Cylinder(_STRING_RADIUS, 1.0), thread)
    for j in range(4):
        meshcat.SetObject(f"/bar/p{j + 1}", Box(_HANDLE_SIZE, _HANDLE_SIZE, _HANDLE_SIZE), steel)
    meshcat.SetObject("/bar/beam/unit", Cylinder(0.004, 1.0), steel)
    if reference_points is not None:
        ghost = Rgba(0.2, 0.45, 0.9, 0.35)
        for k in range(NUM_POINTS):
            meshcat.SetObject(f"/reference/point{k + 1}", Sphere(_MASS_RADIUS * (1.8 if k == 0 else 1.0)), ghost)
        for r in range(len(RODS)):
            meshcat.SetObject(f"/reference/rod{r}/unit", Cylinder(_ROD_RADIUS, 1.0), ghost)
    if ghost_points is not None:
        faint = Rgba(0.45, 0.45, 0.45, 0.25)
        for k in range(NUM_POINTS):
            meshcat.SetObject(f"/ghost/point{k + 1}", Sphere(_MASS_RADIUS * (1.8 if k == 0 else 1.2)), faint)
        for r in range(len(RODS)):
            meshcat.SetObject(f"/ghost/rod{r}/unit", Cylinder(2.2 * _ROD_RADIUS, 1.0), faint)
    if ghost_handles is not None:
        for j in range(4):
            meshcat.SetObject(
                f"/ghost/p{j + 1}", Box(_HANDLE_SIZE, _HANDLE_SIZE, _HANDLE_SIZE), Rgba(0.45, 0.45, 0.45, 0.22)
            )

    P = _xz(points)
    Hd = _xz(handles)
    Rf = _xz(reference_points) if reference_points is not None else None
    G = _xz(ghost_points) if ghost_points is not None else None
    Gh = _xz(ghost_handles) if ghost_handles is not None else None
    top = float(np.max(handles[..., 1])) + 0.05 if bar_height is None else float(bar_height)

    def place_segment(prefix, a3, b3, t):
        pose, length = _segment_pose(a3, b3)
        meshcat.SetTransform(prefix, pose, t)
        meshcat.SetProperty(prefix + "/unit", "scale", [1.0, 1.0, max(length, 1e-6)], t)

    meshcat.StartRecording(frames_per_second=frames_per_second, set_visualizations_while_recording=False)
    for n, t in enumerate(times):
        t = float(t)
        for k in range(NUM_POINTS):
            meshcat.SetTransform(f"/puppet/mass{k + 1}", RigidTransform(P[n, k]), t)
        for r, (a, b) in enumerate(RODS):
            place_segment(f"/puppet/rod{r}", P[n, a], P[n, b], t)
        for i, (k, j) in enumerate(STRINGS):
            place_segment(f"/puppet/string{i}", P[n, k], Hd[n, j], t)
        for j in range(4):
            meshcat.SetTransform(f"/bar/p{j + 1}", RigidTransform(Hd[n, j]), t)
        # the control bar: a beam through the hand handles' midpoint, drawn above the handles
        left, right = Hd[n, 0].copy(), Hd[n, 1].copy()
        left[2] = right[2] = max(top, left[2], right[2])
        place_segment("/bar/beam", left, right, t)
        if Rf is not None:
            for k in range(NUM_POINTS):
                meshcat.SetTransform(f"/reference/point{k + 1}", RigidTransform(Rf[n, k]), t)
            for r, (a, b) in enumerate(RODS):
                place_segment(f"/reference/rod{r}", Rf[n, a], Rf[n, b], t)
        if G is not None:
            for k in range(NUM_POINTS):
                meshcat.SetTransform(f"/ghost/point{k + 1}", RigidTransform(G[n, k]), t)
            for r, (a, b) in enumerate(RODS):
                place_segment(f"/ghost/rod{r}", G[n, a], G[n, b], t)
        if Gh is not None:
            for j in range(4):
                meshcat.SetTransform(f"/ghost/p{j + 1}", RigidTransform(Gh[n, j]), t)
    meshcat.StopRecording()
    meshcat.PublishRecording()

    # a frontal camera: look along +y at the middle of everything drawn
    everything = [P.reshape(-1, 3), Hd.reshape(-1, 3)] + [g.reshape(-1, 3) for g in (Rf, G, Gh) if g is not None]
    allp = np.concatenate(everything)
    centre = 0.5 * (allp.min(axis=0) + allp.max(axis=0))
    extent = float(np.max(allp.max(axis=0) - allp.min(axis=0)))
    distance = 1.25 * max(extent, 0.5)
    meshcat.SetCameraPose(centre + np.array([0.0, -distance, 0.0]), centre)

    text = meshcat.StaticHtml()
    if caption:
        div = (
            '<div id="caption" style="position:fixed;left:0;right:0;bottom:8px;text-align:center;'
            'font:14px sans-serif;color:#222;pointer-events:none;z-index:10">'
            f"{html_lib.escape(caption)}</div>"
        )
        text = text.replace("</body>", div + "\n</body>", 1) if "</body>" in text else text + div
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def record_marionette_html(
    path,
    times,
    q_traj,
    p_traj,
    reference_points=None,
    caption=None,
    system=None,
    reference_offset=(0.0, 0.0),
    frames_per_second: float = 30.0,
    ghost_q_traj=None,
    ghost_p_traj=None,
) -> Path:
    """Meshcat HTML of a marionette trajectory, simulated or optimised.

    Args:
        times: (N,) s; q_traj: (N, 11) configurations; p_traj: (N, 8) string ends.
        reference_points: optional (N, 10, 2) reference dancer (drawn translucent).
        system: the :class:`workbench.marionette.system.Marionette` whose kinematics to use (default: the project SDF).
        ghost_q_traj: optional (N, 11) configurations of a second puppet drawn faint where it is (e.g. the
            optimiser's trajectory beside its re-simulation); ghost_p_traj: optional (N, 8), its string ends.
    """
    from workbench.marionette.system import Marionette

    system = Marionette() if system is None else system
    q_traj = check_finite("q_traj", q_traj)
    p_traj = check_finite("p_traj", p_traj)
    times = np.ravel(times)
    if q_traj.shape != (len(times), 11) or p_traj.shape != (len(times), 8):
        raise DimensionError(
            f"q_traj must be (N, 11) and p_traj (N, 8) with N = {len(times)}, got {q_traj.shape}, {p_traj.shape}"
        )
    points = np.stack([system.points(q) for q in q_traj])
    ghost_points = ghost_handles = None
    if ghost_q_traj is not None:
        ghost_q_traj = check_finite("ghost_q_traj", ghost_q_traj)
        if ghost_q_traj.shape != q_traj.shape:
            raise DimensionError(f"ghost_q_traj must be (N, 11) like q_traj {q_traj.shape}, got {ghost_q_traj.shape}")
        ghost_points = np.stack([system.points(q) for q in ghost_q_traj])
    if ghost_p_traj is not None:
        ghost_p_traj = check_finite("ghost_p_traj", ghost_p_traj)
        if ghost_p_traj.shape != p_traj.shape:
            raise DimensionError(f"ghost_p_traj must be (N, 8) like p_traj {p_traj.shape}, got {ghost_p_traj.shape}")
        ghost_handles = ghost_p_traj.reshape(-1, 4, 2)
    return marionette_html_from_points(
        path,
        times,
        points,
        p_traj.reshape(-1, 4, 2),
        reference_points=reference_points,
        caption=caption,
        reference_offset=reference_offset,
        frames_per_second=frames_per_second,
        ghost_points=ghost_points,
        ghost_handles=ghost_handles,
    )
