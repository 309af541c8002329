"""What a study reports of the referee: the three re-simulations of an answer, the warning line, the answer as data.

:func:`referee_report` runs, on one answer (a :class:`~workbench.optim.solution.TrackingSolution`
of a :class:`~workbench.optim.problem.TrackingProblem`), the open-loop, windowed and closed-loop
re-simulations of :mod:`workbench.referee.resimulation`, and for the marionette the closed loop
from a perturbed start (1 cm on the handles, 0.01 rad on the joints) and on plants whose strings'
``k1`` is off by +-5 %.  It returns the summary keys the Drake-referee issue names:
``resim_open_loop``, ``resim_windowed``, ``resim_closed_loop``, ``resim_closed_loop_perturbed``,
``resim_closed_loop_k1_plus_5pct``, ``resim_closed_loop_k1_minus_5pct`` (each with ``cost``,
``cost_relative_error``, ``rms_drift``, ``max_drift``, ``tracking_error``, the integrator and its
accuracy), ``growth_rate`` and ``feedback_ratio``.

:func:`faithfulness_warning` is the one line a study prints when a re-simulation misses the
faithful-marionette issue's thresholds (:data:`THRESHOLDS`; drift thresholds in metres apply to
the marionette's points, the cost thresholds to every system).  :func:`save_answers` writes the
answers as data (``solution.npz``) so that anyone can re-simulate them with their own tools.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from workbench.optim.problem import TrackingProblem
from workbench.optim.solution import TrackingSolution
from workbench.referee.resimulation import (
    _is_marionette,
    resimulate_closed_loop,
    resimulate_open_loop,
    resimulate_windowed,
)
from workbench.referee.trajectory import INTERPOLATION

__all__ = ["referee_report", "faithfulness_warning", "save_answers", "THRESHOLDS"]

#: (key, field, largest value allowed): the faithful-marionette issue's bars.  Drift bars are metres
#: (the marionette's points); for other systems only the cost and feedback bars are checked.
THRESHOLDS = (
    ("resim_windowed", "cost_relative_error", 0.02),
    ("resim_windowed", "rms_drift", 1e-3),
    ("resim_windowed", "max_drift", 5e-3),
    ("resim_closed_loop", "cost_relative_error", 0.02),
    ("resim_closed_loop", "rms_drift", 5e-3),
    ("resim_closed_loop", "feedback_ratio", 0.1),
    ("resim_closed_loop_perturbed", "cost_relative_error", 0.02),
    ("resim_closed_loop_perturbed", "rms_drift", 5e-3),
    ("resim_closed_loop_perturbed", "feedback_ratio", 0.1),
)


def referee_report(
    problem: TrackingProblem,
    solution: TrackingSolution,
    *,
    window: float = 0.5,
    perturbation_seed: int = 0,
    plant_checks: bool = True,
) -> dict:
    """The re-simulations of ``solution`` as summary entries (see the module docstring); nothing raised.

    A re-simulation that fails is reported in its entry's ``message`` (with infinite drift), so a study
    always writes its summary.  ``plant_checks=False`` skips the perturbed and +-5 % ``k1`` runs.
    """
    report: dict = {"interpolation": INTERPOLATION}
    open_loop = resimulate_open_loop(solution, problem)
    report["resim_open_loop"] = open_loop.summary()
    report["growth_rate"] = open_loop.growth_rate
    report["resim_windowed"] = resimulate_windowed(solution, problem, window).summary()
    if problem.system.num_inputs == 0:  # nothing to feed back (a signal generator): closed loop is open loop
        report["resim_closed_loop"] = {
            **report["resim_open_loop"],
            "kind": "closed_loop",
            "feedback_ratio": 0.0,
            "message": "the system has no inputs: no feedback, the open-loop run",
        }
        report["feedback_ratio"] = 0.0
        return report
    closed = resimulate_closed_loop(solution, problem)
    report["resim_closed_loop"] = closed.summary()
    report["feedback_ratio"] = closed.feedback_ratio
    if plant_checks and _is_marionette(problem.system):
        from workbench.referee.marionette_referee import marionette_start_perturbation, with_string_constant

        offset = marionette_start_perturbation(perturbation_seed)
        report["resim_closed_loop_perturbed"] = resimulate_closed_loop(solution, problem, start_offset=offset).summary()
        for label, scale in (("plus", 1.05), ("minus", 0.95)):
            plant = with_string_constant(problem.system, scale)
            report[f"resim_closed_loop_k1_{label}_5pct"] = resimulate_closed_loop(
                solution, problem, plant=plant
            ).summary()
    elif plant_checks:
        n = problem.system.num_states
        scale = np.maximum(np.abs(np.asarray(solution.x, float)).max(axis=0), 1e-3)
        offset = 0.01 * scale * np.random.default_rng(perturbation_seed).choice([-1.0, 1.0], size=n)
        report["resim_closed_loop_perturbed"] = resimulate_closed_loop(solution, problem, start_offset=offset).summary()
    return report


def faithfulness_warning(report: dict, label: str = "", marionette: bool = True) -> str | None:
    """One line naming every threshold of :data:`THRESHOLDS` the report misses, or None if it meets them all."""
    misses = []
    for key, field, bar in THRESHOLDS:
        entry = report.get(key)
        if entry is None or (not marionette and field in ("rms_drift", "max_drift")):
            continue
        value = entry.get(field)
        if value is None or not np.isfinite(value) or value > bar:
            shown = "n/a" if value is None else f"{value:.3g}"
            misses.append(f"{key.removeprefix('resim_')} {field} {shown} > {bar:g}")
    if not misses:
        return None
    prefix = f"{label}: " if label else ""
    return f"{prefix}warning: the answer is not reproduced by the system: " + "; ".join(misses)


def save_answers(path: str | Path, solutions: Sequence[TrackingSolution], labels: Sequence[str] | None = None) -> Path:
    """``solution.npz`` with, per answer ``i`` (or label): ``tau``, ``t``, ``x``, ``u``, ``v``, ``theta``, ``c``.

    Arrays are named ``{label}/tau`` etc.; ``interpolation`` names what is assumed between knots.
    """
    labels = list(labels) if labels is not None else [f"start_{i}" for i in range(len(solutions))]
    arrays: dict[str, np.ndarray] = {"interpolation": np.array(INTERPOLATION)}
    for label, solution in zip(labels, solutions):
        arrays[f"{label}/tau"] = np.asarray(solution.tau, float)
        arrays[f"{label}/t"] = np.asarray(solution.w, float)
        arrays[f"{label}/x"] = np.asarray(solution.x, float)
        arrays[f"{label}/u"] = np.asarray(solution.u, float)
        arrays[f"{label}/v"] = np.asarray(solution.v, float)
        arrays[f"{label}/theta"] = np.asarray(solution.theta, float)
        if solution.c is not None:
            arrays[f"{label}/c"] = np.asarray(solution.c, float)
    path = Path(path)
    np.savez_compressed(path, **arrays)
    return path
