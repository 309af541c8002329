"""A PNG strip of marionette frames (matplotlib), for reports and for checking a recording by eye.

Same convention as :mod:`workbench.marionette.body_plan`: x to the audience's right, z up, metres.
Never imported by the maths modules.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workbench.errors import DimensionError
from workbench.marionette.body_plan import NUM_POINTS, RODS, STRINGS
from workbench.systems.base import check_finite

__all__ = ["plot_marionette_strip"]


def plot_marionette_strip(
    path,
    times,
    points,
    handles,
    reference_points=None,
    num_frames: int = 6,
    title: str | None = None,
    frame_indices=None,
) -> Path:
    """Draw ``num_frames`` evenly spaced frames side by side and save a PNG.

    Args:
        times: (N,) s; points: (N, 10, 2) m, the masses; handles: (N, 4, 2) m, the string ends.
        reference_points: optional (N, 10, 2), drawn translucent blue behind the puppet.
        frame_indices: explicit frame indices (overrides ``num_frames``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    times = check_finite("times", times).ravel()
    points = check_finite("points", points)
    handles = check_finite("handles", handles)
    N = len(times)
    if points.shape != (N, NUM_POINTS, 2) or handles.shape != (N, 4, 2):
        raise DimensionError(
            f"points must be (N, 10, 2) and handles (N, 4, 2) with N = {N}, got {points.shape}, {handles.shape}"
        )
    if reference_points is not None:
        reference_points = check_finite("reference_points", reference_points)
        if reference_points.shape != (N, NUM_POINTS, 2):
            raise DimensionError(f"reference_points must be (N, 10, 2), got {reference_points.shape}")
    if frame_indices is None:
        frame_indices = np.unique(np.linspace(0, N - 1, max(1, num_frames)).round().astype(int))
    frame_indices = list(frame_indices)
    everything = [points.reshape(-1, 2), handles.reshape(-1, 2)]
    if reference_points is not None:
        everything.append(reference_points.reshape(-1, 2))
    allp = np.concatenate(everything)
    lo, hi = allp.min(axis=0) - 0.05, allp.max(axis=0) + 0.05
    fig, axes = plt.subplots(1, len(frame_indices), figsize=(2.2 * len(frame_indices), 3.2), squeeze=False)
    for ax, n in zip(axes[0], frame_indices):
        if reference_points is not None:
            ref = reference_points[n]
            for a, b in RODS:
                ax.plot(*ref[[a, b]].T, color="tab:blue", alpha=0.35, lw=3)
        rho, P = points[n], handles[n]
        for k, j in STRINGS:
            ax.plot([rho[k, 0], P[j, 0]], [rho[k, 1], P[j, 1]], color="tab:red", lw=0.8)
        for a, b in RODS:
            ax.plot(*rho[[a, b]].T, color="saddlebrown", lw=2)
        ax.plot(*rho.T, "o", color="goldenrod", ms=3)
        ax.plot(*rho[0], "o", color="saddlebrown", ms=8)
        ax.plot(*P.T, "s", color="0.25", ms=5)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"t = {times[n]:.2f} s", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
