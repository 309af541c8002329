"""Mesh refinement: an answer put on a finer mesh as its scheme reads it, to be re-solved there.

An optimum of a discretised problem is the continuous problem's only if it survives refinement: the
same problem on a mesh twice as fine, warm-started from the answer, should end at nearly the same cost.
:func:`halved_mesh` splits every knot interval in two; :func:`warm_start` reads the answer between its
points as the referee does (:class:`~workbench.referee.trajectory.AnswerTrajectory`: for Hermite-Simpson
``u`` and ``v`` quadratic per interval, the state a cubic Hermite) and samples it on the finer problem's
points, with the inputs brought strictly inside an input-rate bound (the sub-chords of a quadratic can be
steeper than its chords; :func:`~workbench.optim.linear_rows.clip_to_rate`).

Refining *everywhere* doubles the program.  :func:`local_errors` says where it is needed: each interval
of the scheme re-simulated from the answer's own state at its start
(:func:`~workbench.referee.resimulation.resimulate_intervals`), the scheme's local error being what that
interval leaves between the motion and the answer.  :func:`adapted_mesh` splits the intervals whose
error is above a tolerance into as many equal parts as the scheme's local order says bring it below:
an error ``e ~ C H^(p+1)`` of a scheme of order ``p`` falls by ``s^(p+1)`` when ``H`` is cut into
``s`` parts, so ``s = ceil((e / tol)^(1 / (p + 1)))`` (Betts, "Practical Methods for Optimal Control
Using Nonlinear Programming", 2nd ed., section 4.7, which estimates the same error by quadrature of the
collocation residual instead of by simulation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import DimensionError, InputError
from workbench.optim.linear_rows import clip_to_rate
from workbench.optim.problem import TrackingProblem
from workbench.optim.schemes import interval_ends
from workbench.optim.solution import InitialGuess, TrackingSolution
from workbench.referee.trajectory import AnswerTrajectory

__all__ = ["halved_mesh", "warm_start", "LocalErrors", "local_errors", "adapted_mesh", "WindowDrift", "window_drift"]


def halved_mesh(knots: np.ndarray) -> np.ndarray:
    """(2K-1,) the knots (K,) with every interval's midpoint added.

    >>> halved_mesh(np.array([0.0, 1.0, 3.0]))
    array([0. , 0.5, 1. , 2. , 3. ])
    """
    knots = np.asarray(knots, float).reshape(-1)
    if knots.size < 2 or np.any(np.diff(knots) <= 0):
        raise InputError(f"knots must be >= 2 strictly increasing times, got {knots.size}")
    out = np.empty(2 * knots.size - 1)
    out[0::2] = knots
    out[1::2] = 0.5 * (knots[:-1] + knots[1:])
    return out


def warm_start(solution: TrackingSolution, problem: TrackingProblem, finer: TrackingProblem) -> InitialGuess:
    """``solution`` (of ``problem``) as an :class:`InitialGuess` of ``finer`` (same span and system).

    The states, inputs and rate are read between the answer's points as its scheme reads them and sampled
    at ``finer.tau``; the output warp's ``c`` is kept; an input-rate bound of ``finer`` is met with a 2 %
    margin, forward from the answer's ``u(0)`` (which ``u_initial`` fixes).
    """
    if abs(finer.duration - problem.duration) > 1e-9 * max(1.0, problem.duration):
        raise InputError(f"the finer problem spans {finer.duration:g} s, the answer's {problem.duration:g} s")
    trajectory = AnswerTrajectory(
        solution.tau,
        solution.x,
        solution.u,
        solution.v,
        problem.system,
        input_interpolation=problem.scheme.input_interpolation,
    )
    tau = finer.tau
    u = np.asarray(trajectory.u_at(tau), float).reshape(tau.size, -1)
    v = np.asarray(trajectory.v_at(tau), float).reshape(-1)
    if finer.u_initial is not None:
        u[0] = finer.u_initial
    if finer.u_rate_max is not None:
        u = clip_to_rate(u, trajectory.t_at(tau), finer.u_rate_max)
    return InitialGuess(x=trajectory.x_nominal(tau), u=u, v=v, c=solution.c)


@dataclass(frozen=True)
class LocalErrors:
    """The scheme's local error on every interval of an answer (:func:`local_errors`).

    ``knots`` (J+1,): the intervals' ends [s of reference time]; ``errors`` (J,): at each interval's end the
    drift of the motion restarted on the answer at its start (the referee's drift: the largest of the
    marionette's points', metres, else of the output coordinates; ``unit``); ``state_errors`` (J,): the
    largest state component's drift there, and ``deltas`` (J, n) the drift itself.  The end, not a Hermite-Simpson midpoint: the end's error is what
    the next interval starts from and the motion grows (``O(H^(order+1))``), the midpoint's is the cubic's
    reading of the interval (``O(H^4)``, measured on the oscillator) and is not carried on.  ``order``: the
    scheme's; ``seconds``: the re-simulation's wall time.
    """

    knots: np.ndarray
    errors: np.ndarray
    state_errors: np.ndarray
    deltas: np.ndarray
    order: int
    unit: str
    seconds: float

    @property
    def largest(self) -> float:
        """The largest local error [``unit``]."""
        return float(np.max(self.errors))

    def above(self, tolerance: float) -> int:
        """How many intervals have a local error above ``tolerance``."""
        return int(np.count_nonzero(self.errors > tolerance))


def local_errors(solution: TrackingSolution, problem: TrackingProblem, **resimulation) -> LocalErrors:
    """Every interval of ``solution`` (of ``problem``) re-simulated from its start: the scheme's local errors.

    ``resimulation``: :func:`~workbench.referee.resimulation.resimulate_intervals`'s options (``referee``,
    ``accuracy``, ``subdivisions``, ...).  Raises the referee's :class:`~workbench.errors.SolverError` when an
    interval's simulation fails (its error is then unknown, not small).
    """
    from workbench.errors import SolverError
    from workbench.referee.resimulation import resimulate_intervals

    run = resimulate_intervals(solution, problem, **resimulation)
    if not run.completed:
        raise SolverError(f"local errors: the re-simulation of an interval failed: {run.message}")
    ends = interval_ends(problem.scheme, problem.num_points)
    errors = np.asarray(run.knot_drift, float)[ends]
    S = int(run.settings["subdivisions"])
    deltas = run.x[ends * S] - np.asarray(solution.x, float)[ends]
    state_errors = np.max(np.abs(deltas), axis=1)
    tau = np.asarray(solution.tau, float)
    return LocalErrors(
        knots=tau[np.concatenate([[0], ends])],
        errors=errors,
        state_errors=state_errors,
        deltas=deltas,
        order=int(problem.scheme.order),
        unit=run.drift_unit,
        seconds=float(run.wall_seconds),
    )


def adapted_mesh(knots, errors, tolerance: float, order: int, max_split: int = 4) -> np.ndarray:
    """The mesh ``knots`` (J+1,) with every interval whose local error ``errors`` (J,) exceeds ``tolerance`` cut
    into ``s = ceil((error / tolerance)^(1 / (order + 1)))`` equal parts (at most ``max_split``; the module
    docstring derives ``s``); the other intervals, and every knot, kept.

    >>> adapted_mesh([0.0, 1.0, 2.0, 3.0], [1e-6, 3e-5, 5e-4], tolerance=1e-5, order=4).tolist()
    [0.0, 1.0, 1.5, 2.0, 2.3333333333333335, 2.6666666666666665, 3.0]
    """
    knots = np.asarray(knots, float).reshape(-1)
    errors = np.asarray(errors, float).reshape(-1)
    if knots.size < 2 or np.any(np.diff(knots) <= 0):
        raise InputError(f"adapted_mesh: knots must be >= 2 strictly increasing times, got {knots.size}")
    if errors.shape != (knots.size - 1,):
        raise DimensionError(f"adapted_mesh: {errors.size} errors for {knots.size - 1} intervals")
    if not np.all(np.isfinite(errors)) or np.any(errors < 0):
        raise InputError("adapted_mesh: the local errors must be finite and >= 0")
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise InputError(f"adapted_mesh: tolerance must be > 0, got {tolerance}")
    if int(order) < 1 or int(max_split) < 1:
        raise InputError(f"adapted_mesh: order and max_split must be >= 1, got {order} and {max_split}")
    ratio = np.maximum(errors / tolerance, 1.0)
    # the small allowance keeps an interval whose error is a rounding above a power of the split from a part more
    splits = np.minimum(np.ceil(ratio ** (1.0 / (int(order) + 1)) - 1e-9), int(max_split)).astype(int)
    splits = np.maximum(splits, 1)
    pieces = [knots[:1]]
    for a, b, s in zip(knots[:-1], knots[1:], splits):
        pieces.append(np.linspace(a, b, s + 1)[1:])
    return np.concatenate(pieces)


@dataclass(frozen=True)
class WindowDrift:
    """The windowed drift predicted from the local errors (:func:`window_drift`).

    ``window_ends`` (W,): the reference time [s] at which each window of the windowed re-simulation ends;
    ``predicted`` (W,): the drift there to first order, ``sum_j C_K Phi(tau_K, tau_j) delta_j`` over the window's
    intervals, read as the referee reads a drift (the largest point's distance, or output coordinate);
    ``contributions`` (J,): each interval's own term, read the same way: its local error as the window's end
    sees it, the quantity to equidistribute.
    """

    window_ends: np.ndarray
    predicted: np.ndarray
    contributions: np.ndarray


def window_drift(
    solution: TrackingSolution, problem: TrackingProblem, local: LocalErrors, window: float | None = None
) -> WindowDrift:
    """The windowed re-simulation's drift at each window's end, predicted from the answer's local errors.

    Restarted on the answer at a window's first point, the motion's error at the end of interval ``j`` is
    the error it arrived with, carried through the interval, plus the interval's own local error
    ``delta_j``; to first order the carrying is the linearisation's transition matrix, so at the window's
    last point ``K``, ``e_K = sum_j Phi(tau_K, tau_j) delta_j`` (exact for a linear system), and the drift in
    the outputs ``C_K e_K`` (``C_K`` the output Jacobian there).  ``Phi`` is the product of the steps'
    ``expm(h (A_i + A_{i+1}) / 2)`` of ``A = v f_x`` along the answer, on the fine grid of two steps per
    point interval (as :func:`~workbench.referee.resimulation.growth_rate`), accumulated backwards from each
    window's end.  ``window``: the windowed re-simulation's (default its 0.5 s).
    """
    from scipy.linalg import expm

    from workbench.referee.resimulation import (
        DEFAULT_WINDOW,
        _distances,
        _drift_groups,
        _linearise,
        _window_starts,
        answer_trajectory,
    )

    traj = answer_trajectory(solution, problem, 2)
    tau = np.asarray(solution.tau, float)
    ends = interval_ends(problem.scheme, problem.num_points)
    same = local.knots.shape == (ends.size + 1,) and np.allclose(tau[ends], local.knots[1:], rtol=0, atol=1e-12)
    if not same or local.deltas.shape != (ends.size, problem.system.num_states):
        raise DimensionError("window_drift: the local errors are not this answer's (other knots or states)")
    A, _ = _linearise(traj, problem.system)
    starts = _window_starts(traj, DEFAULT_WINDOW if window is None else float(window))
    bounds = list(starts) + [tau.size - 1]
    group, _ = _drift_groups(problem.system)

    def drift(error):  # an output error (p,) read as the referee reads a drift
        return float(_distances(error[None], np.zeros((1, error.size)), group).max())

    S = traj.subdivisions
    _, H = problem.system.outputs(np.asarray(solution.x, float)[bounds[1:]], jacobian=True)
    contributions = np.zeros(ends.size)
    window_ends, predicted = [], []
    for w, (first, last) in enumerate(zip(bounds[:-1], bounds[1:])):
        P = np.asarray(H[w], float)  # C_K Phi(tau_K, tau_i), from i = K backwards
        total = np.zeros(P.shape[0])
        inside = {int(e): j for j, e in enumerate(ends) if first < e <= last}
        for i in range(last * S, first * S, -1):
            if i % S == 0 and i // S in inside:
                j = inside[i // S]
                term = P @ local.deltas[j]
                total += term
                contributions[j] = drift(term)
            step = traj.fine_tau[i] - traj.fine_tau[i - 1]
            P = P @ expm(0.5 * step * (A[i - 1] + A[i]))
        window_ends.append(float(tau[last]))
        predicted.append(drift(total))
    return WindowDrift(np.array(window_ends), np.array(predicted), contributions)
