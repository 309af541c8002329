"""The transcription against closed forms and against itself under equivalent formulations."""

import numpy as np
import pytest

from workbench.errors import DimensionError, InputError, SolverError
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import InitialGuess
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription, solve
from workbench.systems.examples import DampedOscillator, SignalGenerator
from workbench.warps.time import BSplineWarp, LinearWarp, NonparametricWarp, PolynomialWarp


def ramp_generator():
    """y_sig(t) = t: the signal generator integrates x' = 1 exactly under the trapezoid rule."""
    return SignalGenerator.from_function(lambda t: t, lambda t: 1.0 + 0.0 * t, lambda t: 0.0 * t)


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_linear_warp_matches_its_closed_form(solver):
    # r(tau) = 2 tau, y o w = xi tau: J(xi) = (xi - 2)^2 S + R_v (xi - 1)^2 T with S = sum_k omega_k tau_k^2,
    # so xi* = (2 S + R_v T) / (S + R_v T).
    T, R_v = 2.0, 0.5
    reference = Reference.from_function(lambda tau: 2 * tau, T, 5)
    problem = TrackingProblem(ramp_generator(), reference, x0=[0.0], R_v=R_v, time_warp=LinearWarp(), num_knots=21)
    S = np.sum(problem.quadrature_weights * problem.tau**2)
    solution = solve(problem, solver=solver, tolerance=1e-10)
    assert solution.success, solution.message
    xi_closed = (2 * S + R_v * T) / (S + R_v * T)
    # Solver tolerance 1e-10 on a strictly convex one-parameter problem: 1e-7 leaves room for scaling.
    assert solution.theta[0] == pytest.approx(xi_closed, abs=1e-7)
    assert solution.cost == pytest.approx((xi_closed - 2) ** 2 * S + R_v * (xi_closed - 1) ** 2 * T, rel=1e-6)
    np.testing.assert_allclose(solution.w, xi_closed * problem.tau, atol=1e-7)


def test_every_parametrization_recovers_an_exactly_representable_warp():
    # r(tau) = y_sig(w*(tau)) with w* = tau + 0.2 tau^2: representable by the polynomial, b-spline of v, and
    # nonparametric warps; with R_v tiny the optimum is w* up to the R_v bias (R_v 1e-8 -> ~1e-5).
    T = 2.0
    w_star = lambda tau: tau + 0.2 * tau**2  # noqa: E731
    reference = Reference.from_function(w_star, T, 201)
    for warp in (PolynomialWarp(2), BSplineWarp(3), NonparametricWarp()):
        problem = TrackingProblem(ramp_generator(), reference, x0=[0.0], R_v=1e-8, time_warp=warp, num_knots=41)
        solution = solve(problem, solver="snopt", tolerance=1e-10)
        assert solution.success, (warp.name, solution.message)
        np.testing.assert_allclose(solution.w, w_star(problem.tau), atol=1e-4, err_msg=warp.name)


def oscillator_problem(**kwargs):
    system = DampedOscillator(omega0=2.0, zeta=0.3)
    reference = Reference.from_function(lambda tau: np.cos(1.5 * tau), 4.0, 81)
    base = dict(x0=[1.0, 0.0], Q=10.0, R_u=0.1, num_knots=41)
    base.update(kwargs)
    return TrackingProblem(system, reference, **base)


def test_identity_warp_reproduces_plain_tracking():
    # Plain tracking: the warp pinned to v = 1 by its bounds.  As R_v grows the time-warped optimum must converge
    # to it at the rate 1/R_v (first-order perturbation of a regular optimum): each 10x in R_v, ~10x closer.
    plain = solve(oscillator_problem(time_warp=LinearWarp(), v_min=1.0 - 1e-12, v_max=1.0 + 1e-12), tolerance=1e-9)
    assert plain.success, plain.message
    gaps = []
    for R_v in (1e2, 1e3, 1e4):
        warped = solve(oscillator_problem(time_warp=NonparametricWarp(), R_v=R_v), tolerance=1e-7)
        assert warped.success, (R_v, warped.message)
        gaps.append(np.abs(warped.u - plain.u).max())
        np.testing.assert_allclose(warped.v, 1.0, atol=1.0 / R_v)
    assert gaps[1] < 0.2 * gaps[0] and gaps[2] < 0.2 * gaps[1], gaps
    assert gaps[2] < 5e-4
    assert warped.cost_terms["tracking"] == pytest.approx(plain.cost_terms["tracking"], rel=1e-3)


