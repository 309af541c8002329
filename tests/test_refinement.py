"""Mesh refinement: an answer warm-starts the same problem on a mesh twice as fine, read as its scheme reads it;
its local errors (each interval re-simulated from the answer) are the closed form's one-interval errors, shrink at
the scheme's local order, and the mesh adapted to them brings every interval below the tolerance."""

import numpy as np
import pytest
import scipy.linalg

from tests.test_transcription import oscillator_problem
from workbench.errors import DimensionError, InputError
from workbench.optim.linear_rows import clip_to_rate
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.schemes import HERMITE_SIMPSON, TRAPEZOID
from workbench.optim.solution import InitialGuess
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription
from workbench.referee.refinement import adapted_mesh, halved_mesh, local_errors, warm_start, window_drift
from workbench.warps.time import LinearWarp


def test_halved_mesh_keeps_the_knots_and_adds_every_midpoint():
    knots = np.array([0.0, 0.1, 0.4, 1.0])
    fine = halved_mesh(knots)
    np.testing.assert_array_equal(fine[0::2], knots)
    np.testing.assert_allclose(fine[1::2], [0.05, 0.25, 0.7], rtol=0, atol=1e-15)
    with pytest.raises(InputError, match="strictly increasing"):
        halved_mesh(np.array([0.0, 0.0, 1.0]))


def test_clip_to_rate_is_the_identity_inside_and_bounds_every_chord():
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.05, 0.1, 30))
    u = np.cumsum(rng.normal(scale=0.3, size=(30, 2)), axis=0)
    rate = np.array([1.0, 4.0])
    clipped = clip_to_rate(u, t, rate, margin=0.98)
    assert np.all(np.abs(np.diff(clipped, axis=0)) <= 0.98 * rate * np.diff(t)[:, None] + 1e-15)
    assert np.array_equal(clipped[0], u[0])
    inside = clip_to_rate(clipped, t, rate, margin=1.0)  # already inside: unchanged
    np.testing.assert_array_equal(inside, clipped)


@pytest.mark.parametrize(
    "scheme, knots", [(TRAPEZOID, 21), (HERMITE_SIMPSON, 11)], ids=["trapezoid", "hermite_simpson"]
)
def test_a_converged_answer_warm_starts_the_finer_mesh_near_its_optimum(scheme, knots):
    # With an input-rate bound that binds (so the warm start has to be brought inside it), u(0) fixed and a
    # linear warp.  The bound makes u' bang-bang, with kinks between mesh points, so the optimum converges at
    # first order only (measured with SNOPT: trapezoid 2.674 / 2.725 / 2.742 on 21 / 41 / 81 knots,
    # Hermite-Simpson 2.746 / 2.741 / 2.747 on 11 / 21 / 41): the finer optimum is within 2 % (trapezoid)
    # and 0.2 % (Hermite-Simpson) of the coarse one.  (A nonparametric warp converges far slower under the
    # bound: a rate spike at one point buys two chords system time at a cost R_v h V^2 that a coarse mesh
    # makes cheap; measured 1.10 / 1.61 / 1.84 on the trapezoid.)
    fields = dict(R_v=0.2, u_rate_max=1.0, u_initial=0.0, scheme=scheme, time_warp=LinearWarp(), v_min=0.5)
    coarse_problem = oscillator_problem(num_knots=knots, **fields)
    coarse = Transcription(coarse_problem).solve(solver="gauss_newton", tolerance=1e-10, max_iterations=500)
    assert coarse.status is SolveStatus.CONVERGED, coarse.message
    fine_problem = oscillator_problem(
        num_knots=2 * knots - 1, knots=halved_mesh(np.linspace(0.0, 4.0, knots)), **fields
    )
    guess = warm_start(coarse, coarse_problem, fine_problem)
    transcription = Transcription(fine_problem)
    z = transcription.initial_vector(guess)
    assert transcription.linear_rows.violation(z) == 0.0 and z[transcription.layout.u[0, 0]] == 0.0
    # The coarse points are every other fine point (the halved knots, and for Hermite-Simpson their midpoints):
    # there the guess's rate is the answer's.
    np.testing.assert_allclose(guess.v[0::2], coarse.v, rtol=0, atol=1e-12)
    assert fine_problem.num_points == 2 * coarse_problem.num_points - 1
    fine = transcription.solve(guess, solver="gauss_newton", tolerance=1e-10, max_iterations=500)
    assert fine.status is SolveStatus.CONVERGED, fine.message
    change = abs(fine.cost - coarse.cost) / coarse.cost
    tolerance = 3e-2 if scheme is TRAPEZOID else 3e-3
    assert change < tolerance, change
    shorter = TrackingProblem(
        coarse_problem.system, Reference.from_function(np.cos, 2.0, 21), x0=[1.0, 0.0], num_knots=11
    )
    with pytest.raises(InputError, match="spans 2 s, the answer's 4 s"):
        warm_start(coarse, coarse_problem, shorter)


