"""Hermite-Simpson collocation (workbench/optim/schemes.py) through the transcription and the Gauss-Newton SQP.

Closed forms: the damped oscillator's free response ``x(t) = expm(A t) x0`` (fourth-order convergence
of the states, against second order for the trapezoid), Simpson's rule exact on cubics, the local
defects of the exact solution ``O(H^5)``.  Cross-checks: the program's constraints against Drake's own
evaluation of the ``MathematicalProgram``, its Jacobian and the reduced gradient against central
differences (fixed seeds), the reduced gradient's FONC residual against the paper's costate solver on
the trapezoid, and the Hermite-Simpson optimum against the trapezoid's in the limit of fine meshes.
"""

import numpy as np
import pytest
import scipy.linalg

from tests.test_transcription import oscillator_problem
from workbench.errors import DimensionError, InputError
from workbench.mocap.builtin import builtin_dancer
from workbench.optim.costate import CostateSolver, fonc_residual
from workbench.optim.gauss_newton import GaussNewtonSQP
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.schemes import HERMITE_SIMPSON, TRAPEZOID, graded_knots, scheme_named
from workbench.optim.solution import InitialGuess
from workbench.optim.transcription import Transcription, solve
from workbench.puppet.problem import build_puppet_problem, random_start
from workbench.systems.examples import DampedOscillator


def free_response_error(scheme, knots: int) -> float:
    """``|x_N - expm(A T) x0|_inf`` of the scheme's own discrete trajectory under ``u = 0``, ``v = 1``."""
    problem = oscillator_problem(num_knots=knots, scheme=scheme)
    transcription = Transcription(problem, rollout="discrete")
    z = transcription.initial_vector(InitialGuess(u=np.zeros((problem.num_points, 1))))
    x = z[transcription.layout.x]
    exact = scipy.linalg.expm(problem.system.A * problem.duration) @ problem.x0
    return float(np.max(np.abs(x[-1] - exact)))


@pytest.mark.parametrize("scheme, order", [(TRAPEZOID, 2), (HERMITE_SIMPSON, 4)])
def test_states_converge_at_the_schemes_order(scheme, order):
    # Halving the step divides the global error by 2^order; measured 1.96 / 3.99 at 21 -> 41 knots (the
    # asymptotic regime), so +-0.15 separates the orders with room for the pre-asymptotic term.
    errors = [free_response_error(scheme, knots) for knots in (21, 41)]
    observed = np.log2(errors[0] / errors[1])
    assert observed == pytest.approx(order, abs=0.15), errors


def test_simpson_quadrature_is_exact_for_cubics_on_a_graded_mesh():
    tau = HERMITE_SIMPSON.points(graded_knots(2.0, [(0.3, 0.05), (2.0, 0.4)]))
    weights = HERMITE_SIMPSON.quadrature(tau)
    cubic = 1.0 - 2.0 * tau + 3.0 * tau**2 - 0.5 * tau**3
    exact = 2.0 - 4.0 + 8.0 - 0.5 * 4.0  # int_0^2 of the cubic
    assert weights @ cubic == pytest.approx(exact, rel=1e-14)


@pytest.mark.parametrize(
    "scheme, rows, power",
    [(TRAPEZOID, slice(None), 3), (HERMITE_SIMPSON, slice(1, None, 2), 5), (HERMITE_SIMPSON, slice(0, None, 2), 4)],
    ids=["trapezoid", "simpson rows", "hermite midpoint rows"],
)
def test_defects_of_the_exact_solution_shrink_at_the_local_order(scheme, rows, power):
    """The exact solution leaves each defect ``O(H^power)``: halving H divides it by 2^power.

    Trapezoid and Simpson rows: the quadrature's local error, ``H^3`` and ``H^5``; Hermite-Simpson's
    midpoint rows: the cubic Hermite interpolant's error at the midpoint, ``H^4 x^(4) / 384``.
    """
    system = DampedOscillator(omega0=2.0, zeta=0.3)
    x0 = np.array([1.0, 0.0])
    largest = []
    for knots in (21, 41):
        tau = scheme.points(np.linspace(0.0, 2.0, knots))
        x = np.array([scipy.linalg.expm(system.A * t) @ x0 for t in tau])
        largest.append(np.abs(scheme.defects(tau, x, x @ system.A.T)[rows]).max())
    assert np.log2(largest[0] / largest[1]) == pytest.approx(power, abs=0.15), largest


def test_points_that_are_not_midpoints_are_refused():
    with pytest.raises(InputError, match="not the midpoint"):
        HERMITE_SIMPSON.check_points([0.0, 0.4, 1.0])
    with pytest.raises(DimensionError, match="odd number"):
        HERMITE_SIMPSON.check_points([0.0, 0.5, 1.0, 1.5])
    with pytest.raises(InputError, match="unknown collocation scheme 'simpson'"):
        scheme_named("simpson")


