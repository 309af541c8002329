"""What a study reports of the referee: the three re-simulations of an answer, the warning line, the answer as data.

:func:`referee_report` runs, on one answer (a :class:`~workbench.optim.solution.TrackingSolution`
of a :class:`~workbench.optim.problem.TrackingProblem`), the open-loop, windowed and closed-loop
re-simulations of :mod:`workbench.referee.resimulation` and the closed loop from a perturbed start;
for the marionette also on plants whose strings' ``k1`` is off by +-5 %.  It returns the summary
keys the Drake-referee issue names: ``resim_open_loop``, ``resim_windowed``, ``resim_closed_loop``,
``resim_closed_loop_perturbed`` (the marionette: ``resim_closed_loop_k1_plus_5pct``,
``resim_closed_loop_k1_minus_5pct`` too), each with ``cost``, ``cost_relative_error``
(``|cost - reported| / |reported|``, the issue's definition), ``rms_drift``, ``max_drift``
(``drift_unit``: metres of the marionette's points, output units elsewhere), ``tracking_error``,
the integrator and its accuracy; ``growth_rate`` and ``feedback_ratio``; ``interpolation``.
:func:`refereed` is that plus the verdict (``faithfulness_warning``, printed) and ``referee_seconds``:
what a study calls once per answer.

**Scales** (every system; the marionette is judged in metres and by the issue's relative cost):

* ``cost_scale``: the tracking cost of the best *constant* output, ``tracking_scale int (s - s_m)' Q
  (s - s_m) dtau`` with ``s`` the answer's (warped) target on the knots and ``s_m`` its mean (trapezoid
  weights): what tracking the reference's variation is worth, independent of the answer and of where the
  output's origin is.  Every entry has ``cost_absolute_error = |cost - reported|`` and
  ``cost_scaled_error = cost_absolute_error / max(|reported|, cost_scale)``.  Why: an answer that tracks
  almost exactly reports a cost near zero (Example 2.1: 2.1e-6), and a relative error against it measures
  the quadrature and the integrator, not the answer (ex21's quick open loop: 24 % of 2.1e-6 is 5e-7,
  against a cost scale of 2.4).  Where the reported cost is at least the scale, the scaled error is the
  relative error.  Where it is well below, the cost bar is lenient (the same absolute error is a smaller
  fraction of the scale), and the drift bars below, relative to the output's variation, are the test: a
  simulated motion whose error energy is several times the reported one drifts by a visible fraction of
  the output.
* ``output_scale``: the RMS of the answer's outputs about their mean over the knots (per point for the
  marionette, per coordinate elsewhere; 0 variation: the outputs' RMS; all zero: 1); every entry has
  ``rms_drift_relative`` and ``max_drift_relative``, the drifts over it.

**The servo** of the closed loop, for systems other than the marionette (whose weights are the
re-simulation's defaults): the time-varying LQR of :func:`~workbench.referee.resimulation.tvlqr_gains`
with the state weight through the output and the input weight :func:`servo_input_weight`, the problem's
``R_u`` raised to Bryson's floor where it is a mere regulariser (``lqr_input_weight`` states it).

**The perturbed start**: for the marionette
:func:`~workbench.referee.marionette_referee.marionette_start_perturbation` (1 cm on each handle, 0.01 rad
on each rod joint, seeded).  For other systems each state is moved by 1 % (:data:`PERTURBATION_FRACTION`)
of its largest magnitude along the answer (floor 1e-3 in the state's unit), with random signs (seeded by
``perturbation_seed``); the entry states the offset (``start_offset``).  That is the marionette's
perturbation in relative terms (1 cm is 2 % of the puppet's height), needs no unit and is far outside
the integrator's tolerance, so it tests the feedback, not the integration.  It is larger than 1 % of the
motion for a state with a large offset (a time-like state, an angle about pi), and the output drift it
causes at ``tau = 0`` is the perturbation itself: so the perturbed run is held to the closed loop's drift
bar (5 %), not the windowed one's (1 %); what it tests is that feedback brings the motion back without
large inputs and without raising the cost.  Without inputs (the signal generator) or with inputs pinned
(``u_min = u_max``, Example 3.1) there is no feedback: the "closed loop" is the open loop (``note`` says
so) and the perturbed run shows how the system carries an error in its start (the signal generator keeps
it as an offset, a damped pendulum lets it fade).

:func:`faithfulness_warning` is the one line a study prints when a re-simulation misses the bars:
:data:`THRESHOLDS` (the faithful-marionette issue's, metres and relative cost) for the marionette,
:data:`RELATIVE_THRESHOLDS` (scaled cost, drift relative to ``output_scale``, feedback ratio) for every
other system.  The open loop is never judged (a faithful answer of an unstable motion drifts).
:func:`save_answers` writes the answers as data (``solution.npz``) so that anyone can re-simulate them
with their own tools.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from workbench.optim.problem import TrackingProblem
from workbench.optim.solution import TrackingSolution
from workbench.referee.resimulation import (
    _drift_groups,
    _is_marionette,
    resimulate_closed_loop,
    resimulate_open_loop,
    resimulate_windowed,
)
from workbench.referee.trajectory import INTERPOLATION, interpolation_of

# refereed, cost_scale, output_scale, servo_input_weight, RELATIVE_THRESHOLDS, PERTURBATION_FRACTION and
# SERVO_OUTPUT_FRACTION are public too, imported from this module (not listed in __all__: the package
# namespaces are generated from it by tools/gen_init.py).
__all__ = ["referee_report", "faithfulness_warning", "save_answers", "THRESHOLDS"]

#: (key, field, largest value allowed): the faithful-marionette issue's bars, for the marionette
#: (``faithfulness_warning(..., marionette=True)``).  Drift bars are metres (the marionette's points).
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

#: (key, field, largest value allowed) for every system but the marionette
#: (``faithfulness_warning(..., marionette=False)``): the same bars in relative terms.  The cost against
#: ``max(|reported cost|, cost_scale)`` (``cost_scaled_error``, not ``cost_relative_error``: a near-zero
#: reported cost is no yardstick), the drift against ``output_scale``: windowed 1 % RMS and 5 % at most
#: (the marionette's ratio of RMS to largest drift; the 9-knot damped oscillator of docs/referee.md drifts
#: 7 % of its output and is flagged, on 121 knots 0.02 % and passes), closed loop and perturbed start 5 %
#: (the start's own offset is some 1-2 % of the output); the feedback against the nominal input as for
#: the marionette.
RELATIVE_THRESHOLDS = (
    ("resim_windowed", "cost_scaled_error", 0.02),
    ("resim_windowed", "rms_drift_relative", 0.01),
    ("resim_windowed", "max_drift_relative", 0.05),
    ("resim_closed_loop", "cost_scaled_error", 0.02),
    ("resim_closed_loop", "rms_drift_relative", 0.05),
    ("resim_closed_loop", "feedback_ratio", 0.1),
    ("resim_closed_loop_perturbed", "cost_scaled_error", 0.02),
    ("resim_closed_loop_perturbed", "rms_drift_relative", 0.05),
    ("resim_closed_loop_perturbed", "feedback_ratio", 0.1),
)

#: the perturbed start of systems other than the marionette: this fraction of each state's largest magnitude.
PERTURBATION_FRACTION = 0.01
_PERTURBATION_FLOOR = 1e-3
#: the servo of systems other than the marionette: an input deviation of the answer's RMS input costs at
#: least as much as an output error of this fraction of ``output_scale`` (Bryson's rule, see
#: :func:`servo_input_weight`).
SERVO_OUTPUT_FRACTION = 0.1


def servo_input_weight(problem: TrackingProblem, solution: TrackingSolution, outputs: float | None = None):
    """The closed loop's input weight for a system other than the marionette: ``R_u``, raised to at least
    ``R_floor = lambda_max(Q) (SERVO_OUTPUT_FRACTION output_scale / u_rms)^2`` (``u_rms`` the RMS of the
    answer's inputs over the knots).  None (the re-simulation's default) without inputs or where ``u_rms``
    or ``Q`` is 0.

    ``R_u`` is the optimisation's effort weight, often a mere regulariser (the cart-pole's 1e-6 against
    ``Q`` = 1e4, ``examples/own_system.py``): as a servo's weight it asks for gains of 3e5, feedback that
    amplifies the nominal's own between-knot error (11 % of the nominal input along a faithful answer) and
    6.6 times the nominal input to take out the perturbed start, at seven times the integrator's time; with
    the floor (0.51 N^-2 s^-1 there) 0.5 % and 6 %.  The floor is unit-free: the servo spends the answer's
    own RMS input to remove an output error of 10 % of the output's variation.  It leaves every other
    study's ``R_u`` as it is (Examples 2.2, 2.4, Fig. 2: ``R_u`` is above it).
    """
    m = problem.system.num_inputs
    u = np.asarray(solution.u, float).reshape(-1, m) if m else np.zeros((0, 0))
    u_rms = float(np.sqrt(np.mean(u * u))) if u.size else 0.0
    q_max = float(np.linalg.eigvalsh(problem.Q).max()) if problem.Q.size else 0.0
    outputs = output_scale(problem, solution) if outputs is None else outputs
    if not (m and u_rms > 0 and q_max > 0 and np.isfinite(u_rms)):
        return None
    floor = q_max * (SERVO_OUTPUT_FRACTION * outputs / u_rms) ** 2
    R = np.asarray(problem.R_u, float).reshape(m, m)
    lowest = float(np.linalg.eigvalsh(R).min())
    return R if lowest >= floor else R + (floor - lowest) * np.eye(m)


def cost_scale(problem: TrackingProblem, solution: TrackingSolution) -> float:
    """The tracking cost of the best constant output: ``tracking_scale int (s - s_m)' Q (s - s_m) dtau`` on the knots.

    ``s`` is the answer's target (the reference through its output warp), ``s_m`` its trapezoid mean.
    """
    target = np.asarray(solution.target, float).reshape(problem.num_points, -1)
    weights = problem.quadrature_weights
    deviation = target - weights @ target / weights.sum()
    return float(problem.tracking_scale * np.sum(weights * np.einsum("kp,pq,kq->k", deviation, problem.Q, deviation)))


def output_scale(problem: TrackingProblem, solution: TrackingSolution) -> float:
    """RMS over the knots of the answer's outputs about their mean (per marionette point, else per coordinate)."""
    group, _ = _drift_groups(problem.system)
    y = np.asarray(solution.y, float)
    points = y.reshape(y.shape[0], -1, group)
    for values in (points - points.mean(axis=0), points):
        rms = float(np.sqrt(np.mean(np.sum(values * values, axis=2))))
        if np.isfinite(rms) and rms > 0:
            return rms
    return 1.0


