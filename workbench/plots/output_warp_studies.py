"""Figures of the output-warping studies: Fig. 2's signals and warped plane, ex31's recovered frame.

Matplotlib (Agg) only; the maths modules never import this one.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from workbench.plots.warps import plot_affine_frames, plot_warped_grid  # noqa: E402

__all__ = ["plot_fig2_signals", "plot_fig2_plane", "plot_recovered_affine"]

_COMPONENTS = (r"$y_1$: $\theta$ [rad] / $x_1$", r"$y_2$: $\dot\theta$ [rad/s] / $x_2$")


def plot_fig2_signals(path, reference, no_warp, time_warp, joint) -> Path:
    """Three columns (no warp, time warp, time + output warp), one row per output component.

    Each panel draws, against reference time ``tau``, the reference ``r_bar`` (thin grey),
    what the system tracks there (the warped reference ``s(r_bar)``; equal to ``r_bar``
    without an output warp) and the output ``y(tau) = h(x(w(tau)))``.
    """
    fig, axes = plt.subplots(2, 3, figsize=(13, 6), sharex=True, sharey="row")
    tau = joint.tau
    columns = (("no warp", no_warp), ("time warp", time_warp), ("time + output warp", joint))
    for j, (title, sol) in enumerate(columns):
        for i in range(2):
            ax = axes[i, j]
            ax.plot(reference.times, reference.values[:, i], color="0.6", linewidth=0.8, label=r"$\bar r(\tau)$")
            if sol.c is not None:
                ax.plot(tau, sol.target[:, i], color="tab:orange", linewidth=2.0, label=r"$s(\bar r(\tau))$")
            ax.plot(tau, sol.y[:, i], color="k", linestyle="--", linewidth=1.2, label=r"$y(\tau)$")
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(_COMPONENTS[i])
            if i == 1:
                ax.set_xlabel(r"reference time $\tau$ [s]")
        axes[0, j].set_title(f"{title}: $\\xi$ = {sol.theta[0]:.3f}, J = {sol.cost:.3g}")
        axes[0, j].legend(loc="upper left", fontsize=8)
    fig.suptitle("fig2: Van der Pol output (reference) vs driven pendulum (system), before and after warping")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_fig2_plane(path, warp, joint, no_warp, r_bar) -> Path:
    """Left: the reference plane before warping (``r_bar`` and the no-warp output).
    Right: the warped grid ``s(grid)`` over the unwarped grid, ``r_bar`` thin and
    ``s(r_bar)`` bold, and the jointly warped output ``y`` dashed (paper Fig. 2, right)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
    ax = axes[0]
    ax.plot(r_bar[:, 0], r_bar[:, 1], color="tab:orange", linewidth=2.0, label=r"$\bar r$ (Van der Pol)")
    ax.plot(no_warp.y[:, 0], no_warp.y[:, 1], color="k", linestyle="--", linewidth=1.2, label="$y$ (pendulum, no warp)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(f"before warping: J = {no_warp.cost:.3g}")
    ax.legend(loc="upper left", fontsize=8)
    ax = axes[1]
    plot_warped_grid(ax, warp, joint.c, r_bar=r_bar, y=joint.y)
    ax.set_title(f"after time + output warping: J = {joint.cost:.3g}, $\\xi$ = {joint.theta[0]:.3f}")
    ax.legend(loc="upper left", fontsize=8)
    for ax in axes:
        ax.set_xlabel(r"$y_1$: $\theta$ [rad] / $x_1$")
        ax.set_ylabel(r"$y_2$: $\dot\theta$ [rad/s] / $x_2$")
        ax.grid(alpha=0.2)
    fig.suptitle("fig2: the output plane; blue = image of the Kuhn grid under the piecewise-affine warp")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_recovered_affine(path, r_bar, y, M, z, M_true, z_true, title: str) -> Path:
    """Left: ``r_bar``, the output ``y`` and the recovered ``M r_bar + z`` in the output plane.
    Right: the true and recovered frames ``z -> z + M e_i`` against the identity (Fig. 8 style)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
    ax = axes[0]
    warped = r_bar @ np.asarray(M).T + np.asarray(z)
    ax.plot(r_bar[:, 0], r_bar[:, 1], color="tab:orange", linewidth=1.0, label=r"reference $\bar r$")
    ax.plot(y[:, 0], y[:, 1], color="k", linewidth=3.0, alpha=0.4, label="system output $y$")
    ax.plot(
        warped[:, 0], warped[:, 1], color="tab:blue", linestyle="--", linewidth=1.2, label=r"recovered $M \bar r + z$"
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.set_title("output plane")
    ax = axes[1]
    # plot_affine_frames draws the lowest "cost" bold: the true frame, underneath the recovered one
    plot_affine_frames(ax, [M_true, M], [z_true, z], costs=[0.0, 1.0])
    ax.set_title("frames: dotted identity; bold true, thin recovered on top (they coincide)")
    for ax in axes:
        ax.set_xlabel(r"$y_1$: $\theta$ [rad]")
        ax.set_ylabel(r"$y_2$: $\dot\theta$ [rad/s]")
        ax.grid(alpha=0.2)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