def test_a_graded_mesh_is_checked_and_sets_the_knots():
    reference = Reference.from_function(lambda tau: np.cos(1.5 * tau), 4.0, 81)
    with pytest.raises(InputError, match="knots must run from 0"):
        TrackingProblem(DampedOscillator(), reference, x0=[1.0, 0.0], knots=[0.0, 1.0, 3.0])
    problem = TrackingProblem(
        DampedOscillator(), reference, x0=[1.0, 0.0], knots=[0.0, 1.0, 4.0], scheme=HERMITE_SIMPSON
    )
    assert problem.num_knots == 3 and problem.num_points == 5
    np.testing.assert_array_equal(problem.tau, [0.0, 0.5, 1.0, 2.5, 4.0])


def test_the_costate_solver_refuses_another_scheme_with_what_to_use():
    with pytest.raises(InputError, match="first_order_residual"):
        CostateSolver(oscillator_problem(scheme=HERMITE_SIMPSON))


@pytest.fixture(scope="module")
def puppet():
    """A small Hermite-Simpson puppet (0.5 s, 11 knots, 21 points): stiff strings, an affine output warp."""
    setup = build_puppet_problem(builtin_dancer(), 0.5, 11, scheme=HERMITE_SIMPSON)
    transcription = Transcription(setup.problem, rollout="discrete")
    return setup, transcription, GaussNewtonSQP(transcription)


def test_rollout_satisfies_the_defects_and_residuals(puppet):
    setup, transcription, gn = puppet
    z = transcription.initial_vector(random_start(setup, 1))
    # Each stage is Newton to 1e-12 (1 + |x|); residuals in N of string forces up to ~1e2: 1e-9 absolute.
    assert np.abs(gn.constraints(z)).max() < 1e-9


def test_constraints_and_cost_are_the_drake_programs(puppet):
    setup, transcription, gn = puppet
    z0 = transcription.initial_vector(random_start(setup, 1))
    rng = np.random.default_rng(2)
    z = z0 + 1e-3 * rng.standard_normal(z0.size) * (1 + np.abs(z0))
    L = transcription.layout
    z[L.x[0]], z[L.t[0]] = z0[L.x[0]], 0.0  # held by bounding boxes, which are not among the rows compared
    prog = transcription.prog
    total = 0.0
    for binding in prog.GetAllConstraints():
        evaluator = binding.evaluator()
        lower, upper = evaluator.lower_bound(), evaluator.upper_bound()
        if "BoundingBox" in type(evaluator).__name__ or not np.array_equal(lower, upper):
            continue
        value = prog.EvalBinding(binding, z) - lower
        total += float(value @ value)
    c = gn.constraints(z)
    assert float(c @ c) == pytest.approx(total, rel=1e-12)
    assert gn.cost(z) == pytest.approx(transcription.cost(z), rel=1e-12)


@pytest.mark.parametrize("seed", [3, 4])
def test_jacobian_matches_central_differences(puppet, seed):
    setup, transcription, gn = puppet
    z0 = transcription.initial_vector(random_start(setup, seed))
    rng = np.random.default_rng(seed)
    z = z0 + 1e-3 * rng.standard_normal(z0.size) * (1 + np.abs(z0))
    _, J = gn.constraints_jacobian(z)
    d = 1e-6 * rng.standard_normal(z.size) * (1 + np.abs(z))
    central = (gn.constraints(z + d) - gn.constraints(z - d)) / 2
    # Central differences err by O(|d|^2 c''') ~1e-12 relative to the stiff strings' 1e2 N entries.
    assert np.abs(J @ d - central).max() <= 1e-6 * np.abs(central).max()


def test_reduced_gradient_is_the_derivative_along_the_constraints(puppet):
    """``dJ/dw . d`` equals the central difference of ``J(rollout(z + e d))``: the costates are exact."""
    setup, transcription, gn = puppet
    z = transcription.initial_vector(random_start(setup, 5))
    rng = np.random.default_rng(5)
    L = transcription.layout
    d = np.zeros(z.size)
    d[L.u.ravel()] = rng.standard_normal(L.u.size) * 0.01
    d[L.c] = rng.standard_normal(L.c.size) * 0.01
    step = 1e-5
    central = (gn.cost(gn.rollout(z + step * d)) - gn.cost(gn.rollout(z - step * d))) / (2 * step)
    # The rollouts hold the constraints to ~1e-12, far below the O(step^2) = 1e-10 difference error.
    assert gn.reduced_gradient(z) @ d == pytest.approx(central, rel=1e-5)


def test_first_order_residual_is_the_papers_costate_residual_on_the_trapezoid():
    problem = oscillator_problem(num_knots=41, R_v=1.0)
    transcription = Transcription(problem, rollout="discrete")
    solution = transcription.solve(solver="gauss_newton", tolerance=1e-10, max_iterations=3)
    gn = GaussNewtonSQP(transcription)
    at = gn.rollout(transcription.initial_vector(InitialGuess(u=solution.u, theta=solution.theta)))
    start = transcription.initial_vector(InitialGuess())
    # Two routes to the same discrete costates (the trapezoid's adjoint (27), and the multipliers of the
    # program's defects): equal to roundoff.
    assert gn.first_order_residual(at, start) == pytest.approx(fonc_residual(problem, solution), rel=1e-9)