def _entry(resimulation, costs: float, outputs: float, **extra) -> dict:
    entry = {**resimulation.summary(), **extra}
    error = abs(entry["cost"] - entry["reported_cost"])
    entry["cost_absolute_error"] = float(error)
    entry["cost_scaled_error"] = float(error / max(abs(entry["reported_cost"]), costs)) if error else 0.0
    entry["rms_drift_relative"] = float(entry["rms_drift"] / outputs)
    entry["max_drift_relative"] = float(entry["max_drift"] / outputs)
    return entry


def _has_feedback(problem: TrackingProblem) -> bool:
    if problem.system.num_inputs == 0:
        return False
    if problem.u_min is None or problem.u_max is None:
        return True
    return bool(np.any(np.asarray(problem.u_max, float) > np.asarray(problem.u_min, float)))


def referee_report(
    problem: TrackingProblem,
    solution: TrackingSolution,
    *,
    window: float = 0.5,
    perturbation_seed: int = 0,
    plant_checks: bool = True,
    keep_closed_loop: bool = False,
    core: bool = True,
) -> dict:
    """The re-simulations of ``solution`` as summary entries (see the module docstring); nothing raised.

    A re-simulation that fails is reported in its entry's ``message`` (with infinite drift), so a study
    always writes its summary.  ``plant_checks=False`` skips the perturbed (and the +-5 % ``k1``) runs;
    ``core=False`` runs only those (no open-loop, windowed or closed-loop entries: a study that checks the
    plant on its best answer alone, in a job of its own).
    ``keep_closed_loop`` adds ``closed_loop_states`` (not a summary entry: ``tau``, ``x`` at the knots,
    ``cost``, ``message`` of the closed loop), for a study that draws the closed-loop motion.
    """
    costs, outputs = cost_scale(problem, solution), output_scale(problem, solution)
    interpolation = interpolation_of(problem.scheme.input_interpolation)
    report: dict = {"interpolation": interpolation, "cost_scale": costs, "output_scale": outputs}

    def entry(resimulation, **extra):
        return _entry(resimulation, costs, outputs, **extra)

    marionette = _is_marionette(problem.system)
    weight = None if marionette else servo_input_weight(problem, solution, outputs)
    servo = {} if weight is None else {"input_weight": weight}
    if weight is not None:
        report["lqr_input_weight"] = np.asarray(weight, float).tolist()
    if core:
        _core_entries(report, problem, solution, window, servo, entry, keep_closed_loop)
    if not plant_checks:
        return report
    _plant_entries(report, problem, solution, perturbation_seed, servo, entry, marionette)
    return report


