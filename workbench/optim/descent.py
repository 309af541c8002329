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
a cost decrease below ``cost_tolerance`` (``"stalled"``) or a failed line search
(``"line_search_failed"``).

On a scheme other than the trapezoid (Hermite-Simpson: the costate solver is the trapezoid's discrete
adjoint and refuses it) :func:`descend` runs the same method on the program's own scheme: the forward
pass is :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.rollout` of the transcribed program, the
gradient its :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.reduced_gradient` (the scheme's discrete
costates; on the trapezoid both paths take the same steps to roundoff, tested), the metric the scheme's
quadrature weights (see ``_descend_on_program``).  :func:`descend` returns a :class:`DescentResult`, the
:class:`~workbench.optim.solution.TrackingSolution` every solver returns (its status a
:class:`~workbench.optim.status.SolveStatus`), with the descent's own counts added.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from workbench.errors import InputError, SolverError
from workbench.optim.costate import CostateGradient, CostateSolver, Point, Trajectory, initial_point
from workbench.optim.problem import TrackingProblem
from workbench.optim.schemes import TRAPEZOID, TrapezoidScheme
from workbench.optim.solution import InitialGuess, TrackingSolution
from workbench.optim.status import SolveStatus

__all__ = ["DescentResult", "descend"]


@dataclass
class DescentResult(TrackingSolution):
    """What :func:`descend` returns: a :class:`~workbench.optim.solution.TrackingSolution` (``solver="descent"``)
    with the descent's own counts.

    The common fields read as for every solver: ``status`` a :class:`~workbench.optim.status.SolveStatus`
    (``converged``, ``max_iterations``, ``time_limit``, ``stalled`` or ``line_search_failed``),
    ``iterations`` accepted steps, ``cost_history`` the cost before the first and after each accepted
    step (iterations + 1,), ``cost_history_seconds`` wall seconds since the start at each entry,
    ``w`` (N,) the system time ``t = w(tau)`` [s], ``fonc_residual`` the final projected gradient norm
    over the initial one (the FONC residual), ``solve_seconds`` the wall time of the whole run,
    ``max_constraint_violation`` the largest bound violation of ``v`` and ``u`` on the knots (the
    trapezoid defects hold to the Newton tolerance by construction).  On another scheme (the program
    path, see the module docstring) ``max_constraint_violation`` and ``violation_history`` (one entry per
    ``cost_history`` entry) are the largest violation of any of the program's constraints and bounds,
    ``F`` the residual forces, and ``trajectory`` is None.

    Fields added:
        gradient_norm_history: projected L2 gradient norm at each entry of ``cost_history``.
        initial_gradient_norm: the denominator of ``fonc_residual``.
        forward_passes: forward simulations (including rejected trials); gradients: backward passes.
        trajectory: the forward pass at the final point (the trapezoid's costate path; None otherwise).
    """

    gradient_norm_history: list = field(default_factory=list)
    initial_gradient_norm: float = float("nan")
    forward_passes: int = 0
    gradients: int = 0
    trajectory: Trajectory | None = field(default=None, repr=False)

    def summary(self) -> dict:
        """The scalar facts, JSON-ready: :meth:`TrackingSolution.summary` and the descent's counts."""
        return {**super().summary(), "forward_passes": int(self.forward_passes), "gradients": int(self.gradients)}


def _bound_violation(problem: TrackingProblem, v: np.ndarray, u: np.ndarray) -> float:
    """The largest violation of ``v_min <= v <= v_max`` and of the input bounds on the knots."""
    violation = max(0.0, float(np.max(problem.v_min - v)))
    if problem.v_max is not None:
        violation = max(violation, float(np.max(v - problem.v_max)))
    if problem.u_min is not None and u.size:
        violation = max(violation, float(np.max(problem.u_min - u)))
    if problem.u_max is not None and u.size:
        violation = max(violation, float(np.max(u - problem.u_max)))
    return violation


class _Packing:
    """Point <-> flat vector, and the L2 metric as a flat diagonal."""

    def __init__(self, solver: CostateSolver, point: Point):
        self.shape_u = point.u.shape
        self.nu = point.u.size
        self.ntheta = point.theta.size
        self.has_c = point.c is not None
        M_u, M_theta = solver.metric()
        parts = [np.repeat(M_u, self.shape_u[1]), M_theta]
        if point.c is not None:
            parts.append(np.ones(point.c.size))
        self.metric = np.concatenate(parts)

    def pack(self, point: Point) -> np.ndarray:
        parts = [point.u.ravel(), point.theta]
        if point.c is not None:
            parts.append(point.c)
        return np.concatenate(parts)

    def pack_gradient(self, gradient: CostateGradient) -> np.ndarray:
        parts = [gradient.grad_u.ravel(), gradient.grad_theta]
        if self.has_c and gradient.grad_c is not None:
            parts.append(gradient.grad_c)
        return np.concatenate(parts)

    def unpack(self, z: np.ndarray) -> Point:
        u = z[: self.nu].reshape(self.shape_u)
        theta = z[self.nu : self.nu + self.ntheta]
        c = z[self.nu + self.ntheta :] if self.has_c else None
        return Point(u.copy(), theta.copy(), None if c is None else c.copy())