def test_the_optimum_converges_to_the_trapezoids_limit_faster():
    """Both schemes' optimal costs approach one limit; Hermite-Simpson's at a quarter of the knots is closer."""
    reference = Reference.from_function(lambda tau: np.cos(1.5 * tau), 4.0, 4001)  # smooth at every mesh here

    def cost(scheme, knots):
        problem = TrackingProblem(
            DampedOscillator(omega0=2.0, zeta=0.3),
            reference,
            x0=[1.0, 0.0],
            Q=10.0,
            R_u=0.1,
            R_v=1.0,
            num_knots=knots,
            scheme=scheme,
        )
        solution = solve(problem, solver="gauss_newton", tolerance=1e-10)
        assert solution.status.converged, solution.message
        return solution.cost

    limit = cost(HERMITE_SIMPSON, 161)
    trapezoid = [cost(TRAPEZOID, knots) for knots in (41, 81, 161)]
    gaps = np.abs(np.array(trapezoid) - limit)
    assert gaps[2] < gaps[1] < gaps[0]  # the trapezoid closes in on the Hermite-Simpson limit
    assert abs(cost(HERMITE_SIMPSON, 41) - limit) < gaps[2]


def test_the_answer_trajectory_reads_a_hermite_simpson_input_as_its_quadratic():
    from workbench.referee.trajectory import AnswerTrajectory

    tau = HERMITE_SIMPSON.points(np.array([0.0, 0.4, 1.0]))
    quadratic = lambda s: 1.0 - 2.0 * s + 3.0 * s**2  # noqa: E731 - one quadratic, exact on each interval
    system = DampedOscillator()
    traj = AnswerTrajectory(
        tau, np.zeros((5, 2)), quadratic(tau)[:, None], np.ones(5), system, input_interpolation="quadratic"
    )
    s = np.linspace(0.0, 1.0, 37)
    np.testing.assert_allclose(traj.u_at(s)[:, 0], quadratic(s), rtol=0, atol=1e-14)
    assert traj.u_at(0.7)[0] == pytest.approx(quadratic(0.7), abs=1e-14)


def test_the_answer_trajectory_reads_a_hermite_simpson_rate_as_its_quadratic_and_integrates_it():
    # The scheme collocates v f at an interval's three points: its v is the quadratic through them, and
    # t = int v the cubic.  A quadratic v is reproduced exactly, t to roundoff, and tau_of_t inverts t_at
    # on both the array and the scalar (simulator) paths.
    from workbench.referee.trajectory import AnswerTrajectory

    tau = HERMITE_SIMPSON.points(np.array([0.0, 0.2, 0.5]))
    rate = lambda s: 1.0 + 0.5 * s + 2.0 * s**2  # noqa: E731
    W = lambda s: s + 0.25 * s**2 + 2.0 * s**3 / 3.0  # noqa: E731 - int_0^s rate
    traj = AnswerTrajectory(
        tau, np.zeros((5, 2)), np.zeros((5, 1)), rate(tau), DampedOscillator(), input_interpolation="quadratic"
    )
    s = np.linspace(0.0, 0.5, 37)
    np.testing.assert_allclose(traj.v_at(s), rate(s), rtol=0, atol=1e-15)
    np.testing.assert_allclose(traj.t_at(s), W(s), rtol=0, atol=1e-15)
    np.testing.assert_allclose(traj.t_knots, W(tau), rtol=0, atol=1e-15)
    np.testing.assert_allclose(traj.tau_of_t(W(s)), s, rtol=0, atol=1e-14)
    assert max(abs(traj.tau_of_t(float(w)) - x) for w, x in zip(W(s), s)) <= 1e-14
    # A rate whose quadratic dips to 0 inside an interval has no increasing t: refused, naming the interval.
    dipping = np.array(
        [1.0, 0.02, 3.0, 1.0, 1.0]
    )  # v = 1 - 5.92 s + 7.92 s^2 on the first interval: -0.11 at sigma = 0.37
    with pytest.raises(InputError, match=r"inside \[0, 0.2\] s"):
        AnswerTrajectory(
            tau, np.zeros((5, 2)), np.zeros((5, 1)), dipping, DampedOscillator(), input_interpolation="quadratic"
        )


def test_a_hermite_simpson_answer_is_reproduced_at_fourth_order_by_the_referee():
    """The scheme's states under sampled inputs, re-simulated (DOP853, rtol 1e-10) under the quadratic input
    they stand for: the drift falls as H^4 (observed order 3.93 from 21 to 41 knots)."""
    from tests.test_refinement import sampled_answer
    from workbench.referee.resimulation import resimulate_open_loop

    drifts = []
    for knots in (21, 41):
        problem, answer = sampled_answer(HERMITE_SIMPSON, knots)
        drifts.append(resimulate_open_loop(answer, problem, with_growth_rate=False).max_drift)
    assert np.log2(drifts[0] / drifts[1]) > 3.6, drifts