def _core_entries(report, problem, solution, window, servo, entry, keep_closed_loop):
    """The open-loop, windowed and closed-loop entries (and the growth and feedback rates) into ``report``."""
    open_loop = resimulate_open_loop(solution, problem)
    report["resim_open_loop"] = entry(open_loop)
    report["growth_rate"] = open_loop.growth_rate
    report["resim_windowed"] = entry(resimulate_windowed(solution, problem, window))
    if problem.system.num_inputs == 0:  # nothing to feed back (a signal generator): closed loop is open loop
        report["resim_closed_loop"] = {
            **report["resim_open_loop"],
            "kind": "closed_loop",
            "feedback_ratio": 0.0,
            "note": "the system has no inputs: no feedback, the open-loop run",
        }
        report["feedback_ratio"] = 0.0
    else:
        closed = resimulate_closed_loop(solution, problem, **servo)
        report["resim_closed_loop"] = entry(closed)
        report["feedback_ratio"] = closed.feedback_ratio
        if keep_closed_loop:
            knots = slice(None, None, int(closed.settings["subdivisions"]))
            report["closed_loop_states"] = {
                "tau": closed.tau[knots],
                "x": closed.x[knots],
                "cost": closed.cost,
                "message": closed.message,
            }
        if not _has_feedback(problem):
            report["resim_closed_loop"]["note"] = "the inputs are pinned (u_min = u_max): no feedback acts"


