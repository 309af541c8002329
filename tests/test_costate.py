"""Costate gradients (workbench/optim/costate.py): exact for the discretised cost, consistent with the transcription."""

import numpy as np
import pytest

from workbench.errors import DimensionError, InputError
from workbench.optim.costate import (
    CostateSolver,
    Point,
    fonc_residual,
    gradient_norm,
    initial_point,
    polynomial_gradient_via_nu,
)
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import InitialGuess
from workbench.optim.transcription import Transcription
from workbench.systems.base import FunctionSystem
from workbench.systems.examples import DampedOscillator, DrivenPendulum, SignalGenerator, VanDerPol
from workbench.warps.affine import AffineWarp
from workbench.warps.piecewise_affine import PiecewiseAffineWarp
from workbench.warps.time import BSplineWarp, LinearWarp, NonparametricWarp, PolynomialWarp

#: Central differences with step 1e-6: truncation ~1e-12 relative, rounding ~1e-16 J / 1e-6 ~ 1e-10.
#: The forward pass's Newton stops at the scheme's 1e-12 (1 + |x|) per stage (1e-13 before the
#: scheme); quadratic convergence usually puts the accepted iterate far below that.  Gradients
#: here are O(0.1-100), and 1e-6 relative leaves a margin of 10-100x over what is observed
#: (1e-11 - 5e-8; the time-warp tests' worst 7.6e-9 with either tolerance) and is still 1e4
#: below any real error (a missing term, a sign).
FD_STEP = 1e-6
FD_RTOL = 1e-6

WARPS = [NonparametricWarp(), LinearWarp(), PolynomialWarp(3), BSplineWarp(5)]


def ex21_problem(num_knots=31, R_v=0.01, time_warp=None):
    """Example 2.1: warp y = sin(t) onto r = sin(tau^2 / 2 pi), T = 2 pi, via the signal generator (19)."""
    system = SignalGenerator.from_function(np.sin, np.cos, lambda t: -np.sin(t))
    reference = Reference.from_function(lambda t: np.sin(t**2 / (2 * np.pi)), 2 * np.pi, 201)
    return TrackingProblem(
        system,
        reference,
        system.initial_state,
        Q=1.0,
        R_v=R_v,
        num_knots=num_knots,
        time_warp=time_warp or NonparametricWarp(),
    )


def forced_pendulum():
    """A nonlinear, time-varying system with analytic Jacobians: exercises f_x, f_u and f_t (so mu != 0)."""

    def f(x, u, t):
        return np.array([x[1], -np.sin(x[0]) - 0.2 * x[1] + u[0] * (1.0 + 0.5 * np.cos(t))])

    def jac(x, u, t):
        f_x = np.array([[0.0, 1.0], [-np.cos(x[0]), -0.2]])
        f_u = np.array([[0.0], [1.0 + 0.5 * np.cos(t)]])
        f_t = np.array([0.0, -0.5 * u[0] * np.sin(t)])
        return f_x, f_u, f_t

    return FunctionSystem(
        2,
        1,
        1,
        f_fn=f,
        f_jac=jac,
        h_fn=lambda x: np.array([np.sin(x[0])]),
        h_jac=lambda x: np.array([[np.cos(x[0]), 0.0]]),
        time_varying=True,
        name="forced pendulum",
    )


def perturbed_point(problem, rng, scale_u=0.3, scale_theta=0.1, scale_c=0.05):
    point = initial_point(problem)
    point.u = point.u + scale_u * rng.standard_normal(point.u.shape)
    point.theta = point.theta + scale_theta * rng.random(point.theta.shape)  # stays above v_min
    if point.c is not None:
        point.c = point.c + scale_c * rng.standard_normal(point.c.shape)
    return point


