"""A PNG strip of a planar ten-point figure: snapshots side by side, plus point traces.

Drawn as an audience sees it: ``x`` to the right is the dancer's *left*; the left
limbs are blue, the right limbs red, so "left is left" can be checked by eye.
"""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from workbench.marionette.body_plan import POINT_NAMES, RODS  # noqa: E402
from workbench.mocap.marker_trajectory import MarkerTrajectory  # noqa: E402

__all__ = ["plot_strip", "rod_colour"]

_LEFT, _RIGHT, _CENTRE = "tab:blue", "tab:red", "0.25"


def rod_colour(child: int) -> str:
    """Blue for a left-limb point, red for a right-limb one, grey otherwise (by the child's name)."""
    name = POINT_NAMES[child]
    return _LEFT if name.startswith("left") else _RIGHT if name.startswith("right") else _CENTRE


def plot_strip(
    trajectory: MarkerTrajectory, path: str | os.PathLike, *, panels: int = 10, title: str | None = None
) -> Path:
    """Write ``panels`` evenly spaced snapshots (top) and the hands' and knees' heights over time (bottom)."""
    path = Path(path)
    times, points = trajectory.times, trajectory.points
    frames = np.linspace(0, trajectory.frames - 1, min(panels, trajectory.frames)).round().astype(int)
    finite = points[np.all(np.isfinite(points.reshape(len(points), -1)), axis=1)]
    span = np.nanmax(np.abs(finite[:, :, 0] - finite[:, 5:6, 0])) if finite.size else 1.0
    spacing = max(2.2 * span, 0.8)
    fig, (ax, trace) = plt.subplots(
        2, 1, figsize=(max(8.0, 1.25 * len(frames)), 7.0), gridspec_kw={"height_ratios": [3, 1.3]}
    )
    for k, f in enumerate(frames):
        shift = k * spacing - points[f, 5, 0]
        xy = points[f].copy()
        xy[:, 0] += shift
        for parent, child in RODS:
            ax.plot(
                xy[[parent, child], 0], xy[[parent, child], 1], color=rod_colour(child), lw=2.5, solid_capstyle="round"
            )
        ax.plot(xy[:, 0], xy[:, 1], "o", color="k", ms=3)
        ax.plot(xy[0, 0], xy[0, 1], "o", color="k", ms=9, mfc="w")
        ax.text(k * spacing, -0.12, f"{times[f]:.2f} s", ha="center", va="top", fontsize=8)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_aspect("equal")
    ax.set_xlim(-0.6 * spacing, (len(frames) - 0.4) * spacing)
    top = np.nanmax(finite[:, :, 1]) if finite.size else 2.0
    ax.set_ylim(-0.3, max(2.0, top + 0.1))
    ax.set_xticks([])
    ax.set_ylabel("z (m)")
    ax.set_title(
        title
        or f"{Path(trajectory.source).name}: coronal projection (blue = dancer's left, shown on the audience's right)",
        fontsize=10,
    )
    for index, style in ((1, "-"), (3, "--"), (6, ":"), (7, "-.")):
        colour = _LEFT if POINT_NAMES[index].startswith("left") else _RIGHT
        trace.plot(times, points[:, index, 1], style, color=colour, lw=1.2, label=f"{POINT_NAMES[index]} z")
    trace.set_xlabel("t (s)")
    trace.set_ylabel("height (m)")
    trace.legend(fontsize=7, ncol=4, loc="upper right")
    trace.grid(alpha=0.3)
    bottom = 0.06
    if trajectory.acknowledgement:
        fig.text(0.5, 0.012, trajectory.acknowledgement, ha="center", va="bottom", fontsize=8, style="italic")
        bottom = 0.09
    fig.tight_layout(rect=(0, bottom - 0.05, 1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