def _plant_entries(report, problem, solution, perturbation_seed, servo, entry, marionette):
    """The closed loop from a perturbed start and (the marionette) with the strings' ``k1`` +-5 %, into ``report``."""
    if marionette:
        from workbench.referee.marionette_referee import marionette_start_perturbation, with_string_constant

        offset = marionette_start_perturbation(perturbation_seed)
    else:
        n = problem.system.num_states
        magnitude = np.maximum(np.abs(np.asarray(solution.x, float)).max(axis=0), _PERTURBATION_FLOOR)
        signs = np.random.default_rng(perturbation_seed).choice([-1.0, 1.0], size=n)
        offset = PERTURBATION_FRACTION * magnitude * signs
    perturbed = entry(
        resimulate_closed_loop(solution, problem, start_offset=offset, **servo), start_offset=offset.tolist()
    )
    if not _has_feedback(problem):
        perturbed["note"] = "no feedback acts (no inputs, or inputs pinned): the open-loop run from the perturbed start"
    report["resim_closed_loop_perturbed"] = perturbed
    if marionette:
        for label, scale in (("plus", 1.05), ("minus", 0.95)):
            plant = with_string_constant(problem.system, scale)
            report[f"resim_closed_loop_k1_{label}_5pct"] = entry(resimulate_closed_loop(solution, problem, plant=plant))


