"""Figures of the puppet study: Fig. 6 (cost per iteration and per second, per start), Fig. 7 (frames), Fig. 8 (affine frames)."""

from __future__ import annotations

import numpy as np

from workbench.marionette.body_plan import NUM_POINTS, RODS, STRINGS

__all__ = ["plot_cost_histories", "plot_best_frames", "plot_affine_frames_figure", "frame_index"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_cost_histories(path, results):
    """Fig. 6: the cost per iteration (left) and against the start's wall seconds (right), one curve per start, log
    scale: the descent warm-up steps (dashed, when the study ran any), the iterations on the coarse mesh (dotted,
    when the study ran that stage) and then the transcription's major iterations on its own mesh (solid).  The
    seconds are each stage's ``*_cost_history_seconds`` on the start's clock; a stage without them (or with a
    count that does not match its costs) is left out of the right panel only."""
    plt = _pyplot()
    fig, (ax, ax_time) = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for i, r in enumerate(results):
        stages = [
            (list(r.get("descent_cost_history") or []), list(r.get("descent_cost_history_seconds") or []), "--", 1.0),
            (list(r.get("coarse_cost_history") or []), list(r.get("coarse_cost_history_seconds") or []), ":", 1.4),
            (list(r.get("cost_history") or []), list(r.get("cost_history_seconds") or []), "-", 1.4),
        ]
        if sum(len(costs) for costs, *_ in stages) < 2:
            continue
        colour = f"C{i % 10}"
        offset = 0
        drawn = [stage for stage in stages if stage[0]]
        for number, (costs, seconds, style, width) in enumerate(drawn):
            last = number == len(drawn) - 1  # the start's legend entry, on its last stage drawn
            label = f"start {r['index']} ({r['kind']}): {r['final_cost']:.3f}" if last else None
            values = np.maximum(costs, 1e-12)
            ax.semilogy(offset + np.arange(len(costs)), values, style, color=colour, lw=width, label=label)
            offset += len(costs) - 1
            if len(seconds) == len(costs):
                ax_time.semilogy(seconds, values, style, color=colour, lw=width)
    parts = []
    if any(r.get("descent_cost_history") for r in results):
        parts.append("dashed: descent warm-up steps")
    if any(r.get("coarse_cost_history") for r in results):
        parts.append("dotted: on the coarse mesh")
    if parts:
        ax.set_xlabel(f"iteration ({'; '.join(parts)};\nsolid: transcription major iterations)")
    else:
        ax.set_xlabel("transcription iteration")
    ax_time.set_xlabel("seconds since the start's solve began (wall time, its worker)")
    ax.set_ylabel("cost J (eq. 34)")
    ax.set_title("Fig. 6: cost per iteration, every start")
    ax_time.set_title("cost against wall time")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def frame_index(tau: np.ndarray, fraction: float) -> int:
    """The point of ``tau`` (N,) nearest ``fraction`` of the way through its span, in time (not in points: on a
    graded mesh half the points can lie in the first 0.7 s).

    >>> frame_index(np.array([0.0, 0.1, 0.2, 1.0, 2.0]), 0.5)
    3
    """
    tau = np.asarray(tau, float)
    return int(np.argmin(np.abs(tau - (tau[0] + fraction * (tau[-1] - tau[0])))))


def plot_best_frames(path, setup, best, fractions=(0.0, 0.15, 0.3, 0.45, 0.6, 0.75, 0.9, 1.0), simulated=None):
    """Fig. 7: the best imitation at a few fractions of playback (reference) time, the warped dancer beside it.

    ``simulated`` (N, n), the states at the knots of the answer re-simulated under feedback on the referee
    (the closed loop of :mod:`workbench.referee.resimulation`): then that puppet is drawn solid and the
    optimiser's own trajectory as a faint ghost over it.  Without it, the optimiser's trajectory is drawn solid.
    """
    plt = _pyplot()
    system = setup.system
    optimised, target = np.asarray(best["x"]), best["target"].reshape(-1, NUM_POINTS, 2)
    x = optimised if simulated is None else np.asarray(simulated)
    if x.shape != optimised.shape:
        raise ValueError(f"simulated states have shape {x.shape}, the answer's {optimised.shape}")
    tau = np.asarray(best["tau"], float)
    if tau.shape != (len(x),):
        raise ValueError(f"the answer's tau has shape {tau.shape}, its states {x.shape}")
    offset = np.array([0.55, 0.0])
    # One scale for every frame, so that the frames compare.
    fig, axes = plt.subplots(1, len(fractions), figsize=(2.0 * len(fractions), 3.4), sharex=True, sharey=True)
    for ax, fraction in zip(axes, fractions):
        k = frame_index(tau, fraction)
        rho = system.points(x[k, :11])
        P = x[k, 22:30].reshape(4, 2)
        ref = target[k] + offset
        if simulated is not None:
            ghost = system.points(optimised[k, :11])
            ghost_P = optimised[k, 22:30].reshape(4, 2)
            for a, b in RODS:
                ax.plot(*ghost[[a, b]].T, color="0.5", lw=6, alpha=0.3, solid_capstyle="round")
            ax.plot(*ghost_P.T, "s", color="0.5", ms=6, alpha=0.3)
        for a, b in RODS:
            ax.plot(*rho[[a, b]].T, color="k", lw=2)
            ax.plot(*ref[[a, b]].T, color="tab:blue", lw=2, alpha=0.45)
        for i, j in STRINGS:
            ax.plot([rho[i, 0], P[j, 0]], [rho[i, 1], P[j, 1]], color="tab:red", lw=0.7)
        ax.plot(*P.T, "s", color="tab:red", ms=3)
        ax.plot(*rho.T, "o", color="k", ms=3)
        ax.set_title(f"{100 * fraction:.0f}%")
        ax.set_aspect("equal")
        ax.set_xticks([])
    axes[0].set_ylabel("z [m]")
    if simulated is None:
        title = "Fig. 7: best imitation (black, strings red) beside the output-warped dancer (blue)"
    else:
        title = (
            "Fig. 7: best answer under TVLQR feedback on the referee, Drake's multibody marionette (black, strings "
            "red),\nthe optimiser's own trajectory (faint grey), beside the output-warped dancer (blue)"
        )
    fig.suptitle(title, fontsize=10)
    if setup.acknowledgement:
        fig.text(0.5, 0.01, setup.acknowledgement, ha="center", fontsize=7)
    fig.tight_layout(rect=(0, 0.04, 1, 0.93 if simulated is not None else 0.95))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_affine_frames_figure(path, results, best):
    """Fig. 8: the affine map of every start as a frame, identity dotted, the lowest cost bold."""
    from workbench.plots.warps import plot_affine_frames

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    plot_affine_frames(
        ax,
        [np.asarray(r["M"]) for r in results],
        [np.asarray(r["z"]) for r in results],
        costs=[r["final_cost"] for r in results],
    )
    ax.set_title("Fig. 8: affine output warps of every start")
    ax.set_aspect("equal")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
