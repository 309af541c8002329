"""Steepest descent with an Armijo line search on the costate gradient: the paper's solver, as baseline.

Each iteration (section 2.2.2, the method behind Fig. 6):

1. forward pass and costates at ``z = (u, theta, c)`` (:class:`~workbench.optim.costate.CostateSolver`),
   giving the discrete gradient ``g = dJ/dz``;
2. the steepest-descent direction in the L2 metric, ``d = -M^-1 g`` with ``M`` the
   quadrature weights for ``u`` and a nonparametric ``v`` and 1 for ``theta``, ``c``
   (:meth:`CostateSolver.metric`): the function-space gradient of Theorem 2.1, so the
   iteration count does not grow with the knot count;
3. projected Armijo backtracking: ``z(a) = P(z + a d)`` (``P`` clips onto
   ``v_min <= theta <= v_max`` and the input bounds) is accepted at the first
   ``a = a_0 s^i`` with ``J(z(a)) <= J(z) + sigma g^T (z(a) - z)``.  A trial whose
   forward pass fails (Newton diverges) or, for a polynomial warp, whose
   ``B theta`` leaves ``[v_min, v_max]``, counts as rejected.

The first trial step ``a_0`` is ``J / ||g||^2`` on the first iteration (where the
linear model reaches zero cost) and the Barzilai-Borwein step
``s^T M s / s^T y`` afterwards (``step_rule="bb"``; ``"previous"`` reuses twice the
last accepted step).  The direction is always the steepest one and every accepted
step lowers the cost (monotone Armijo), so this is steepest descent; BB only
picks where the backtracking starts.

Stops when the projected gradient norm falls to ``tolerance`` times its initial
value (``status="converged"``: the FONC residual of :func:`~workbench.optim.costate.fonc_residual`
measured from this run's initial guess), or at ``max_iterations``, ``time_limit``,
a cost decrease below ``cost_tolerance`` (``"stalled"``) or a failed line search.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from workbench.errors import InputError, SolverError
from workbench.optim.costate import CostateGradient, CostateSolver, Point, Trajectory, initial_point
from workbench.optim.problem import TrackingProblem
from workbench.optim.solution import InitialGuess, TrackingSolution

__all__ = ["DescentResult", "descend", "STATUSES"]

STATUSES = ("converged", "max_iterations", "time_limit", "stalled", "line_search_failed")


@dataclass
class DescentResult:
    """What :func:`descend` returns.

    Fields:
        status: one of :data:`STATUSES`; success: ``status == "converged"``.
        iterations: accepted steps.
        cost_history: cost before the first and after each accepted step (iterations + 1,).
        time_history: wall seconds since the start at each entry of ``cost_history``.
        gradient_norm_history: projected L2 gradient norm at each entry.
        u (N, m), theta (nθ,), c (nc,) or None: the final point.
        x (N, n), t (N,) system time [s], v (N,): the final trajectory.
        cost, cost_terms, initial_cost: final and initial cost (5)/(34)/(7).
        residual: final projected gradient norm / initial (the FONC residual).
        initial_gradient_norm: the denominator of ``residual``.
        forward_passes: forward simulations (including rejected trials); gradients: backward passes.
        seconds: wall time of the whole run; message: a human-readable reason for stopping.
    """

    status: str
    iterations: int
    cost_history: list
    time_history: list
    gradient_norm_history: list
    u: np.ndarray
    theta: np.ndarray
    c: np.ndarray | None
    x: np.ndarray
    t: np.ndarray
    v: np.ndarray
    cost: float
    cost_terms: dict
    initial_cost: float
    residual: float
    initial_gradient_norm: float
    forward_passes: int
    gradients: int
    seconds: float
    message: str
    trajectory: Trajectory | None = field(default=None, repr=False)

    @property
    def success(self) -> bool:
        return self.status == "converged"

    def summary(self) -> dict:
        """The scalar facts, JSON-ready."""
        return {
            "solver": "descent",
            "status": self.status,
            "success": self.success,
            "iterations": int(self.iterations),
            "cost": float(self.cost),
            "cost_terms": {k: float(v) for k, v in self.cost_terms.items()},
            "initial_cost": float(self.initial_cost),
            "fonc_residual": float(self.residual),
            "forward_passes": int(self.forward_passes),
            "gradients": int(self.gradients),
            "solve_seconds": float(self.seconds),
            "message": self.message,
        }

    def as_tracking_solution(self, problem: TrackingProblem) -> TrackingSolution:
        """The result as a :class:`TrackingSolution` (``solver="descent"``), for code that compares solvers.

        ``max_constraint_violation`` is the largest bound violation of ``v`` and ``u``
        on the knots; the trapezoid defects hold to the Newton tolerance by construction.
        """
        traj = self.trajectory
        violation = max(0.0, float(np.max(problem.v_min - self.v)))
        if problem.v_max is not None:
            violation = max(violation, float(np.max(self.v - problem.v_max)))
        if problem.u_min is not None and self.u.size:
            violation = max(violation, float(np.max(problem.u_min - self.u)))
        if problem.u_max is not None and self.u.size:
            violation = max(violation, float(np.max(self.u - problem.u_max)))
        return TrackingSolution(
            tau=problem.tau,
            x=self.x,
            u=self.u,
            v=self.v,
            w=self.t,
            theta=self.theta,
            c=self.c,
            y=traj.y,
            target=traj.target,
            cost=self.cost,
            cost_terms=dict(self.cost_terms),
            initial_cost=self.initial_cost,
            solver="descent",
            success=self.success,
            status=self.status,
            message=self.message,
            iterations=self.iterations,
            solve_seconds=self.seconds,
            cost_history=list(self.cost_history),
            max_constraint_violation=violation,
            fonc_residual=self.residual,
        )


class _Packing:
    """Point <-> flat vector, and the L2 metric as a flat diagonal."""

    def __init__(self, solver: CostateSolver, point: Point):
        self.shape_u = point.u.shape
        self.nu = point.u.size
        self.ntheta = point.theta.size
        self.has_c = point.c is not None
        M_u, M_theta = solver.metric()
        parts = [np.repeat(M_u, self.shape_u[1]), M_theta]
        if self.has_c:
            parts.append(np.ones(point.c.size))
        self.metric = np.concatenate(parts)

    def pack(self, point: Point) -> np.ndarray:
        parts = [point.u.ravel(), point.theta]
        if self.has_c:
            parts.append(point.c)
        return np.concatenate(parts)

    def pack_gradient(self, gradient: CostateGradient) -> np.ndarray:
        parts = [gradient.grad_u.ravel(), gradient.grad_theta]
        if self.has_c:
            parts.append(gradient.grad_c)
        return np.concatenate(parts)

    def unpack(self, z: np.ndarray) -> Point:
        u = z[: self.nu].reshape(self.shape_u)
        theta = z[self.nu : self.nu + self.ntheta]
        c = z[self.nu + self.ntheta :] if self.has_c else None
        return Point(u.copy(), theta.copy(), None if c is None else c.copy())


def descend(
    problem: TrackingProblem,
    guess: InitialGuess | None = None,
    max_iterations: int = 500,
    tolerance: float = 1e-6,
    time_limit: float | None = None,
    cost_tolerance: float = 0.0,
    armijo: float = 1e-4,
    shrink: float = 0.5,
    max_backtracks: int = 50,
    step_rule: str = "bb",
    progress: Callable[[int, float, float], None] | None = None,
) -> DescentResult:
    """Projected steepest descent from ``guess`` (default: identity warps, zero input); see the module docstring.

    ``tolerance``: stop when the projected L2 gradient norm is this fraction of its
    initial value.  ``time_limit`` [s] of wall time.  ``cost_tolerance``: stop
    (``"stalled"``) when an accepted step lowers the cost by less than this times
    ``max(1, |J|)``.  ``armijo`` = sigma in (0, 1), ``shrink`` in (0, 1).
    ``progress(iteration, cost, elapsed_seconds)`` is called after every accepted step.
    """
    if not 0 < armijo < 1:
        raise InputError(f"armijo must be in (0, 1), got {armijo}")
    if not 0 < shrink < 1:
        raise InputError(f"shrink must be in (0, 1), got {shrink}")
    if step_rule not in ("bb", "previous"):
        raise InputError(f"step_rule must be 'bb' or 'previous', got {step_rule!r}")
    if int(max_iterations) < 0:
        raise InputError(f"max_iterations must be >= 0, got {max_iterations}")
    start_clock = time.perf_counter()
    solver = CostateSolver(problem)
    point = solver.project(solver.check_point(initial_point(problem, guess)))
    if not solver.feasible(point):
        raise InputError(f"initial guess: v = B theta leaves [v_min, v_max] = [{problem.v_min}, {problem.v_max}]")
    packing = _Packing(solver, point)
    metric = packing.metric

    gradient = solver.gradient(point)
    forward_passes, gradients = 1, 1
    cost = gradient.cost
    g = packing.pack_gradient(gradient)
    norm = solver.norm(point, gradient)
    norm0 = norm
    costs, times, norms = [cost], [0.0], [norm]
    initial_cost = cost
    z = packing.pack(point)
    g_sq = float(g @ (g / metric))
    alpha = cost / g_sq if g_sq > 0 and cost > 0 else 1.0
    status, message = "max_iterations", f"reached max_iterations = {max_iterations}"
    iterations = 0
    if norm0 == 0.0:
        status, message = "converged", "the projected gradient vanishes at the initial guess"
    while status != "converged" and iterations < max_iterations:
        direction = -g / metric
        accepted = None
        trial_alpha = alpha
        for _ in range(max_backtracks):
            trial_point = solver.project(packing.unpack(z + trial_alpha * direction))
            if not solver.feasible(trial_point):
                trial_alpha *= shrink
                continue
            forward_passes += 1
            try:
                trajectory = solver.simulate(trial_point)
            except SolverError:
                trial_alpha *= shrink
                continue
            z_trial = packing.pack(trial_point)
            predicted = float(g @ (z_trial - z))
            # Strict decrease too: near the optimum sigma * predicted falls below the rounding of J.
            if predicted < 0 and trajectory.cost <= cost + armijo * predicted and trajectory.cost < cost:
                accepted = (trial_point, trajectory, z_trial)
                break
            trial_alpha *= shrink
        if accepted is None:
            status = "line_search_failed"
            message = f"no Armijo decrease after {max_backtracks} backtracks (step down to {trial_alpha:.3g})"
            break
        trial_point, trajectory, z_trial = accepted
        new_gradient = solver.gradient(trial_point, trajectory)
        gradients += 1
        g_new = packing.pack_gradient(new_gradient)
        s, y = z_trial - z, g_new - g
        decrease = cost - trajectory.cost
        point, gradient, z, g, cost = trial_point, new_gradient, z_trial, g_new, trajectory.cost
        iterations += 1
        norm = solver.norm(point, gradient)
        elapsed = time.perf_counter() - start_clock
        costs.append(cost)
        times.append(elapsed)
        norms.append(norm)
        if progress is not None:
            progress(iterations, cost, elapsed)
        sy = float(s @ y)
        if step_rule == "bb" and sy > 0:
            alpha = float(s @ (metric * s)) / sy
        else:
            alpha = 2.0 * trial_alpha
        if norm <= tolerance * norm0:
            status, message = "converged", f"projected gradient norm {norm:.3g} <= {tolerance:g} x initial {norm0:.3g}"
        elif decrease <= cost_tolerance * max(1.0, abs(cost)):
            status, message = "stalled", f"cost decrease {decrease:.3g} below cost_tolerance"
            break
        elif time_limit is not None and elapsed >= time_limit:
            status, message = "time_limit", f"time limit {time_limit} s reached"
            break
    traj = gradient.trajectory
    return DescentResult(
        status=status,
        iterations=iterations,
        cost_history=costs,
        time_history=times,
        gradient_norm_history=norms,
        u=point.u,
        theta=point.theta,
        c=point.c,
        x=traj.x,
        t=traj.t,
        v=traj.v,
        cost=cost,
        cost_terms=traj.cost_terms,
        initial_cost=initial_cost,
        residual=norm / norm0 if norm0 > 0 else 0.0,
        initial_gradient_norm=norm0,
        forward_passes=forward_passes,
        gradients=gradients,
        seconds=time.perf_counter() - start_clock,
        message=message,
        trajectory=traj,
    )