def sampled_answer(scheme, num_knots: int, knots=None):
    """The scheme's own states under ``u = sin(2 tau)`` sampled at its points (``v = 1``), as an answer."""
    from types import SimpleNamespace

    problem = oscillator_problem(num_knots=num_knots, scheme=scheme, knots=knots)
    transcription = Transcription(problem, rollout="discrete")
    u = np.sin(2.0 * problem.tau)[:, None]
    z = transcription.initial_vector(InitialGuess(u=u))
    L = transcription.layout
    x = z[L.x]
    answer = SimpleNamespace(
        tau=problem.tau, x=x, u=u, v=np.ones(problem.num_points), w=z[L.t], theta=z[L.theta], c=None,
        y=x[:, :1], target=problem.reference_on_knots(), cost=transcription.cost(z),
        cost_terms=transcription.cost_terms(x, u, z[L.theta], None),
    )  # fmt: skip
    return problem, answer


def exact_interval_end(problem, answer, start: int, end: int) -> np.ndarray:
    """``x`` at point ``end`` of the oscillator started on the answer at point ``start``, in closed form.

    On the interval the input is a polynomial in ``s = tau - tau_start`` of degree <= 2 (linear for the
    trapezoid, the quadratic through the three points for Hermite-Simpson); with ``p = (u, u', u'')``,
    ``d/ds (x, p) = [[A, B e1], [0, shift]] (x, p)`` is linear and its flow over the interval one ``expm``.
    """
    A, B = problem.system.A, problem.system.Bu
    tau, u = answer.tau, answer.u[:, 0]
    H = tau[end] - tau[start]
    if end - start == 2:  # the quadratic through the ends and the midpoint, in sigma = s / H
        a, b, c = u[start], -3 * u[start] + 4 * u[start + 1] - u[end], 2 * u[start] - 4 * u[start + 1] + 2 * u[end]
        p = np.array([a, b / H, 2 * c / H**2])
    else:
        p = np.array([u[start], (u[end] - u[start]) / H, 0.0])
    M = np.zeros((5, 5))
    M[:2, :2], M[:2, 2:3] = A, B
    M[2, 3], M[3, 4] = 1.0, 1.0
    z = scipy.linalg.expm(M * H) @ np.concatenate([answer.x[start], p])
    return z[:2]


@pytest.mark.parametrize("scheme", [TRAPEZOID, HERMITE_SIMPSON], ids=["trapezoid", "hermite_simpson"])
def test_the_local_errors_are_the_closed_form_one_interval_errors(scheme):
    # DOP853 at rtol 1e-10 restarted on every interval against the exact flow: agreement to 1e-9 where the
    # errors themselves are 1e-6-1e-4 (21 knots over 4 s), so the estimator is the one-interval error itself.
    problem, answer = sampled_answer(scheme, 21)
    estimate = local_errors(answer, problem)
    ends = [int(points.max()) for _, points in scheme.stages(problem.num_points)]
    starts = [0] + ends[:-1]
    exact = np.array(
        [np.max(np.abs(exact_interval_end(problem, answer, a, b) - answer.x[b])) for a, b in zip(starts, ends)]
    )
    np.testing.assert_allclose(estimate.state_errors, exact, rtol=0, atol=1e-9)
    assert exact.min() > 1e-7  # the comparison is not of two zeros
    np.testing.assert_array_equal(estimate.knots, answer.tau[[0] + ends])
    assert estimate.order == scheme.order and estimate.largest == estimate.errors.max()


