"""The collocation scheme (workbench/optim/schemes.py) and the costate solver's forward pass through it."""

import numpy as np
import pytest

from workbench.errors import SolverError
from workbench.optim.costate import CostateSolver, Point, initial_point
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.schemes import TRAPEZOID, StageNotConverged, TrapezoidScheme
from workbench.systems.base import FunctionSystem
from workbench.systems.examples import DampedOscillator, VanDerPol
from workbench.warps.piecewise_affine import PiecewiseAffineWarp
from workbench.warps.time import BSplineWarp, LinearWarp


def test_weights_are_half_the_steps_and_sum_to_them():
    tau = np.array([0.0, 0.25, 0.75, 2.0])  # dyadic: every step and half-step exact
    a, b = TRAPEZOID.weights(tau)
    np.testing.assert_array_equal(a, [0.125, 0.25, 0.625])
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a + b, np.diff(tau))  # halves of a double add up exactly


def test_linear_stage_is_solved_in_one_newton_step():
    """r(z) = A z - c with its exact Jacobian: one step lands on A^-1 c, the next evaluation confirms it."""
    rng = np.random.default_rng(0)
    A = np.eye(3) + 0.3 * rng.standard_normal((3, 3))
    c = rng.standard_normal(3)
    calls = []

    def residual(z):
        calls.append(z)
        return A @ z - c, A

    z, error = TRAPEZOID.solve_stage(residual, np.zeros(3))
    assert len(calls) == 2  # the start, then the solution: one linear solve
    np.testing.assert_allclose(z, np.linalg.solve(A, c), rtol=1e-14, atol=1e-15)
    # Residual of one solve: a few ulps of |A| |z|, far inside newton_rtol (1 + |z|).
    assert error <= TRAPEZOID.newton_rtol * (1.0 + np.max(np.abs(z)))


def test_scalar_nonlinear_stage_matches_its_closed_form():
    """x' = -x^2 over h from x0: the trapezoid stage is the quadratic (h/2) z^2 + z - c = 0, c = x0 - h/2 x0^2."""
    x0, h = 1.5, 0.4
    c = x0 - 0.5 * h * x0**2

    def residual(z):
        return z - x0 + 0.5 * h * x0**2 + 0.5 * h * z**2, np.array([[1.0 + h * z[0]]])

    z, error = TRAPEZOID.solve_stage(residual, np.array([x0 - h * x0**2]))  # explicit Euler start
    closed = (-1.0 + np.sqrt(1.0 + 2.0 * h * c)) / h  # the positive root
    # Newton's last step squares an error already <= 1e-12: the iterate is at the root to roundoff.
    assert z[0] == pytest.approx(closed, rel=1e-14)
    assert error <= 1e-12 * (1.0 + abs(z[0]))


def _floored(z):
    """A residual that cannot go below 1e-10: Newton (Jacobian 1) oscillates at 1 -+ 1e-10, |r| = 2e-10."""
    return (z - 1.0) + 1e-10 * np.where(z >= 1.0, 1.0, -1.0), np.eye(1)


def test_a_stalled_residual_below_stall_rtol_is_accepted():
    """|r| = 2e-10 after max_newton steps; stall_rtol 1e-9 allows 1e-9 (1 + |z|) = 2e-9: the roundoff floor, accepted."""
    scheme = TrapezoidScheme(stall_rtol=1e-9)
    z, error = scheme.solve_stage(_floored, np.array([2.0]))
    assert error == pytest.approx(2e-10, rel=1e-5)
    assert abs(z[0] - 1.0) <= 1.1e-10


def test_a_stalled_residual_above_stall_rtol_is_refused():
    """The same floor against stall_rtol 1e-11 (allows 2e-11): refused, with the residual it ended at."""
    scheme = TrapezoidScheme(stall_rtol=1e-11)
    with pytest.raises(StageNotConverged, match="did not converge") as failure:
        scheme.solve_stage(_floored, np.array([2.0]))
    assert isinstance(failure.value, SolverError)
    assert failure.value.reason == "not converged"
    assert failure.value.error == pytest.approx(2e-10, rel=1e-5)


