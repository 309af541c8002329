"""Figures of the core studies ex22-ex24 (paper section 2).  Matplotlib (Agg) only; no maths module imports this.

Each function takes the study's JSON-ready numbers and a PNG path, draws, saves and closes its figure.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_ex22", "plot_ex23", "plot_ex24"]


def _save(fig, path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_ex22(rows: Sequence[dict], path) -> Path:
    """Left: optimal ``xi`` against ``omega_r`` per ``zeta``, numerical (markers) and both closed forms (lines).
    Right: ``xi / omega_r * omega0`` against ``zeta``, the two closed forms as curves over ``zeta``.

    ``rows``: dicts with ``zeta, omega0, omega_r, xi, xi_closed_form_paper, xi_closed_form_derived``.
    """
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    zetas = sorted({r["zeta"] for r in rows})
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for index, zeta in enumerate(zetas):
        chosen = sorted((r for r in rows if r["zeta"] == zeta), key=lambda r: r["omega_r"])
        color = colors[index % len(colors)]
        omega_r = np.array([r["omega_r"] for r in chosen])
        left.plot(
            omega_r, [r["xi_closed_form_derived"] for r in chosen], "-", color=color, label=rf"derived $\zeta$={zeta:g}"
        )
        left.plot(
            omega_r,
            [r["xi_closed_form_paper"] for r in chosen],
            "--",
            color=color,
            alpha=0.7,
            label=rf"paper $\zeta$={zeta:g}",
        )
        left.plot(
            omega_r, [r["xi"] for r in chosen], "o", color=color, mfc="none", ms=8, label=rf"numerical $\zeta$={zeta:g}"
        )
    left.set_xlabel(r"$\omega_r$ [rad/s]")
    left.set_ylabel(r"optimal $\xi$")
    left.set_title(r"Example 2.2: optimal linear warp $w = \xi\tau$")
    left.legend(fontsize=7, ncol=len(zetas), loc="upper center", bbox_to_anchor=(0.5, -0.15))
    left.grid(alpha=0.3)

    z = np.linspace(0.0, 0.6, 200)
    right.plot(z, 1 / np.sqrt(1 - 2 * z**2), "-", color="k", label=r"derived $1/\sqrt{1-2\zeta^2}$")
    right.plot(z, 1 / np.sqrt(1 - z**2), "--", color="k", label=r"paper $1/\sqrt{1-\zeta^2}$")
    ratio = [r["xi"] * r["omega0"] / r["omega_r"] for r in rows]
    right.plot([r["zeta"] for r in rows], ratio, "o", mfc="none", ms=8, color="C3", label="numerical (all $\\omega_r$)")
    right.set_xlabel(r"$\zeta$")
    right.set_ylabel(r"$\xi\,\omega_0/\omega_r$")
    right.set_title("normalised optimum against damping")
    right.legend(fontsize=8)
    right.grid(alpha=0.3)
    return _save(fig, path)


def plot_ex23(
    cost_matrix: np.ndarray,
    dtw_path: Sequence[Sequence[int]] | np.ndarray,
    warp_indices: np.ndarray,
    path,
    truth_indices: np.ndarray | None = None,
) -> Path:
    """Left: both alignments over the pairwise squared-difference matrix ``C[i, j] = (y_i - r_j)^2``.
    Right: the same alignments minus the identity (``i - j``), where their disagreement is visible.

    ``dtw_path``: (L, 2) index pairs (i into y, j into r); ``warp_indices``: (N_r,) ``w(tau_j)/dt``,
    the continuous warp as a fractional index into y at each reference sample j; ``truth_indices``:
    optional (N_r,) true distortion ``phi(tau_j)/dt``.
    """
    path_pairs = np.asarray(dtw_path)
    j = np.arange(len(warp_indices))
    fig, (ax, right) = plt.subplots(1, 2, figsize=(12, 5.2), gridspec_kw={"width_ratios": [1.15, 1]})
    image = ax.imshow(cost_matrix, origin="lower", aspect="auto", cmap="viridis", norm=matplotlib.colors.PowerNorm(0.4))
    fig.colorbar(image, ax=ax, label=r"$(y_i - r_j)^2$")
    ax.plot(path_pairs[:, 1], path_pairs[:, 0], "-", color="w", lw=2.5, label="DTW path (dtaidistance)")
    ax.plot(j, warp_indices, "--", color="C3", lw=1.8, label=r"signal generator $w(\tau)/\Delta t$")
    ax.set_xlabel("reference sample j")
    ax.set_ylabel("signal sample i")
    ax.set_title("Example 2.3: DTW vs the warped signal generator")
    ax.legend(loc="upper left", fontsize=8)

    right.plot(path_pairs[:, 1], path_pairs[:, 0] - path_pairs[:, 1], "-", color="k", lw=1.5, label="DTW path")
    right.plot(j, warp_indices - j, "--", color="C3", lw=1.8, label=r"signal generator $w(\tau)/\Delta t$")
    if truth_indices is not None:
        right.plot(
            j, np.asarray(truth_indices) - j, ":", color="C0", lw=1.5, label=r"true distortion $\varphi(\tau)/\Delta t$"
        )
    right.set_xlabel("reference sample j")
    right.set_ylabel("i - j [samples]")
    right.set_title("alignment minus identity")
    right.grid(alpha=0.3)
    right.legend(fontsize=8)
    return _save(fig, path)


def plot_ex24(rows: Sequence[dict], nonparametric_cost: float, path) -> Path:
    """Cost against the number of b-spline samples K (log2 axis), with the nonparametric cost as a line."""
    fig, ax = plt.subplots(figsize=(6, 4))
    K = [r["K"] for r in rows]
    ax.plot(K, [r["cost"] for r in rows], "o-", label="b-spline warp, K samples")
    ax.axhline(nonparametric_cost, color="k", ls="--", label="nonparametric warp")
    ax.set_xscale("log", base=2)
    ax.set_xticks(K)
    ax.set_xticklabels([str(k) for k in K])
    ax.set_xlabel("K (b-spline samples of v)")
    ax.set_ylabel("optimal cost J (5)")
    ax.set_title("Example 2.4: restricting the time warp to a b-spline")
    ax.grid(alpha=0.3)
    ax.legend()
    return _save(fig, path)
