"""Mesh refinement: an answer put on a finer mesh as its scheme reads it, to be re-solved there.

An optimum of a discretised problem is the continuous problem's only if it survives refinement: the
same problem on a mesh twice as fine, warm-started from the answer, should end at nearly the same cost.
:func:`halved_mesh` splits every knot interval in two; :func:`warm_start` reads the answer between its
points as the referee does (:class:`~workbench.referee.trajectory.AnswerTrajectory`: for Hermite-Simpson
``u`` and ``v`` quadratic per interval, the state a cubic Hermite) and samples it on the finer problem's
points, with the inputs brought strictly inside an input-rate bound (the sub-chords of a quadratic can be
steeper than its chords; :func:`~workbench.optim.linear_rows.clip_to_rate`).
"""

from __future__ import annotations

import numpy as np

from workbench.errors import InputError
from workbench.optim.linear_rows import clip_to_rate
from workbench.optim.problem import TrackingProblem
from workbench.optim.solution import InitialGuess, TrackingSolution
from workbench.referee.trajectory import AnswerTrajectory

__all__ = ["halved_mesh", "warm_start"]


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
