"""Drawings of output warps: the warped grid over the reference plane (paper Fig. 2, right)
and affine frames against the identity (paper Fig. 8).

Matplotlib only; the maths modules never import this one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from workbench.errors import DimensionError, InputError
from workbench.warps.output import OutputWarp
from workbench.warps.piecewise_affine import PiecewiseAffineWarp

__all__ = ["plot_warped_grid", "plot_affine_frames"]


def _grid_lines(lower, upper, lines, samples):
    """Polylines (L, samples, 2) of a lines[0] x lines[1] grid of the box."""
    xs = np.linspace(lower[0], upper[0], lines[0])
    ys = np.linspace(lower[1], upper[1], lines[1])
    tx = np.linspace(lower[0], upper[0], samples)
    ty = np.linspace(lower[1], upper[1], samples)
    vertical = [np.column_stack([np.full(samples, x), ty]) for x in xs]
    horizontal = [np.column_stack([tx, np.full(samples, y)]) for y in ys]
    return np.array(vertical + horizontal)


def plot_warped_grid(
    ax,
    warp: OutputWarp,
    c,
    box: Sequence[Sequence[float]] | None = None,
    lines: Sequence[int] | None = None,
    samples_per_line: int = 40,
    r_bar=None,
    y=None,
):
    """Draw ``s_c`` of a 2-D output warp as the image of a grid, over the unwarped grid.

    Args:
        ax: matplotlib axes.
        warp, c: the warp (``output_dimension == 2``) and its parameters.
        box: ``(lower (2,), upper (2,))``; default the triangulation box of a
            :class:`PiecewiseAffineWarp` (required for other warps).
        lines: grid lines per axis; default the triangulation's vertex lines, else 11.
        samples_per_line: points per drawn line (the image of a line is a polyline
            for a piecewise-affine warp, so a few per cell suffice).
        r_bar: optional reference samples (N, 2), drawn thin, and their image ``s_c(r_bar)`` bold.
        y: optional system output (N, 2), drawn dashed.

    Returns the list of warped-grid line artists (one per grid line).
    """
    if warp.output_dimension != 2:
        raise DimensionError(f"plot_warped_grid draws 2-D warps; this warp has p = {warp.output_dimension}")
    if box is None:
        if not isinstance(warp, PiecewiseAffineWarp):
            raise InputError("plot_warped_grid needs a box for a warp without a triangulation")
        box = (warp.triangulation.lower, warp.triangulation.upper)
    if lines is None:
        lines = [n + 1 for n in warp.triangulation.cells] if isinstance(warp, PiecewiseAffineWarp) else [11, 11]
    lower, upper = np.asarray(box[0], float), np.asarray(box[1], float)
    grid = _grid_lines(lower, upper, lines, samples_per_line)
    for line in grid:
        ax.plot(line[:, 0], line[:, 1], color="0.75", linestyle=":", linewidth=0.8)
    warped = warp.apply(c, grid.reshape(-1, 2)).reshape(grid.shape)
    artists = [ax.plot(line[:, 0], line[:, 1], color="tab:blue", linewidth=1.0)[0] for line in warped]
    if r_bar is not None:
        r_bar = np.asarray(r_bar, float)
        ax.plot(r_bar[:, 0], r_bar[:, 1], color="tab:orange", linewidth=0.8, label=r"$\bar r$")
        s = warp.apply(c, r_bar)
        ax.plot(s[:, 0], s[:, 1], color="tab:orange", linewidth=2.0, label=r"$s(\bar r)$")
    if y is not None:
        y = np.asarray(y, float)
        ax.plot(y[:, 0], y[:, 1], color="k", linestyle="--", linewidth=1.2, label="$y$")
    ax.set_aspect("equal", adjustable="datalim")
    return artists


def plot_affine_frames(ax, Ms: Sequence, zs: Sequence, costs: Sequence[float] | None = None):
    """Draw each 2-D affine warp ``(M, z)`` as the frame ``z -> z + M e_1, z -> z + M e_2`` (Fig. 8).

    The identity frame is dotted; with ``costs`` the lowest-cost frame is bold.
    Returns the list of (first-axis, second-axis) artists per frame.
    """
    Ms = [np.asarray(M, float) for M in Ms]
    zs = [np.asarray(z, float) for z in zs]
    if len(Ms) != len(zs) or (costs is not None and len(costs) != len(Ms)):
        raise DimensionError("plot_affine_frames: Ms, zs (and costs) must have the same length")
    for M, z in zip(Ms, zs):
        if M.shape != (2, 2) or z.shape != (2,):
            raise DimensionError(f"plot_affine_frames draws 2-D frames; got M {M.shape}, z {z.shape}")
    best = int(np.argmin(costs)) if costs is not None else -1
    for e, colour in ((np.array([1.0, 0.0]), "tab:red"), (np.array([0.0, 1.0]), "tab:green")):
        ax.plot([0, e[0]], [0, e[1]], color=colour, linestyle=":", linewidth=1.2)
    artists = []
    for i, (M, z) in enumerate(zip(Ms, zs)):
        width = 3.0 if i == best else 1.0
        pair = tuple(
            ax.plot([z[0], z[0] + M[0, a]], [z[1], z[1] + M[1, a]], color=colour, linewidth=width)[0]
            for a, colour in ((0, "tab:red"), (1, "tab:green"))
        )
        artists.append(pair)
    ax.set_aspect("equal", adjustable="datalim")
    return artists
