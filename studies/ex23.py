"""Example 2.3: dynamic time warping as a special case of warped tracking.

Two sampled signals on the same uniform grid ``t_i = i dt``, ``i = 0..N-1``:

* ``y`` (the signal to be re-timed): ``y(t) = sin t + a2 sin(omega2 t)``;
* ``r`` (the reference): a time-distorted copy ``r(tau) = y(phi(tau)) + noise`` with
  ``phi(tau) = tau - beta T/(2 pi) sin(2 pi tau / T)`` (``phi(0) = 0``, ``phi(T) = T``,
  ``phi' = 1 - beta cos(2 pi tau/T) > 0``) and Gaussian noise of a fixed seed.

They are compared twice:

1. the signal-generator problem (19)-(20): ``SignalGenerator.from_samples(t, y)`` (a C2
   cubic spline through the samples) tracks ``Reference(t, r)`` with ``Q = 1`` and a small
   ``R_v``, nonparametric warp, one knot per reference sample;
2. discrete DTW (``dtaidistance.dtw``) on the raw samples.

One scale for both distances: the integral over reference time of the squared
difference, ``int_0^T (y(w(tau)) - r(tau))^2 dtau`` (seconds times signal units squared):

* ``warp_tracking_cost``: the solved problem's tracking term (trapezoid on the knots);
* ``dtw_cost_integral``: under the DTW path, every reference sample ``j`` gets weight
  ``dt`` (trapezoid weight), shared equally by the ``c_j`` signal samples the path
  matches to it: ``sum_(i,j) in path  (y_i - r_j)^2 dt_j / c_j``.
  dtaidistance's own ``dtw.distance`` is ``sqrt(sum_path (y_i - r_j)^2)``; its square
  times ``dt`` (``dtw_cost_path_sum``) counts repeated matches once each and is reported too.

Alignments: the DTW path as index pairs ``(i, j)``; the continuous warp as fractional
signal indices ``w(tau_j) / dt``.  Their disagreement at reference sample ``j`` is the
distance from ``w(tau_j)/dt`` to the interval of signal indices DTW matches to ``j`` (0
inside it); ``max_alignment_disagreement_samples`` is its maximum over ``j``.

Solver: IPOPT by default (nonparametric warp, one ``v`` per knot; similar speed to SNOPT
at 200 knots, and the faster of the two as N grows).

The warped answer is re-simulated by the referee (:mod:`workbench.referee.report`, docs/referee.md; the
signal generator has no input, so the closed loop is the open loop): ``resim_*``, ``growth_rate``,
``feedback_ratio`` at the top level, a warning line on stderr if it misses the bars; the answer as data
in ``solution.npz``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
from dtaidistance import dtw

from workbench.errors import InputError, StudyError
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.transcription import SOLVERS, Transcription
from workbench.referee.report import refereed, save_answers
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json
from workbench.systems.examples import SignalGenerator

__all__ = [
    "Ex23Config",
    "make_signals",
    "dtw_alignment",
    "dtw_integral_cost",
    "alignment_disagreement",
    "run",
    "report",
    "main",
]


@dataclass
class Ex23Config:
    """Settings (each field's help, unit and range: ``python -m studies.ex23 --help``)."""

    samples: int = field(
        default=200, metadata=option("N samples of each signal (one knot per reference sample)", minimum=10)
    )
    duration: float = field(default=4 * math.pi, metadata=option("length T of both signals", unit="s", above=0.0))
    a2: float = field(default=0.4, metadata=option("amplitude of y's second harmonic", minimum=0.0))
    omega2: float = field(default=2.7, metadata=option("frequency of y's second harmonic", unit="rad/s", minimum=0.0))
    beta: float = field(
        default=0.4,
        metadata=option("distortion depth of phi, 0 <= beta < 1 (phi then increasing)", minimum=0.0, below=1.0),
    )
    noise: float = field(
        default=0.02, metadata=option("standard deviation of the noise added to r (signal units)", minimum=0.0)
    )
    seed: int = field(default=0, metadata=option("numpy seed of the noise", minimum=0))
    R_v: float = field(
        default=1e-3,
        metadata=option("time-warp weight of (5), small so that the warp is nearly free (DTW-like)", minimum=0.0),
    )
    v_min: float = field(
        default=0.05,
        metadata=option("lower bound of v = w' (DTW allows flat steps; the warp must stay increasing)", above=0.0),
    )
    solver: str = field(default="ipopt", metadata=option("the solver of the signal-generator problem", choices=SOLVERS))
    tolerance: float = field(default=1e-8, metadata=option("optimality tolerance of the solver", above=0.0))
    max_iterations: int = field(default=1000, metadata=option("solver iterations", minimum=1))

    @classmethod
    def quick(cls) -> Ex23Config:
        return cls(samples=100)


def make_signals(config: Ex23Config):
    """``t`` (N,) [s], ``y`` (N,), ``r`` (N,) and the true distortion ``phi(t)`` (N,) [s]."""
    if not 0.0 <= config.beta < 1.0:
        raise InputError(f"beta = {config.beta}: the distortion phi is increasing only for 0 <= beta < 1")
    if config.samples < 10:
        raise InputError(f"samples = {config.samples}: need at least 10")
    T = float(config.duration)
    t = np.linspace(0.0, T, int(config.samples))

    def signal(s):
        return np.sin(s) + config.a2 * np.sin(config.omega2 * s)

    phi = t - config.beta * T / (2 * math.pi) * np.sin(2 * math.pi * t / T)
    rng = np.random.default_rng(config.seed)
    r = signal(phi) + config.noise * rng.standard_normal(t.size)
    return t, signal(t), r, phi


def dtw_alignment(y: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, float]:
    """The DTW path (L, 2) of ``(i, j)`` pairs (i into y, j into r) and dtaidistance's distance."""
    path = np.asarray(dtw.warping_path(np.asarray(y, float), np.asarray(r, float)), dtype=int)
    return path, float(dtw.distance(np.asarray(y, float), np.asarray(r, float)))


def dtw_integral_cost(y: np.ndarray, r: np.ndarray, path: np.ndarray, weights: np.ndarray) -> float:
    """``sum_(i,j) in path (y_i - r_j)^2 weights_j / c_j`` with ``c_j`` the number of pairs holding j."""
    counts = np.bincount(path[:, 1], minlength=r.size)
    squared = (y[path[:, 0]] - r[path[:, 1]]) ** 2
    return float(np.sum(squared * weights[path[:, 1]] / counts[path[:, 1]]))


def alignment_disagreement(path: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """(N_r,) distance in samples from ``indices[j]`` to ``[min i, max i]`` of the pairs ``(i, j)`` in ``path``."""
    N = indices.size
    low = np.full(N, np.inf)
    high = np.full(N, -np.inf)
    np.minimum.at(low, path[:, 1], path[:, 0])
    np.maximum.at(high, path[:, 1], path[:, 0])
    return np.maximum(0.0, np.maximum(low - indices, indices - high))


def run(config: Ex23Config, out) -> dict:
    """Solve both and re-simulate the warped answer; writes ``ex23_alignment.png``, ``solution.npz`` and
    ``summary.json`` into ``out``; returns the summary."""
    validate_config(config)
    check_output_folder(out)
    t, y, r, phi = make_signals(config)
    dt = float(t[1] - t[0])
    generator = SignalGenerator.from_samples(t, y, name="y (samples)")
    problem = TrackingProblem(
        system=generator,
        reference=Reference(t, r, name="r (distorted, noisy)"),
        x0=generator.initial_state,
        Q=1.0,
        R_v=config.R_v,
        num_knots=t.size,
        v_min=config.v_min,
    )
    transcription = Transcription(problem)
    solution = transcription.solve(
        solver=config.solver, tolerance=config.tolerance, max_iterations=config.max_iterations, record_history=False
    )
    # IPOPT's "Solved To Acceptable Level" (its acceptable tolerances, 1e-6, held for 15 iterations, not
    # `tolerance`) is a usable answer, not a converged one: the summary's solver status says which.
    if not (solution.status.usable and solution.max_constraint_violation <= 1e-6):
        raise StudyError(
            f"{config.solver} failed on the signal-generator problem: {solution.status}: {solution.message}"
        )
    if not solution.success:
        print(
            f"ex23: note: {config.solver} ended '{solution.status}', not converged to {config.tolerance:g}: "
            f"{solution.message}",
            flush=True,
        )
    start = time.perf_counter()
    path, distance = dtw_alignment(y, r)
    dtw_seconds = time.perf_counter() - start

    weights = problem.quadrature_weights
    warp_indices = solution.w / dt
    disagreement = alignment_disagreement(path, warp_indices)
    truth_indices = phi / dt
    noise_energy = float(np.sum(weights * (r - (np.sin(phi) + config.a2 * np.sin(config.omega2 * phi))) ** 2))
    y_of_w = np.ravel(generator.value(solution.w))
    # The referee (issue 15): the signal generator (19)-(20) re-simulated (DOP853); it has no input, so the
    # closed loop is the open loop and the perturbed start stays an offset.
    warnings: list[str] = []
    referee = refereed(problem, solution, "ex23", warnings)
    summary = {
        "config": asdict(config),
        "dt_seconds": dt,
        "scale": "integral over reference time of the squared difference, s * (signal units)^2",
        "warp_cost": solution.cost,
        "warp_tracking_cost": solution.cost_terms["tracking"],
        "warp_time_warp_cost": solution.cost_terms["time_warp"],
        "warp_tracking_cost_exact_signal": float(np.sum(weights * (y_of_w - r) ** 2)),
        "dtw_distance": distance,
        "dtw_cost_integral": dtw_integral_cost(y, r, path, weights),
        "dtw_cost_path_sum": distance**2 * dt,
        "dtw_path_length": int(path.shape[0]),
        "noise_energy": noise_energy,
        "dtw_alignment": path.tolist(),
        "warp_alignment_indices": warp_indices.tolist(),
        "warp_w_seconds": solution.w.tolist(),
        "max_alignment_disagreement_samples": float(disagreement.max()),
        "mean_alignment_disagreement_samples": float(disagreement.mean()),
        "max_warp_error_vs_truth_samples": float(np.max(np.abs(warp_indices - truth_indices))),
        "max_dtw_disagreement_vs_truth_samples": float(alignment_disagreement(path, truth_indices).max()),
        "solver": solution.summary(),
        "solve_seconds": solution.solve_seconds,
        "dtw_seconds": dtw_seconds,
        **referee,
        "referee_answer": "signal generator (nonparametric warp)",
        "referee_warnings": warnings,
        "solution_file": "solution.npz",
        "solution_labels": ["warp"],
    }
    cost_matrix = (y[:, None] - r[None, :]) ** 2
    from workbench.plots.examples import plot_ex23

    with study_output_dir(out, "ex23") as folder:
        plot_ex23(cost_matrix, path, warp_indices, folder / "ex23_alignment.png", truth_indices=truth_indices)
        save_answers(folder / "solution.npz", [solution], ["warp"])
        write_json(folder / "summary.json", summary)
    return summary


def report(summary: dict, out) -> str:
    return (
        f"ex23: warped tracking cost {summary['warp_tracking_cost']:.4g}, DTW (same scale) "
        f"{summary['dtw_cost_integral']:.4g}; max alignment disagreement "
        f"{summary['max_alignment_disagreement_samples']:.2f} samples; solve {summary['solve_seconds']:.1f} s "
        f"-> {out}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    return study_main("studies.ex23", Ex23Config, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