@pytest.mark.parametrize(
    "scheme, local_order", [(TRAPEZOID, 3), (HERMITE_SIMPSON, 5)], ids=["trapezoid", "hermite_simpson"]
)
def test_the_local_errors_shrink_at_the_schemes_local_order(scheme, local_order):
    # Halving every interval divides the largest local error by 2^(order + 1): measured 2.96 and 4.93 from 41 to
    # 81 knots, so +-0.25 tells the orders apart and leaves room for the pre-asymptotic term.
    largest = [local_errors(*reversed(sampled_answer(scheme, knots))).largest for knots in (41, 81)]
    assert np.log2(largest[0] / largest[1]) == pytest.approx(local_order, abs=0.25), largest


def test_the_adapted_mesh_brings_every_interval_below_the_tolerance_and_refines_only_where_needed():
    problem, answer = sampled_answer(HERMITE_SIMPSON, 11)
    estimate = local_errors(answer, problem)
    tolerance = 0.05 * estimate.largest
    assert estimate.above(tolerance) < estimate.errors.size  # some intervals are left as they are
    mesh = adapted_mesh(estimate.knots, estimate.errors, tolerance, estimate.order)
    assert set(estimate.knots.tolist()) <= set(mesh.tolist())
    kept = estimate.errors <= tolerance
    assert mesh.size - estimate.knots.size == np.sum(
        np.ceil((estimate.errors[~kept] / tolerance) ** (1 / 5) - 1e-9) - 1
    )
    finer_problem, finer_answer = sampled_answer(HERMITE_SIMPSON, mesh.size, knots=mesh)
    assert local_errors(finer_answer, finer_problem).largest <= tolerance


def test_the_adapted_mesh_refuses_what_it_cannot_refine_with_the_argument_named():
    knots = np.array([0.0, 1.0, 2.0])
    with pytest.raises(DimensionError, match="3 errors for 2 intervals"):
        adapted_mesh(knots, [1.0, 2.0, 3.0], 1.0, 4)
    with pytest.raises(InputError, match="tolerance must be > 0"):
        adapted_mesh(knots, [1.0, 2.0], 0.0, 4)
    with pytest.raises(InputError, match="finite and >= 0"):
        adapted_mesh(knots, [1.0, np.nan], 1.0, 4)
    with pytest.raises(InputError, match="strictly increasing"):
        adapted_mesh([0.0, 0.0, 1.0], [1.0, 2.0], 1.0, 4)
    np.testing.assert_array_equal(adapted_mesh(knots, [0.5, 1.0], 1.0, 4), knots)  # at the tolerance: kept


@pytest.mark.parametrize("scheme", [TRAPEZOID, HERMITE_SIMPSON], ids=["trapezoid", "hermite_simpson"])
def test_the_local_errors_carried_by_the_transition_matrix_are_the_windowed_drift_of_a_linear_system(scheme):
    # For a linear system the motion restarted on the answer errs at a window's end by exactly the sum of its
    # intervals' local errors carried there by the transition matrix (superposition); the prediction and the
    # windowed re-simulation (DOP853 at rtol 1e-10) then agree to the integrator's accuracy, 1e-10 on drifts of
    # 1e-6-1e-5 (41 knots over 4 s, windows of 0.5 s starting on knots).
    from workbench.referee.resimulation import resimulate_windowed

    problem, answer = sampled_answer(scheme, 41)
    local = local_errors(answer, problem)
    drift = window_drift(answer, problem, local)
    run = resimulate_windowed(answer, problem)
    window_ends = [int(k) for k in run.restarts[1:]] + [problem.num_points - 1]
    np.testing.assert_allclose(drift.window_ends, answer.tau[window_ends])
    measured = run.knot_drift[window_ends]
    assert measured.min() > 1e-8  # not two zeros
    np.testing.assert_allclose(drift.predicted, measured, rtol=0, atol=1e-10)
    # each interval's term is its own error as the window's end sees it: the one ending there is seen as it is
    last = int(np.searchsorted(local.knots, answer.tau[window_ends[-1]])) - 1
    assert drift.contributions[last] == pytest.approx(local.errors[last], rel=1e-12)
    with pytest.raises(DimensionError, match="not this answer's"):
        window_drift(answer, problem, local_errors(*reversed(sampled_answer(scheme, 21))))
