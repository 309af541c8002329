"""The three re-simulations of an answer (workbench.referee.resimulation) against closed forms and known answers.

Closed forms on the scalar ``x' = a x + u``, ``y = x``: with ``u`` linear between knots the exact
motion is known in each interval, so an exact answer can be written down; its open-loop and windowed
re-simulations must reproduce it to the integrator's tolerance (DOP853, rtol 1e-10: drift <= 1e-8
for states O(1) amplified at most e^3.5), its cost to the quadrature's (Simpson on h/10: ~1e-10
relative), its growth rate is ``a`` exactly, and the tracking LQR's gain and closed-loop decay are
the discrete algebraic Riccati equation's on the fine grid (and so, to O(lambda delta), the continuous
one's, ``a + lambda``, ``lambda = sqrt(a^2 + Q/R)``), and a perturbation decays at ``K - a``.

Answers of the optimiser (SNOPT on the transcription, deterministic) for the faithfulness tests:
"faithful" is a drift below ``FAITHFUL`` times the RMS of the answer's output.  The trapezoid's
relative error on an oscillation of ``omega`` is ``(omega h)^2 / 12``: 3.7e-4 for the oscillator
(omega 2 rad/s) on 121 knots over 4 s, 0.14 on 9 knots; ``FAITHFUL = 2e-3`` sits 5 times above the
first (measured 1.8e-4 windowed, 8e-4 open loop) and far below the second (measured 7e-2 windowed).
"""

import json

import numpy as np
import pytest
from scipy.integrate import quad

from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import TrackingSolution
from workbench.optim.transcription import Transcription
from workbench.referee.resimulation import (
    SCIPY_RTOL,
    growth_rate,
    resimulate_closed_loop,
    resimulate_open_loop,
    resimulate_windowed,
    tvlqr_gains,
)
from workbench.referee.trajectory import INTERPOLATION
from workbench.systems.base import FunctionSystem
from workbench.systems.examples import DampedOscillator

FAITHFUL = 2e-3


def scalar_system(a: float) -> FunctionSystem:
    """``x' = a x + u``, ``y = x``, with exact Jacobians and a symbolic ``f`` (the transcription keeps it in C++)."""
    system = FunctionSystem(
        1,
        1,
        1,
        f_fn=lambda x, u, t: a * x + u,
        f_jac=lambda x, u, t: (np.array([[a]]), np.array([[1.0]]), np.zeros(1)),
        C=np.array([[1.0]]),
        name=f"x' = {a:g} x + u",
    )
    system.f_symbolic = lambda x, u, t: a * x + u
    return system


def exact_scalar_motion(a, tau, u, xi, x0):
    """``x(s)`` of ``dx/ds = xi (a x + u(s))`` (u linear between knots), as a function, and its knot values."""
    h = np.diff(tau)
    alpha = xi * a
    x = np.empty(tau.size)
    x[0] = x0

    def within(k, x_k, s):
        b0, b1 = xi * u[k], xi * (u[k + 1] - u[k]) / h[k]
        e = np.exp(alpha * s)
        return e * x_k + b0 * (e - 1) / alpha + b1 * (e - 1 - alpha * s) / alpha**2

    for k in range(tau.size - 1):
        x[k + 1] = within(k, x[k], h[k])

    def motion(s):
        k = min(max(int(np.searchsorted(tau, s, side="right")) - 1, 0), tau.size - 2)
        return within(k, x[k], s - tau[k])

    return motion, x


def answer(problem: TrackingProblem, x, u, v) -> TrackingSolution:
    """A :class:`TrackingSolution` of given knot values, its cost by the transcription's quadrature."""
    tau = problem.tau
    x = np.asarray(x, float).reshape(tau.size, -1)
    u = np.asarray(u, float).reshape(tau.size, -1)
    v = np.asarray(v, float) * np.ones(tau.size)
    y = x @ problem.system.output_matrix.T
    target = problem.reference(tau)
    terms = {**problem.quadrature_cost_terms(y - target, u, v), "output_warp": 0.0}
    w = np.concatenate([[0.0], np.cumsum(np.diff(tau) * (v[:-1] + v[1:]) / 2)])
    return TrackingSolution(
        tau=tau,
        x=x,
        u=u,
        v=v,
        w=w,
        theta=v,
        c=None,
        y=y,
        target=target,
        cost=float(sum(terms.values())),
        cost_terms=terms,
        initial_cost=float("nan"),
        solver="closed form",
        status="converged",
        message="",
        iterations=0,
        solve_seconds=0.0,
    )