def _next_step(step_rule: str, s: np.ndarray, y: np.ndarray, metric: np.ndarray, trial_alpha: float) -> float:
    """The next first trial step: Barzilai-Borwein ``s'Ms / s'y`` when asked and ``s'y > 0``, else twice the last."""
    sy = float(s @ y)
    if step_rule == "bb" and sy > 0:
        return float(s @ (metric * s)) / sy
    return 2.0 * trial_alpha


def _stopping(norm, norm0, tolerance, decrease, cost, cost_tolerance, elapsed, time_limit):
    """``(status, message)`` when the descent should stop after this step (converged, stalled, timed out), else None."""
    if norm <= tolerance * norm0:
        return SolveStatus.CONVERGED, f"projected gradient norm {norm:.3g} <= {tolerance:g} x initial {norm0:.3g}"
    if decrease <= cost_tolerance * max(1.0, abs(cost)):
        return SolveStatus.STALLED, f"cost decrease {decrease:.3g} below cost_tolerance"
    if time_limit is not None and elapsed >= time_limit:
        return SolveStatus.TIME_LIMIT, f"time limit {time_limit} s reached"
    return None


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
    # The costate path projects onto boxes only: input-rate rows (linear in u and t) go by the program's path,
    # whose trials are rolled out before the rows are checked (a trial outside them is rejected).
    if not isinstance(getattr(problem, "scheme", None) or TRAPEZOID, TrapezoidScheme) or problem.u_rate_max is not None:
        return _descend_on_program(
            problem,
            guess,
            max_iterations,
            tolerance,
            time_limit,
            cost_tolerance,
            armijo,
            shrink,
            max_backtracks,
            step_rule,
            progress,
        )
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
    status, message = SolveStatus.MAX_ITERATIONS, f"reached max_iterations = {max_iterations}"
    iterations = 0
    if norm0 == 0.0:
        status, message = SolveStatus.CONVERGED, "the projected gradient vanishes at the initial guess"
    while status is not SolveStatus.CONVERGED and iterations < max_iterations:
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
            status = SolveStatus.LINE_SEARCH_FAILED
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
        alpha = _next_step(step_rule, s, y, metric, trial_alpha)
        verdict = _stopping(norm, norm0, tolerance, decrease, cost, cost_tolerance, elapsed, time_limit)
        if verdict is not None:
            status, message = verdict
            if status is not SolveStatus.CONVERGED:
                break
    traj = gradient.trajectory
    return DescentResult(
        tau=problem.tau,
        x=traj.x,
        u=point.u,
        v=traj.v,
        w=traj.t,
        theta=point.theta,
        c=point.c,
        y=traj.y,
        target=traj.target,
        cost=cost,
        cost_terms=dict(traj.cost_terms),
        initial_cost=initial_cost,
        solver="descent",
        status=status,
        message=message,
        iterations=iterations,
        solve_seconds=time.perf_counter() - start_clock,
        cost_history=costs,
        cost_history_seconds=times,
        max_constraint_violation=_bound_violation(problem, traj.v, point.u),
        fonc_residual=norm / norm0 if norm0 > 0 else 0.0,
        gradient_norm_history=norms,
        initial_gradient_norm=norm0,
        forward_passes=forward_passes,
        gradients=gradients,
        trajectory=traj,
    )