def assert_gradient_matches_fd(problem, seed, directions=3):
    """g . d equals the central difference of the discrete cost along random directions d."""
    rng = np.random.default_rng(seed)
    solver = CostateSolver(problem)
    point = perturbed_point(problem, rng)
    grad = solver.gradient(point)
    for _ in range(directions):
        du = rng.standard_normal(point.u.shape)
        dtheta = rng.standard_normal(point.theta.shape)
        dc = None if point.c is None else rng.standard_normal(point.c.shape)

        def at(a):
            return Point(point.u + a * du, point.theta + a * dtheta, None if dc is None else point.c + a * dc)

        fd = (solver.cost(at(FD_STEP)) - solver.cost(at(-FD_STEP))) / (2 * FD_STEP)
        analytic = float(
            np.sum(grad.grad_u * du) + grad.grad_theta @ dtheta + (0.0 if dc is None else grad.grad_c @ dc)
        )
        assert analytic == pytest.approx(fd, rel=FD_RTOL, abs=1e-9)
    return solver, point, grad


@pytest.mark.parametrize("warp", WARPS, ids=lambda w: w.name)
def test_gradient_matches_finite_differences_time_varying_nonlinear(warp):
    """Every time-warp parametrisation, on a nonlinear time-varying system (lambda and mu both at work)."""
    reference = Reference.from_function(lambda t: 0.5 * np.sin(1.3 * t), 4.0, 101)
    problem = TrackingProblem(
        forced_pendulum(), reference, np.array([0.2, 0.0]), Q=2.0, R_u=0.1, R_v=0.3, time_warp=warp, num_knots=25
    )
    _, _, grad = assert_gradient_matches_fd(problem, seed=1)
    assert np.max(np.abs(grad.mu)) > 1e-3  # the time costate (17) really contributes


@pytest.mark.parametrize("warp", WARPS, ids=lambda w: w.name)
def test_gradient_matches_finite_differences_ex21(warp):
    """Every parametrisation on Example 2.1 (no input: the gradient is all in theta, through lambda and mu)."""
    assert_gradient_matches_fd(ex21_problem(num_knots=31, R_v=0.1, time_warp=warp), seed=2)


def test_gradient_matches_finite_differences_affine_output_warp():
    """(35) with (40)-(41): affine warp with all three regulariser terms of (37), nonlinear pendulum."""
    reference = Reference.from_function(lambda t: np.stack([0.5 * np.sin(t), 0.5 * np.cos(t)], 1), 5.0, 101)
    warp = AffineWarp(2, alpha=0.1, beta=0.2, gamma=0.3)
    problem = TrackingProblem(
        DrivenPendulum(),
        reference,
        np.array([0.1, 0.0]),
        Q=np.diag([1.0, 0.5]),
        R_u=0.01,
        R_v=0.1,
        output_warp=warp,
        num_knots=41,
    )
    assert_gradient_matches_fd(problem, seed=3)


def test_gradient_matches_finite_differences_pwa_output_warp():
    """(35) with (51) and (48)-(50) (sign-corrected (49)) plus the per-simplex (37), b-spline time warp, Van der Pol."""
    reference = Reference.from_function(lambda t: np.stack([0.5 * np.sin(t), 0.5 * np.cos(t)], 1), 5.0, 101)
    warp = PiecewiseAffineWarp.covering(reference.values, 2, conditioning_weight=0.01)
    problem = TrackingProblem(
        VanDerPol(),
        reference,
        np.array([0.1, 0.0]),
        Q=1.0,
        R_u=0.01,
        R_v=0.1,
        output_warp=warp,
        time_warp=BSplineWarp(6),
        num_knots=41,
    )
    assert_gradient_matches_fd(problem, seed=4)


def test_gradient_matches_finite_differences_system_time_average_effort():
    """The cost (7) (effort averaged over system time, tracking over T) with a linear warp (Example 2.2)."""
    reference = Reference.from_function(lambda t: np.cos(2.0 * t), 4 * np.pi, 201)
    problem = TrackingProblem(
        DampedOscillator(omega0=1.0, zeta=0.1),
        reference,
        np.zeros(2),
        Q=1.0,
        R_u=0.1,
        time_warp=LinearWarp(),
        num_knots=31,
        effort="system_time_average",
    )
    assert_gradient_matches_fd(problem, seed=5)