def faithfulness_warning(report: dict, label: str = "", marionette: bool = True) -> str | None:
    """One line naming every bar the report misses, or None if it meets them all.

    The bars: :data:`THRESHOLDS` for the marionette (``marionette=True``), :data:`RELATIVE_THRESHOLDS`
    for any other system.  A missing entry is skipped; a missing or non-finite value is a miss.
    """
    misses = []
    for key, field, bar in THRESHOLDS if marionette else RELATIVE_THRESHOLDS:
        entry = report.get(key)
        if entry is None:
            continue
        value = entry.get(field)
        if value is None or not np.isfinite(value) or value > bar:
            shown = "n/a" if value is None else f"{value:.3g}"
            misses.append(f"{key.removeprefix('resim_')} {field} {shown} > {bar:g}")
    if not misses:
        return None
    prefix = f"{label}: " if label else ""
    return f"{prefix}warning: the answer is not reproduced by the system: " + "; ".join(misses)


def refereed(
    problem: TrackingProblem,
    solution: TrackingSolution,
    label: str,
    warnings: list | None = None,
    *,
    marionette: bool = False,
    stream=None,
    **options,
) -> dict:
    """:func:`referee_report` with its verdict: the report plus ``faithfulness_warning`` (the line, or None)
    and ``referee_seconds``; the line, if any, is printed to ``stream`` (default stderr) and appended to
    ``warnings``.  ``options`` go to :func:`referee_report`.  What a study calls once per answer."""
    started = time.perf_counter()
    report = referee_report(problem, solution, **options)
    line = faithfulness_warning(report, label, marionette=marionette)
    report["faithfulness_warning"] = line
    report["referee_seconds"] = time.perf_counter() - started
    if line:
        print(line, file=sys.stderr if stream is None else stream, flush=True)
        if warnings is not None:
            warnings.append(line)
    return report


def save_answers(
    path: str | Path,
    solutions: Sequence[TrackingSolution],
    labels: Sequence[str] | None = None,
    interpolation: str = INTERPOLATION,
) -> Path:
    """``solution.npz`` with, per answer ``i`` (or label): ``tau``, ``t``, ``x``, ``u``, ``v``, ``theta``, ``c``,
    ``y``, ``target``, ``cost``.

    Arrays are named ``{label}/tau`` etc. (``c`` only where there is an output warp); ``interpolation``
    names what is assumed between knots (:data:`~workbench.referee.trajectory.INTERPOLATION`, or the line
    of the answers' scheme, :func:`~workbench.referee.trajectory.interpolation_of`).
    """
    labels = list(labels) if labels is not None else [f"start_{i}" for i in range(len(solutions))]
    # Any: numpy's stubs would take an array-valued **kwargs for savez_compressed's allow_pickle flag
    arrays: dict[str, Any] = {"interpolation": np.array(interpolation)}
    for label, solution in zip(labels, solutions):
        arrays[f"{label}/tau"] = np.asarray(solution.tau, float)
        arrays[f"{label}/t"] = np.asarray(solution.w, float)
        arrays[f"{label}/x"] = np.asarray(solution.x, float)
        arrays[f"{label}/u"] = np.asarray(solution.u, float)
        arrays[f"{label}/v"] = np.asarray(solution.v, float)
        arrays[f"{label}/theta"] = np.asarray(solution.theta, float)
        arrays[f"{label}/y"] = np.asarray(solution.y, float)
        arrays[f"{label}/target"] = np.asarray(solution.target, float)
        arrays[f"{label}/cost"] = np.asarray(float(solution.cost))
        if solution.c is not None:
            arrays[f"{label}/c"] = np.asarray(solution.c, float)
    path = Path(path)
    np.savez_compressed(path, **arrays)
    return path