def _descend_on_program(
    problem: TrackingProblem,
    guess: InitialGuess | None,
    max_iterations: int,
    tolerance: float,
    time_limit: float | None,
    cost_tolerance: float,
    armijo: float,
    shrink: float,
    max_backtracks: int,
    step_rule: str,
    progress: Callable[[int, float, float], None] | None,
) -> DescentResult:
    """:func:`descend` on a scheme other than the trapezoid: the same iteration on the transcribed program.

    The point is the program's controls ``w = (u, theta, c)`` (the decision vector's entries in
    ``transcription.layout``, every input and rate on the scheme's points); ``x``, ``F`` and ``t``
    follow from them by the scheme's forward pass, :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.rollout`
    (warm-started from the current point's states), so every iterate satisfies the scheme's defects and
    residuals to the rollout's Newton tolerance.  The gradient is
    :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.reduced_gradient`, ``dJ/dw`` along the
    constraints by the scheme's discrete costates (on the trapezoid, the costate solver's gradient).
    The metric is the L2 one of :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.first_order_residual`:
    the scheme's quadrature weights for ``u`` and a nonparametric ``v`` (``B = I``), the warp's
    ``parameter_metric`` for other ``theta``, 1 for ``c``.  ``P`` clips ``w`` onto the program's simple
    bounds (the input bounds, and ``v_min <= theta <= v_max`` when the warp's rate bounds are a box); a
    trial is rejected when its forward pass fails, when ``theta`` leaves the warp's general rate rows
    (``lower <= A theta <= upper``, a polynomial or b-spline warp), when the rolled-out states or
    forces leave their bounds by more than the current point does, or when the rolled-out trial leaves
    the input-rate rows (``problem.u_rate_max``: they read ``t``, which the rollout fixes).  The first trial step, the
    Barzilai-Borwein rule, Armijo's test and the stopping rules are :func:`descend`'s; the time limit is
    also checked between rejected trials, and the clock starts once the transcription is built.  ``fonc_residual`` is the projected norm's ratio to its
    initial value; ``violation_history`` and ``max_constraint_violation`` the largest violation of any
    of the program's constraints and bounds at each entry and at the end; ``trajectory`` is None.
    """
    from workbench.optim.gauss_newton import GaussNewtonSQP
    from workbench.optim.transcription import Transcription

    transcription = Transcription(problem, rollout="discrete")
    engine = GaussNewtonSQP.from_transcription(transcription)
    # The clock starts once the program is built (as the transcription's solvers are timed).
    start_clock = time.perf_counter()
    L = engine.layout
    controls = engine.control_indices
    dependent = np.setdiff1d(np.arange(engine.num_vars), controls)
    lower, upper = engine.lb[controls], engine.ub[controls]
    theta_slice = slice(L.u.size, L.u.size + L.theta.size)
    weights = np.asarray(problem.quadrature_weights, float)
    B = np.asarray(engine.B)
    if B.shape[0] == B.shape[1] and np.array_equal(B, np.eye(B.shape[0])):
        theta_metric = weights
    else:
        theta_metric = np.asarray(problem.time_warp.parameter_metric(problem.tau), float)
    metric = np.concatenate(
        [np.repeat(weights, L.u.shape[1]), theta_metric] + ([] if L.c is None else [np.ones(L.c.size)])
    )
    finite_lower, finite_upper = np.isfinite(lower), np.isfinite(upper)
    lower_or_0, upper_or_0 = np.where(finite_lower, lower, 0.0), np.where(finite_upper, upper, 0.0)

    def project(w: np.ndarray) -> np.ndarray:
        return np.clip(w, lower, upper)

    def rows_hold(w: np.ndarray) -> bool:
        if not engine.num_rows:
            return True
        values = engine.row_A @ w[theta_slice]
        return bool(np.all(values >= engine.row_lower - 1e-12) and np.all(values <= engine.row_upper + 1e-12))

    linear_rows = transcription.linear_rows  # the input-rate rows: they read t, which the rollout fixes

    def bound_violation(z: np.ndarray) -> float:
        below, above = engine.lb[dependent] - z[dependent], z[dependent] - engine.ub[dependent]
        return float(max(0.0, np.max(below, initial=0.0), np.max(above, initial=0.0)))

    def violation(z: np.ndarray) -> float:
        worst = max(float(np.max(np.abs(engine.constraints(z)), initial=0.0)), bound_violation(z))
        worst = max(worst, linear_rows.violation(z))
        if engine.num_rows:
            values = engine.row_A @ z[L.theta]
            worst = max(worst, float(np.max(engine.row_lower - values)), float(np.max(values - engine.row_upper)))
        return worst

    def projected_norm(w: np.ndarray, g: np.ndarray) -> float:
        at_lower = finite_lower & (w <= lower_or_0 + 1e-9 * (1 + np.abs(lower_or_0))) & (g > 0)
        at_upper = finite_upper & (w >= upper_or_0 - 1e-9 * (1 + np.abs(upper_or_0))) & (g < 0)
        kept = np.where(at_lower | at_upper, 0.0, g)
        return float(np.sqrt(np.sum(kept**2 / metric)))

    z = transcription.initial_vector(guess)
    w = project(z[controls])
    if not rows_hold(w):
        raise InputError(f"initial guess: v = B theta leaves [v_min, v_max] = [{problem.v_min}, {problem.v_max}]")
    z[controls] = w
    rolled = engine.rollout(z)
    if rolled is None:
        raise SolverError(
            f"forward pass of {problem.system.name} on the {engine.scheme.name} scheme failed at the guess"
        )
    z = rolled
    if linear_rows.violation(z) > 1e-9:
        raise InputError(f"initial guess: {linear_rows.worst(z)} (the descent keeps every row)")
    cost = engine.cost(z)
    g = engine.reduced_gradient(z)[controls]
    forward_passes, gradients = 1, 1
    norm0 = norm = projected_norm(w, g)
    costs, times, norms, violations = [cost], [0.0], [norm], [violation(z)]
    initial_cost = cost
    g_sq = float(g @ (g / metric))
    alpha = cost / g_sq if g_sq > 0 and cost > 0 else 1.0
    status, message = SolveStatus.MAX_ITERATIONS, f"reached max_iterations = {max_iterations}"
    iterations = 0
    if norm0 == 0.0:
        status, message = SolveStatus.CONVERGED, "the projected gradient vanishes at the initial guess"
    while status is not SolveStatus.CONVERGED and iterations < max_iterations:
        direction = -g / metric
        allowed = max(bound_violation(z), 1e-9)
        accepted = None
        trial_alpha = alpha
        timed_out = False
        for attempt in range(max_backtracks):
            if attempt and time_limit is not None and time.perf_counter() - start_clock >= time_limit:
                timed_out = True
                break
            w_trial = project(w + trial_alpha * direction)
            if not rows_hold(w_trial):
                trial_alpha *= shrink
                continue
            candidate = z.copy()
            candidate[controls] = w_trial
            forward_passes += 1
            rolled = engine.rollout(candidate)
            if rolled is None or bound_violation(rolled) > allowed or linear_rows.violation(rolled) > 1e-9:
                trial_alpha *= shrink
                continue
            trial_cost = engine.cost(rolled)
            predicted = float(g @ (w_trial - w))
            # Strict decrease too: near the optimum sigma * predicted falls below the rounding of J.
            if predicted < 0 and trial_cost <= cost + armijo * predicted and trial_cost < cost:
                accepted = (w_trial, rolled, trial_cost)
                break
            trial_alpha *= shrink
        if timed_out:
            status, message = SolveStatus.TIME_LIMIT, f"time limit {time_limit} s reached in the line search"
            break
        if accepted is None:
            status = SolveStatus.LINE_SEARCH_FAILED
            message = f"no Armijo decrease after {max_backtracks} backtracks (step down to {trial_alpha:.3g})"
            break
        w_new, z, trial_cost = accepted
        g_new = engine.reduced_gradient(z)[controls]
        gradients += 1
        s, y = w_new - w, g_new - g
        decrease = cost - trial_cost
        w, g, cost = w_new, g_new, trial_cost
        iterations += 1
        norm = projected_norm(w, g)
        elapsed = time.perf_counter() - start_clock
        costs.append(cost)
        times.append(elapsed)
        norms.append(norm)
        violations.append(violation(z))
        if progress is not None:
            progress(iterations, cost, elapsed)
        alpha = _next_step(step_rule, s, y, metric, trial_alpha)
        verdict = _stopping(norm, norm0, tolerance, decrease, cost, cost_tolerance, elapsed, time_limit)
        if verdict is not None:
            status, message = verdict
            if status is not SolveStatus.CONVERGED:
                break
    parts = transcription.unpack(z)
    terms = transcription.cost_terms(parts["x"], parts["u"], parts["theta"], parts["c"])
    return DescentResult(
        tau=problem.tau,
        x=parts["x"],
        u=parts["u"],
        v=engine.B @ parts["theta"],
        w=parts["t"],
        theta=parts["theta"],
        c=parts["c"],
        y=transcription.outputs(parts["x"]),
        target=transcription.target(parts["c"]),
        cost=cost,
        cost_terms=terms,
        initial_cost=initial_cost,
        solver="descent",
        status=status,
        message=message,
        iterations=iterations,
        solve_seconds=time.perf_counter() - start_clock,
        cost_history=costs,
        cost_history_seconds=times,
        violation_history=violations,
        max_constraint_violation=violations[-1],
        fonc_residual=norm / norm0 if norm0 > 0 else 0.0,
        F=parts["F"],
        gradient_norm_history=norms,
        initial_gradient_norm=norm0,
        forward_passes=forward_passes,
        gradients=gradients,
        trajectory=None,
    )