def test_forward_pass_is_the_transcriptions_discretisation():
    """The simulated knots satisfy the transcription's own constraints and give its cost: same discrete problem."""
    reference = Reference.from_function(lambda t: 0.5 * np.sin(1.3 * t), 4.0, 101)
    problem = TrackingProblem(
        forced_pendulum(),
        reference,
        np.array([0.2, 0.0]),
        Q=2.0,
        R_u=0.1,
        R_v=0.3,
        time_warp=BSplineWarp(4),
        num_knots=21,
    )
    point = perturbed_point(problem, np.random.default_rng(6))
    traj = CostateSolver(problem).simulate(point)
    transcription = Transcription(problem)
    z = transcription.initial_vector(InitialGuess(x=traj.x, u=point.u, theta=point.theta))
    # Newton stops at the scheme's 1e-12 (1 + |x|) per defect; the residual callbacks are exact: 1e-10 is loose.
    assert transcription.constraint_violation(z) < 1e-10
    assert transcription.cost(z) == pytest.approx(traj.cost, rel=1e-12)


def test_signal_generator_costate_is_the_integral_of_the_error():
    """Example 2.3: with f_x = 0, (22) says -lambda' = 2 (x - r): the interval costate is a reverse sum of w_j 2 e_j."""
    problem = ex21_problem(num_knots=21)
    solver = CostateSolver(problem)
    grad = solver.gradient(initial_point(problem))
    e = (grad.trajectory.y - grad.trajectory.target)[:, 0]
    w = problem.quadrature_weights
    expected = np.cumsum((2 * w * e)[::-1])[::-1][1:]  # p_k = sum_{j > k} w_j 2 e_j
    np.testing.assert_allclose(grad.p[:, 0], expected, rtol=1e-12, atol=1e-14)


def test_time_invariant_system_has_zero_mu():
    """(17): f_t = 0 gives mu = 0 on every interval."""
    reference = Reference.from_function(lambda t: np.cos(2.0 * t), 4.0, 101)
    problem = TrackingProblem(DampedOscillator(), reference, np.zeros(2), R_u=0.1, num_knots=21)
    grad = CostateSolver(problem).gradient(perturbed_point(problem, np.random.default_rng(7)))
    assert np.all(grad.mu == 0.0) and np.all(grad.mu_interval == 0.0)


def test_l2_gradient_is_dH_du_at_the_knots():
    """grad_u / w is the Hamiltonian derivative (18) with the knot costates, whatever the knot count."""
    reference = Reference.from_function(lambda t: np.cos(2.0 * t), 4.0, 101)
    norms = []
    for N in (41, 81):
        problem = TrackingProblem(DampedOscillator(), reference, np.zeros(2), R_u=0.1, R_v=0.1, num_knots=N)
        point = initial_point(problem)
        point.u = np.sin(problem.tau)[:, None]
        grad = CostateSolver(problem).gradient(point)
        v = grad.trajectory.v
        H_u = 2 * v[:, None] * (point.u @ problem.R_u) + v[:, None] * np.einsum(
            "knm,kn->km", grad.trajectory.f_u, grad.lam
        )
        np.testing.assert_allclose(grad.grad_u / problem.quadrature_weights[:, None], H_u, rtol=1e-12, atol=1e-14)
        norms.append(gradient_norm(problem, point))
    # The L2 norm converges with the knots (trapezoid: O(h^2)); 1% covers h = 0.1 -> 0.05.
    assert norms[1] == pytest.approx(norms[0], rel=1e-2)


def test_polynomial_gradient_via_nu_theorem_2_2():
    """(28)/(30) with the factor i! (the printed diag(1, 1/2, 1/3!) is an erratum) equals the chain rule (time-invariant f)."""
    reference = Reference.from_function(lambda t: np.cos(2.0 * t), 4.0, 101)
    problem = TrackingProblem(
        DampedOscillator(), reference, np.zeros(2), R_u=0.1, R_v=0.2, time_warp=PolynomialWarp(3), num_knots=31
    )
    point = perturbed_point(problem, np.random.default_rng(8))
    grad = CostateSolver(problem).gradient(point)
    via_nu = polynomial_gradient_via_nu(problem, grad)
    np.testing.assert_allclose(via_nu, grad.grad_theta, rtol=1e-10, atol=1e-12)
    printed = via_nu / np.array([1.0, 2.0, 6.0]) / np.array([1.0, 2.0, 6.0])  # i! -> 1/i!
    assert not np.allclose(printed, grad.grad_theta, rtol=1e-3)