def exact_scalar_answer(a=0.9, xi=1.3, T=3.0, N=31, R_u=0.1, R_v=0.2, **bounds):
    """The exact answer on ``N`` knots of ``x' = a x + u`` under ``u = sin 2 tau`` and the linear warp ``v = xi``."""
    system = scalar_system(a)
    tau = np.linspace(0.0, T, N)
    reference = Reference(tau, np.cos(1.5 * tau))  # on the knots: its kinks are knots, which the quadrature respects
    problem = TrackingProblem(system, reference, x0=np.array([0.2]), Q=2.0, R_u=R_u, R_v=R_v, num_knots=N, **bounds)
    u = np.sin(2 * tau)
    motion, x = exact_scalar_motion(a, tau, u, xi, 0.2)
    return problem, answer(problem, x, u, xi), motion


def exact_cost(problem, motion, xi):
    """The cost (5) of the exact motion by adaptive quadrature of its closed form, interval by interval."""
    tau = problem.tau
    u = lambda s: np.interp(s, tau, np.sin(2 * tau))  # noqa: E731
    r = lambda s: np.interp(s, tau, np.cos(1.5 * tau))  # noqa: E731
    Q, R = float(problem.Q[0, 0]), float(problem.R_u[0, 0])

    def integrand(s):
        return Q * (motion(s) - r(s)) ** 2 + xi * R * u(s) ** 2 + problem.R_v * (xi - 1.0) ** 2

    return sum(quad(integrand, a, b, epsabs=1e-14, epsrel=1e-13)[0] for a, b in zip(tau[:-1], tau[1:]))


# ---------------------------------------------------------------------- closed forms
def test_open_loop_of_an_exact_answer_reproduces_it_and_its_exact_cost():
    problem, solution, motion = exact_scalar_answer()
    result = resimulate_open_loop(solution, problem)
    assert result.completed and result.kind == "open_loop"
    assert result.rms_drift < 1e-8 and result.max_drift < 1e-8
    np.testing.assert_allclose(result.x[:, 0], [motion(s) for s in result.tau], rtol=0, atol=1e-8)
    assert result.cost == pytest.approx(exact_cost(problem, motion, 1.3), rel=1e-8)
    # the trapezoid on 31 knots misses the exact cost by O(h^2): that is what cost_relative_error reports
    assert result.cost_relative_error == pytest.approx(abs(result.cost - solution.cost) / solution.cost, rel=1e-12)
    assert 1e-5 < result.cost_relative_error < 1e-2
    assert result.interpolation == INTERPOLATION and result.accuracy == SCIPY_RTOL and "DOP853" in result.integrator
    # system time: the linear warp v = 1.3 runs the system 1.3 times faster
    np.testing.assert_allclose(result.t, 1.3 * result.tau, rtol=0, atol=1e-12)


def test_windowed_restarts_from_the_answer_every_window_and_reproduces_an_exact_answer():
    problem, solution, motion = exact_scalar_answer()
    result = resimulate_windowed(solution, problem, window=0.5)
    assert result.restarts == (0, 5, 10, 15, 20, 25)  # knots every 0.1 s: 0.5 s windows
    assert result.rms_drift < 1e-8 and result.max_drift < 1e-8
    assert result.cost == pytest.approx(exact_cost(problem, motion, 1.3), rel=1e-8)
    assert result.settings["window_seconds"] == 0.5


def test_growth_rate_of_a_scalar_linear_system_is_its_pole_under_any_warp():
    for a in (-0.7, 0.9):
        problem, solution, _ = exact_scalar_answer(a=a)
        solution.v = 0.6 + 0.8 * np.sin(problem.tau) ** 2  # a warp that is not linear: Phi = exp(a W(T)) still
        solution.w = np.concatenate([[0.0], np.cumsum(np.diff(problem.tau) * (solution.v[:-1] + solution.v[1:]) / 2)])
        assert growth_rate(solution, problem) == pytest.approx(a, abs=1e-9)