def test_solution_satisfies_the_collocation_constraints_and_reports_history():
    solution = solve(oscillator_problem(R_v=1.0), solver="snopt", tolerance=1e-7)
    assert solution.success
    # SNOPT's feasibility tolerance is 1e-6 (relative); the largest violation must be below it.
    assert solution.max_constraint_violation < 1e-6
    assert np.all(solution.v >= 0.05 - 1e-9) and np.all(np.diff(solution.w) > 0)
    assert solution.iterations and len(solution.cost_history) >= 2
    assert solution.cost_history[0] == pytest.approx(solution.initial_cost)
    assert solution.cost_history[-1] == pytest.approx(solution.cost, rel=1e-6)
    assert solution.cost < solution.initial_cost
    assert set(solution.cost_terms) == {"tracking", "effort", "time_warp", "output_warp"}
    assert solution.cost == pytest.approx(sum(solution.cost_terms.values()))


def test_initial_guess_is_used():
    transcription = Transcription(oscillator_problem(R_v=1.0))
    first = transcription.solve()
    again = transcription.solve(InitialGuess(x=first.x, u=first.u, v=first.v))
    assert again.success and again.iterations <= 3
    assert again.cost == pytest.approx(first.cost, rel=1e-6)


def test_input_bounds_hold():
    solution = solve(oscillator_problem(R_v=1.0, u_min=-0.5, u_max=0.5))
    assert solution.success and np.all(np.abs(solution.u) <= 0.5 + 1e-7)


def test_bad_inputs_are_refused():
    with pytest.raises(InputError, match="v_min"):
        oscillator_problem(v_min=0.0)
    with pytest.raises(DimensionError, match="Q"):
        oscillator_problem(Q=np.eye(2))
    with pytest.raises(DimensionError, match="x0"):
        oscillator_problem(x0=[1.0])
    with pytest.raises(DimensionError, match="reference"):
        TrackingProblem(DampedOscillator(), Reference(np.arange(3.0), np.zeros((3, 2))), x0=[0.0, 0.0])
    with pytest.raises(InputError, match="R_v"):
        oscillator_problem(R_v=-1.0)
    with pytest.raises(InputError, match="non-finite"):
        oscillator_problem(x0=[np.nan, 0.0])
    with pytest.raises(SolverError, match="unknown solver"):
        Transcription(oscillator_problem()).solve(solver="cplex")
    with pytest.raises(InputError, match="v_1"):
        Transcription(oscillator_problem(time_warp=PolynomialWarp(2))).solve(InitialGuess(theta=[1.0, -1.0]))


def test_a_failed_solve_is_reported_not_raised():
    solution = Transcription(oscillator_problem(R_v=1.0)).solve(max_iterations=1)
    assert not solution.success
    # One status for every solver; Drake's own code name heads the message.
    assert solution.status is SolveStatus.MAX_ITERATIONS and solution.status.usable
    assert solution.message.startswith("kIterationLimit: SNOPTA EXIT")


def test_discrete_rollout_starts_exactly_feasible():
    # The discrete rollout integrates the trapezoid defects themselves, so the guess violates nothing
    # beyond the Newton tolerance (1e-13 relative); the continuous one misses them by the collocation error.
    problem = oscillator_problem(R_v=1.0)
    guess = InitialGuess(u=np.sin(problem.tau)[:, None])
    discrete = Transcription(problem, rollout="discrete")
    continuous = Transcription(problem, rollout="continuous")
    assert discrete.constraint_violation(discrete.initial_vector(guess)) < 1e-10
    assert continuous.constraint_violation(continuous.initial_vector(guess)) > 1e-6
    with pytest.raises(InputError, match="rollout"):
        Transcription(problem, rollout="euler")