def test_non_finite_residual_and_singular_jacobian_fail_at_once():
    calls = []

    def nan_residual(z):
        calls.append(z)
        return np.full(2, np.nan), np.eye(2)

    with pytest.raises(StageNotConverged, match="non-finite") as failure:
        TRAPEZOID.solve_stage(nan_residual, np.zeros(2))
    assert failure.value.reason == "non-finite" and len(calls) == 1
    with pytest.raises(StageNotConverged, match="singular") as failure:
        TRAPEZOID.solve_stage(lambda z: (z - 1.0, np.zeros((2, 2))), np.zeros(2))
    assert failure.value.reason == "singular"


def test_defects_vanish_on_a_trajectory_quadratic_in_time():
    """x = c0 + c1 tau + c2 tau^2 has a linear rate: the trapezoid integrates it exactly, on uneven knots."""
    rng = np.random.default_rng(1)
    tau = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.5, 12))])
    c0, c1, c2 = rng.standard_normal((3, 4))
    x = c0 + tau[:, None] * c1 + tau[:, None] ** 2 * c2
    vg = c1 + 2.0 * tau[:, None] * c2
    d = TRAPEZOID.defects(tau, x, vg)
    assert d.shape == (tau.size - 1, 4)
    # Roundoff of sums of O(|x|) terms: a few ulps of max|x| (~ 30 here).
    assert np.max(np.abs(d)) <= 1e-13 * np.max(np.abs(x))
    # A cubic is not integrated exactly (so the check above can fail): x = tau^3 misses by -h^3 / 2 per interval.
    d3 = TRAPEZOID.defects(tau, tau[:, None] ** 3, 3.0 * tau[:, None] ** 2)
    np.testing.assert_allclose(d3[:, 0], -(np.diff(tau) ** 3) / 2.0, rtol=1e-10)


# ---------------------------------------------------------------- the costate solver's forward pass


def ex22_like():
    """Example 2.2's kind: linear warp, cost (7), damped oscillator (test_costate's system-time-average problem)."""
    reference = Reference.from_function(lambda t: np.cos(2.0 * t), 4 * np.pi, 201)
    return TrackingProblem(
        DampedOscillator(omega0=1.0, zeta=0.1),
        reference,
        np.zeros(2),
        Q=1.0,
        R_u=0.1,
        time_warp=LinearWarp(),
        num_knots=31,
        effort="system_time_average",
    )