def test_open_loop_drift_of_an_unstable_linear_system_grows_as_its_pole_predicts():
    # an answer whose knot states are off by eps at the start: x_sim - x_answer = eps e^(a xi tau)
    problem, solution, _ = exact_scalar_answer(a=0.9, xi=1.0)
    eps = 1e-3
    shifted = answer(problem, solution.x + eps * np.exp(0.9 * problem.tau)[:, None], solution.u, 1.0)
    result = resimulate_open_loop(shifted, problem)
    np.testing.assert_allclose(result.knot_drift, eps * np.exp(0.9 * problem.tau), rtol=1e-6)
    assert result.max_drift == pytest.approx(eps * np.exp(0.9 * 3.0), rel=1e-6)
    assert result.growth_rate == pytest.approx(0.9, abs=1e-9)


def test_closed_loop_gain_is_the_riccati_solution_and_sets_the_decay_of_a_perturbation():
    a, Q, R = 0.9, 2.0, 0.02
    problem, solution, motion = exact_scalar_answer(a=a, xi=1.0, N=61, R_u=R, R_v=0.0)
    tau, K = tvlqr_gains(solution, problem)
    # mid-horizon the recursion has converged to the discrete algebraic Riccati equation's gain, in closed
    # form for a scalar: step delta, A = e^(a delta), B = (A - 1)/a (zero-order hold), weights (Q, R) delta
    # (Q with the default 1e-6 floor on every state)
    delta = tau[1] - tau[0]
    Ad, Bd, Qd, Rd = np.exp(a * delta), np.expm1(a * delta) / a, Q * (1 + 1e-6) * delta, R * delta
    b = Rd - Qd * Bd**2 - Ad**2 * Rd
    P = (-b + np.sqrt(b * b + 4 * Bd**2 * Qd * Rd)) / (2 * Bd**2)
    gain = Bd * P * Ad / (Rd + Bd**2 * P)
    middle = np.abs(tau - 1.5).argmin()
    assert K[middle, 0, 0] == pytest.approx(gain, rel=1e-9)
    # ... which tends to the continuous one, a + sqrt(a^2 + Q/R), as delta -> 0: O(lambda delta) = 5 % here
    assert gain == pytest.approx(a + np.sqrt(a * a + Q / R), rel=0.05)
    # unperturbed: the feedback sees only the Hermite nominal's O(h^4) error
    assert resimulate_closed_loop(solution, problem).feedback_ratio < 1e-4
    # perturbed: x - x_answer obeys e' = (a - K) e, so it decays at K - a
    eps = 0.01
    result = resimulate_closed_loop(solution, problem, start_offset=[eps])
    deviation = result.x[:, 0] - np.array([motion(s) for s in result.tau])
    early, late = np.abs(result.tau - 0.1).argmin(), np.abs(result.tau - 0.4).argmin()  # e >> the nominal error
    rate = np.log(deviation[early] / deviation[late]) / (result.tau[late] - result.tau[early])
    assert rate == pytest.approx(gain - a, rel=1e-3)
    assert result.knot_drift[0] == pytest.approx(eps) and result.max_drift == pytest.approx(eps)
    assert result.feedback_ratio > 0.01 and result.settings["start_offset_norm"] == pytest.approx(eps)


def test_closed_loop_keeps_the_inputs_within_their_bounds():
    problem, solution, _ = exact_scalar_answer(a=0.9, xi=1.0, N=61, R_u=0.02, R_v=0.0, u_min=-1.02, u_max=1.02)
    result = resimulate_closed_loop(solution, problem, start_offset=[0.2])  # asks for u = -K 0.2 = -2 at once
    assert result.u.max() <= 1.02 + 1e-15 and result.u.min() >= -1.02 - 1e-15
    assert np.any(np.isclose(np.abs(result.u), 1.02))  # the perturbation asks for more: clipped


def test_closed_loop_on_another_plant_simulates_that_plant_with_the_answers_gains():
    problem, solution, _ = exact_scalar_answer(a=0.9, xi=1.0, N=61, R_u=0.02, R_v=0.0)
    nominal = resimulate_closed_loop(solution, problem)
    changed = resimulate_closed_loop(solution, problem, plant=scalar_system(0.9 * 1.05))
    assert changed.settings["plant"] == "x' = 0.945 x + u" and changed.settings["gains_from"] == "x' = 0.9 x + u"
    assert changed.feedback_ratio > 10 * nominal.feedback_ratio
    # the feedback holds the changed plant on the answer: drift ~ 5 % of a x over the loop's bandwidth
    assert changed.max_drift < 0.05 * np.abs(solution.x).max() * 0.9 / 10.0