def test_time_limit_stops_the_solve_and_returns_the_last_iterate():
    problem = oscillator_problem(R_v=1.0, num_knots=201)
    solution = Transcription(problem).solve(time_limit=0.3, tolerance=1e-12)
    assert solution.status is SolveStatus.TIME_LIMIT and not solution.success and solution.status.usable
    assert "time limit" in solution.message
    # The returned point is a real iterate of the solve: finite, with its own cost no worse than a blow-up.
    assert np.isfinite(solution.cost) and solution.cost <= 10 * solution.initial_cost


def rate_bound_bindings(transcription):
    """The program's constraints on ``theta`` alone: the rate bounds ``v_min <= B theta <= v_max``."""
    theta = {v.get_id() for v in transcription.theta}
    return [
        binding
        for binding in transcription.prog.GetAllConstraints()
        if all(v.get_id() in theta for v in binding.variables())
    ]


@pytest.mark.parametrize(
    "warp, box",
    [
        (NonparametricWarp(), True),
        (LinearWarp(), True),
        (BSplineWarp(5), True),  # nodes 0, 5, 10, 15, 20 of 21 knots: all knots
        (BSplineWarp(4), False),  # nodes at knots 0, 6.67, ...: not all knots
        (PolynomialWarp(3), False),
    ],
    ids=lambda value: value if isinstance(value, bool) else repr(value),
)
def test_rate_bounds_are_what_the_warp_states(warp, box):
    """The transcription asks the warp (theta_bounds), never its class: one box on theta where the rows of B
    are equivalent to one, else one row per knot over its support, and either way the same feasible set:
    at random theta the program's rate constraints hold exactly when v_min <= B theta <= v_max does."""
    problem = oscillator_problem(time_warp=warp, num_knots=21, v_min=0.5, v_max=2.0)
    transcription = Transcription(problem)
    bindings = rate_bound_bindings(transcription)
    B = transcription.B
    if box:
        assert len(bindings) == 1
        (binding,) = bindings
        assert type(binding.evaluator()).__name__ == "BoundingBoxConstraint"
        assert [v.get_id() for v in binding.variables()] == [v.get_id() for v in transcription.theta]
        np.testing.assert_array_equal(binding.evaluator().lower_bound(), 0.5)
        np.testing.assert_array_equal(binding.evaluator().upper_bound(), 2.0)
        lower, upper = transcription.bounds()
        np.testing.assert_array_equal(lower[transcription.layout.theta], 0.5)
    else:
        assert len(bindings) == problem.num_knots
        for k, binding in enumerate(bindings):
            support = np.flatnonzero(B[k])
            A = binding.evaluator().GetDenseA()
            np.testing.assert_array_equal(A, B[k, support].reshape(1, -1))
            assert [v.get_id() for v in binding.variables()] == [transcription.theta[s].get_id() for s in support]
    rng = np.random.default_rng(3)
    z = np.zeros(transcription.prog.num_vars())
    agree = 0
    identity = warp.identity(problem.tau)
    for i in range(200):
        # Near the identity warp (mostly inside) and far from it (mostly outside).
        theta = identity + rng.normal(0.0, 0.02 if i % 2 else 0.6, identity.size)
        z[transcription.layout.theta] = theta
        v = B @ theta
        inside = bool(np.all(v >= 0.5) and np.all(v <= 2.0))
        holds = all(
            np.all(transcription.prog.EvalBinding(b, z) >= b.evaluator().lower_bound())
            and np.all(transcription.prog.EvalBinding(b, z) <= b.evaluator().upper_bound())
            for b in bindings
        )
        assert holds == inside
        agree += inside
    assert 0 < agree < 200  # both outcomes were checked


def test_gauss_newton_status_strings_become_the_enum():
    """Gauss-Newton's status (a SolveStatus, or a string of one's value) passes through; anything else fails."""
    from workbench.optim.transcription import _gauss_newton_status

    assert _gauss_newton_status(SolveStatus.CONVERGED, "ok") == (SolveStatus.CONVERGED, "ok")
    assert _gauss_newton_status("max_iterations", "m") == (SolveStatus.MAX_ITERATIONS, "m")
    status, message = _gauss_newton_status("bound_not_supported", "use snopt")
    assert status is SolveStatus.FAILED and message == "bound_not_supported: use snopt"