def fig2_like():
    """Figure 2's kind: Van der Pol, b-spline time warp, piecewise-affine output warp (test_costate's pwa problem)."""
    reference = Reference.from_function(lambda t: np.stack([0.5 * np.sin(t), 0.5 * np.cos(t)], 1), 5.0, 101)
    warp = PiecewiseAffineWarp.covering(reference.values, 2, conditioning_weight=0.01)
    return TrackingProblem(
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


def perturbed(problem, seed):
    """test_costate.perturbed_point with its default scales."""
    rng = np.random.default_rng(seed)
    point = initial_point(problem)
    point.u = point.u + 0.3 * rng.standard_normal(point.u.shape)
    point.theta = point.theta + 0.1 * rng.random(point.theta.shape)
    if point.c is not None:
        point.c = point.c + 0.05 * rng.standard_normal(point.c.shape)
    return point


#: Recorded from the forward pass before it went through the scheme (its own Newton loop, stage
#: tolerance 1e-13 (1 + |x|), stall 1e-9, 30 iterations): cost, x at the middle knot, x at the end.
RECORDED = {
    "ex22": (
        ex22_like,
        5,
        0.5706980104111621,
        [0.014390667151294771, -0.2074717987107177],
        [0.002960628534252656, -0.408744350642519],
    ),
    "fig2": (
        fig2_like,
        4,
        2.8344388837868997,
        [-0.38837042880788786, -0.33398173515838714],
        [0.25615419014216007, 1.2889803131386175],
    ),
}


def _relative_difference(trajectory, recorded, num_knots):
    _, _, cost, middle, end = recorded
    got = np.concatenate([trajectory.x[num_knots // 2], trajectory.x[-1]])
    want = np.array(middle + end)
    return abs(trajectory.cost - cost) / cost, float(np.max(np.abs(got - want)) / np.max(np.abs(want)))


@pytest.mark.parametrize("name", sorted(RECORDED))
def test_forward_pass_with_the_old_tolerance_reproduces_the_old_pass(name):
    """With the old stage tolerance (1e-13) the scheme's stage solver takes the old Newton iterates one for one.

    Observed bit-identical on this machine (and on every array of the two problems' passes and
    gradients); 1e-14 leaves room for another platform's libm, and is 100x below what one Newton
    iteration more or less changes (next test).
    """
    make, seed, *_ = RECORDED[name]
    problem = make()
    trajectory = CostateSolver(problem, scheme=TrapezoidScheme(newton_rtol=1e-13)).simulate(perturbed(problem, seed))
    cost_difference, x_difference = _relative_difference(trajectory, RECORDED[name], problem.num_knots)
    assert cost_difference <= 1e-14 and x_difference <= 1e-14


@pytest.mark.parametrize("name, rtol", [("ex22", 1e-12), ("fig2", 1e-10)])
def test_forward_pass_with_the_schemes_tolerance_stays_at_the_old_pass(name, rtol):
    """The scheme's stage tolerance is 1e-12 (1 + |x|), the old pass's 1e-13.

    ex22's oscillator is linear: Newton is exact after one step either way (observed identical).
    On Van der Pol a stage may now stop one iteration earlier, leaving up to 1e-12 (1 + |x|) in
    that knot's state (|x| ~ 1.3), carried through up to 40 stages: observed 8e-12 relative in x,
    6e-12 in the cost, so 1e-10 is the tolerance's own bound with room, not a loosened check.
    """
    make, seed, *_ = RECORDED[name]
    problem = make()
    solver = CostateSolver(problem)
    assert solver.scheme is TRAPEZOID
    trajectory = solver.simulate(perturbed(problem, seed))
    cost_difference, x_difference = _relative_difference(trajectory, RECORDED[name], problem.num_knots)
    assert cost_difference <= rtol and x_difference <= rtol


def _counting_system(calls):
    """A linear two-state system whose Jacobian callback counts its evaluations."""
    A = np.array([[0.0, 1.0], [-4.0, -0.3]])

    def jac(x, u, t):
        calls.append(1)
        return A, np.array([[0.0], [1.0]]), np.zeros(2)

    return FunctionSystem(
        2,
        1,
        1,
        f_fn=lambda x, u, t: A @ x + np.array([0.0, u[0]]),
        f_jac=jac,
        h_fn=lambda x: x[:1],
        h_jac=lambda x: np.array([[1.0, 0.0]]),
        name="counting oscillator",
    )


def test_forward_pass_evaluates_each_newton_iterate_once():
    """Linear f: each stage is the start's evaluation and the solution's, 2 per stage, plus knot 0's; nothing twice."""
    calls = []
    reference = Reference.from_function(lambda t: np.sin(t), 3.0, 61)
    problem = TrackingProblem(_counting_system(calls), reference, np.array([1.0, 0.0]), R_u=0.1, num_knots=16)
    solver = CostateSolver(problem)
    point = initial_point(problem)
    point.u = np.cos(problem.tau)[:, None]
    calls.clear()
    trajectory = solver.simulate(point)
    assert len(calls) == 1 + 2 * (problem.num_knots - 1)
    # The cached f_x of each knot is the one at the accepted state (here constant) and f is f(x).
    np.testing.assert_array_equal(trajectory.f_x[-1], np.array([[0.0, 1.0], [-4.0, -0.3]]))
    np.testing.assert_allclose(
        trajectory.f[7], problem.system.f(trajectory.x[7], point.u[7], trajectory.t[7]), rtol=0, atol=0
    )


def test_a_failed_stage_names_the_knot_and_the_stiffness():
    """No Newton iterations at all (max_newton = 0): the explicit-Euler start misses the stage by O(h^2)."""
    problem = fig2_like()
    solver = CostateSolver(problem, scheme=TrapezoidScheme(max_newton=0))
    with pytest.raises(
        StageNotConverged, match=r"did not converge at knot 1 \(residual .*\); the step h v f_x is too stiff"
    ):
        solver.simulate(perturbed(problem, 4))
    with pytest.raises(SolverError, match="forward pass of") as failure:
        solver.simulate(Point(np.zeros((41, 1)), np.ones(6), initial_point(problem).c))
    assert failure.value.reason == "not converged" and failure.value.error > 0