def test_a_simulation_that_blows_up_is_reported_not_raised():
    system = FunctionSystem(
        1,
        1,
        1,
        f_fn=lambda x, u, t: x**2 + u,
        f_jac=lambda x, u, t: (2 * x[None, :], np.ones((1, 1)), np.zeros(1)),
        C=[[1]],
    )
    tau = np.linspace(0.0, 2.0, 11)
    problem = TrackingProblem(system, Reference(tau, np.zeros(11)), x0=np.array([1.0]), num_knots=11)
    solution = answer(problem, np.ones(11), np.zeros(11), 1.0)  # x = 1/(1 - t) blows up at t = 1
    result = resimulate_open_loop(solution, problem, with_growth_rate=False)
    assert not result.completed and "failed" in result.message
    assert result.cost == np.inf and result.rms_drift == np.inf and result.cost_relative_error == np.inf
    assert np.isnan(result.x[-1, 0])
    json.dumps(result.summary())


def test_summary_is_json_with_the_issues_keys():
    problem, solution, _ = exact_scalar_answer()
    summary = resimulate_open_loop(solution, problem).summary()
    text = json.dumps(summary)
    for key in ("cost", "cost_relative_error", "rms_drift", "max_drift", "growth_rate", "integrator", "accuracy"):
        assert key in summary
    assert "feedback_ratio" not in summary and "interpolation" in text
    assert "feedback_ratio" in resimulate_closed_loop(solution, problem).summary()


# ---------------------------------------------------------------------- answers of the optimiser
@pytest.fixture(scope="module")
def oscillator_answers():
    """The damped oscillator tracking a reference, solved by SNOPT on 9 and on 121 knots over 4 s."""
    system = DampedOscillator(omega0=2.0, zeta=0.2)
    reference = Reference.from_function(lambda t: np.sin(1.5 * t) * (1 - np.exp(-2 * t)), 4.0, 201)
    out = {}
    for N in (9, 121):
        problem = TrackingProblem(
            system, reference, x0=np.zeros(2), Q=1.0, R_u=1e-3, R_v=0.1, num_knots=N, v_min=0.5, v_max=2.0
        )
        solution = Transcription(problem).solve(solver="snopt")
        assert solution.success
        out[N] = (problem, solution, float(np.sqrt(np.mean(solution.y**2))))
    return out


def test_an_answer_on_too_few_knots_is_flagged_by_the_windowed_check(oscillator_answers):
    problem, solution, scale = oscillator_answers[9]
    coarse = resimulate_windowed(solution, problem)
    assert coarse.rms_drift > 10 * FAITHFUL * scale
    problem, solution, scale = oscillator_answers[121]
    fine = resimulate_windowed(solution, problem)
    assert fine.rms_drift < FAITHFUL * scale
    assert fine.cost_relative_error < 1e-2 < coarse.cost_relative_error


def test_a_stable_answer_passes_open_loop(oscillator_answers):
    problem, solution, scale = oscillator_answers[121]
    result = resimulate_open_loop(solution, problem)
    assert result.growth_rate < 0  # the damped oscillator forgets perturbations
    assert result.rms_drift < FAITHFUL * scale and result.cost_relative_error < 1e-2


def test_an_unstable_faithful_answer_fails_open_loop_and_passes_windowed_and_closed_loop():
    a, T, N = 3.0, 4.0, 201
    reference = Reference.from_function(lambda t: np.sin(2 * t), T, 201)
    problem = TrackingProblem(
        scalar_system(a), reference, x0=np.zeros(1), Q=1.0, R_u=1e-2, R_v=0.1, num_knots=N, v_min=0.5, v_max=2.0
    )
    solution = Transcription(problem).solve(solver="snopt")
    assert solution.success
    scale = float(np.sqrt(np.mean(solution.y**2)))
    open_loop = resimulate_open_loop(solution, problem)
    assert open_loop.growth_rate == pytest.approx(a, rel=1e-9)
    assert open_loop.rms_drift > 100 * FAITHFUL * scale  # the O(h^2) trapezoid error, amplified e^(3 w(T))
    windowed = resimulate_windowed(solution, problem)
    assert windowed.rms_drift < FAITHFUL * scale and windowed.cost_relative_error < 1e-2
    closed = resimulate_closed_loop(solution, problem)
    assert closed.rms_drift < FAITHFUL * scale and closed.cost_relative_error < 1e-2
    assert closed.feedback_ratio < 1e-2