def test_fonc_residual_small_at_transcription_solution_of_ex21_and_not_when_perturbed():
    """The transcription's optimum satisfies the FONCs (target <= 1e-3); a perturbed warp does not."""
    problem = ex21_problem(num_knots=41, R_v=0.01)
    solution = Transcription(problem).solve()
    assert solution.success
    residual = fonc_residual(problem, solution)
    assert residual <= 1e-3  # observed ~1e-6: SNOPT's optimality tolerance 1e-6
    perturbed = Point(solution.u, solution.theta + 0.05 * np.sin(3 * problem.tau), None)
    assert fonc_residual(problem, perturbed) > 1e-2  # observed 1.5e-2: 10x above the optimum's residual at least
    assert fonc_residual(problem, initial_point(problem)) == pytest.approx(1.0)


def test_fonc_residual_projects_active_v_min_bound():
    """With R_v = 0 the optimum w' = tau / pi sits on v >= v_min near tau = 0: those components are projected out."""
    problem = ex21_problem(num_knots=41, R_v=0.0)
    solution = Transcription(problem).solve()
    solver = CostateSolver(problem)
    point = Point(solution.u, solution.theta, None)
    grad = solver.gradient(point)
    _, mask = solver.active_mask(point, grad)
    assert mask.any()
    assert fonc_residual(problem, solution) <= 1e-3
    assert solver.norm(point, grad, projected=False) > solver.norm(point, grad)


def test_bad_points_are_rejected_with_named_fields():
    problem = ex21_problem(num_knots=11)
    solver = CostateSolver(problem)
    with pytest.raises(DimensionError, match="theta"):
        solver.simulate(Point(np.zeros((11, 0)), np.ones(5)))
    with pytest.raises(InputError, match="output warp"):
        solver.simulate(Point(np.zeros((11, 0)), np.ones(11), np.ones(6)))
    with pytest.raises(InputError, match="PolynomialWarp"):
        polynomial_gradient_via_nu(problem, solver.gradient(initial_point(problem)))


def test_nonparametric_theta_gradient_is_w_times_dH_dv():
    """For v free on the knots, dJ/dv_j = w_j dH/dv(tau_j) of (13), mu included (time-varying system)."""
    reference = Reference.from_function(lambda t: 0.5 * np.sin(1.3 * t), 4.0, 101)
    problem = TrackingProblem(forced_pendulum(), reference, np.array([0.2, 0.0]), Q=2.0, R_u=0.1, R_v=0.3, num_knots=25)
    grad = CostateSolver(problem).gradient(perturbed_point(problem, np.random.default_rng(9)))
    np.testing.assert_allclose(grad.grad_theta, problem.quadrature_weights * grad.H_v, rtol=1e-12, atol=1e-15)
    assert np.max(np.abs(grad.mu)) > 1e-3


@pytest.mark.parametrize(
    "warp", [NonparametricWarp(), LinearWarp(), PolynomialWarp(1), PolynomialWarp(3), BSplineWarp(5)], ids=repr
)
def test_projection_is_the_warps_inner_box_and_feasibility_its_rows(warp):
    """No warp class is tested: theta is clipped when the warp's bounds have an inner box, rows decide feasibility."""
    problem = ex21_problem(num_knots=21, time_warp=warp)
    solver = CostateSolver(problem)
    bounds = warp.theta_bounds(problem.tau, problem.v_min, problem.v_max)
    assert solver.projects_theta == bounds.inner_box
    low = initial_point(problem)
    low.theta = low.theta - 2.0  # v below v_min everywhere (and theta below it too)
    projected = solver.project(low)
    if bounds.inner_box:
        np.testing.assert_array_equal(projected.theta, np.maximum(low.theta, problem.v_min))
        assert solver.feasible(projected)  # the inner box is inside the rows
    else:  # a polynomial warp: not projected, the descent rejects the trial
        np.testing.assert_array_equal(projected.theta, low.theta)
        assert not solver.feasible(projected)
