"""The marionette's referee (Drake's Simulator on the SDF's MultibodyPlant) against the closed-form model.

The closed-form model (:class:`Marionette`, the optimiser's) integrated by scipy's DOP853 at
rtol 1e-12 is exact to ~1e-12 m here; the referee's runge_kutta5 at target accuracy 1e-10 was
measured 1.2e-10 m (0.5 s) to 1.9e-10 m (1 s) from it, and 1.3e-8 m at accuracy 1e-8: the
difference is the referee's integration error (it scales with the accuracy asked for), not a
difference of the two models.  Bounds: 2e-9 m at 1e-10 (ten times the measured), and a
twentyfold drop from 1e-8 to 1e-10 (measured 110-fold).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from workbench.errors import InputError
from workbench.marionette.simulation import handle_path, hanging_equilibrium, simulate_marionette_ivp
from workbench.marionette.system import Marionette
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import TrackingSolution
from workbench.puppet.problem import DEFAULT_HANDLES
from workbench.referee.marionette_referee import (
    REFEREE_ACCURACY,
    MarionetteReferee,
    marionette_start_perturbation,
    with_string_constant,
)
from workbench.referee.resimulation import resimulate_closed_loop, resimulate_open_loop, resimulate_windowed
from workbench.referee.trajectory import AnswerTrajectory

AGREEMENT = 2e-9  # m, at the referee's default accuracy 1e-10 (see the module docstring)


@pytest.fixture(scope="module")
def system():
    return Marionette()


@pytest.fixture(scope="module")
def referee():
    return MarionetteReferee()


@pytest.fixture(scope="module")
def hanging(system):
    return hanging_equilibrium(system, DEFAULT_HANDLES).state


def _swinging(hanging):
    x0 = hanging.copy()
    x0[2:11] += 0.05 * np.sin(np.arange(9))  # every joint turned a few degrees
    x0[11:13] += [0.1, -0.1]  # the pelvis thrown sideways and down, m/s
    return x0


def _closed_form_points(system, x0, u_of_t, seconds, frames):
    run = simulate_marionette_ivp(system, x0, u_of_t, seconds, frame_dt=seconds / frames, rtol=1e-12, atol=1e-13)
    return run.times, np.array([system.points(x[:11]) for x in run.states]), run.states


def test_referee_agrees_with_the_closed_form_model_on_a_passive_motion(system, referee, hanging):
    x0 = _swinging(hanging)
    times, points, states = _closed_form_points(system, x0, lambda t: np.zeros(8), 1.0, 60)
    run = referee.simulate(x0, times)
    assert referee.accuracy == REFEREE_ACCURACY == 1e-10
    assert np.abs(run.points - points).max() < AGREEMENT
    np.testing.assert_allclose(run.states[:, 22:], states[:, 22:], rtol=0, atol=1e-15)  # handles held still
    # the plant's own kinematics give the closed form's points of the same state
    np.testing.assert_allclose(referee.points_of(states[-1]), system.points(states[-1, :11]), rtol=0, atol=1e-12)
    assert np.abs(run.points[-1] - run.points[0]).max() > 0.01  # it did swing


def test_referee_agrees_with_the_closed_form_model_on_a_driven_motion(system, referee, hanging):
    p, u = handle_path(DEFAULT_HANDLES, 0.03, 1.5, phase=np.arange(8))
    x0 = hanging.copy()
    times, points, states = _closed_form_points(system, x0, u, 1.0, 60)
    run = referee.simulate(x0, times, lambda t, x: u(t))
    assert np.abs(run.points - points).max() < AGREEMENT
    np.testing.assert_allclose(run.states[:, 22:], np.array([p(t) for t in times]), rtol=0, atol=1e-9)


def test_referee_and_closed_form_differ_by_the_integration_error_only(system, hanging):
    x0 = _swinging(hanging)
    times, points, _ = _closed_form_points(system, x0, lambda t: np.zeros(8), 0.5, 30)
    errors = {}
    for accuracy in (1e-8, 1e-10):
        run = MarionetteReferee(accuracy=accuracy).simulate(x0, times)
        errors[accuracy] = np.abs(run.points - points).max()
    assert errors[1e-10] < AGREEMENT and errors[1e-8] > 20 * errors[1e-10]


def test_referee_applies_the_string_constants_it_is_given(system, hanging):
    stiffer = with_string_constant(system, 1.05)
    assert stiffer.parameters.k1 == pytest.approx(1.05 * system.parameters.k1)
    x0 = _swinging(hanging)
    times, points, _ = _closed_form_points(stiffer, x0, lambda t: np.zeros(8), 0.5, 30)
    _, nominal, _ = _closed_form_points(system, x0, lambda t: np.zeros(8), 0.5, 30)
    run = MarionetteReferee(parameters=stiffer.parameters).simulate(x0, times)
    assert np.abs(run.points - points).max() < AGREEMENT
    assert np.abs(run.points - nominal).max() > 1e3 * AGREEMENT  # and k1 matters


def test_referee_refuses_a_plant_the_sdf_does_not_describe(system):
    heavier = system.parameters.replace(masses=system.parameters.masses * 1.1)
    with pytest.raises(InputError, match="masses"):
        MarionetteReferee(parameters=heavier)
    with pytest.raises(InputError, match="error control"):
        MarionetteReferee(integrator="explicit_euler")
    with pytest.raises(InputError, match="not a Drake scheme"):
        MarionetteReferee(integrator="rk4")


def test_start_perturbation_moves_handles_one_centimetre_and_joints_a_hundredth_radian():
    offset = marionette_start_perturbation(seed=3)
    np.testing.assert_allclose(np.linalg.norm(offset[22:].reshape(4, 2), axis=1), 0.01)
    np.testing.assert_allclose(np.abs(offset[2:11]), 0.01)
    assert not offset[:2].any() and not offset[11:22].any()
    np.testing.assert_array_equal(offset, marionette_start_perturbation(seed=3))


@pytest.fixture(scope="module")
def marionette_answer(system, hanging):
    """A faithful answer of 0.4 s, 41 knots, warped (v from 0.8 to 1.25): the closed-form model's own motion
    under the interpolated inputs, integrated by DOP853 at rtol 1e-12 in reference time."""
    N, T = 41, 0.4
    tau = np.linspace(0.0, T, N)
    rng = np.random.default_rng(11)
    u = 0.2 * rng.normal(size=(N, 8))
    v = 0.8 + 0.45 * tau / T
    traj = AnswerTrajectory(tau, np.tile(hanging, (N, 1)), u, v, system, 2)
    result = solve_ivp(
        lambda s, x: traj.v_at(s) * system.f(x, traj.u_at(s)),
        (0.0, T),
        hanging,
        method="DOP853",
        t_eval=tau,
        rtol=1e-12,
        atol=1e-13,
    )
    x = result.y.T
    y = np.array([system.h(xk) for xk in x])
    reference = Reference(tau, y + 0.01)
    problem = TrackingProblem(system, reference, x0=hanging, Q=10.0, R_u=0.02, num_knots=N, u_min=-3.0, u_max=3.0)
    w = np.concatenate([[0.0], np.cumsum(np.diff(tau) * (v[:-1] + v[1:]) / 2)])
    terms = {**problem.quadrature_cost_terms(y - reference(tau), u, v), "output_warp": 0.0}
    solution = TrackingSolution(
        tau=tau,
        x=x,
        u=u,
        v=v,
        w=w,
        theta=v,
        c=None,
        y=y,
        target=reference(tau),
        cost=float(sum(terms.values())),
        cost_terms=terms,
        initial_cost=float("nan"),
        solver="closed form",
        status="converged",
        message="",
        iterations=0,
        solve_seconds=0.0,
    )
    return problem, solution


def test_marionette_answers_are_resimulated_on_the_referee_in_system_time(marionette_answer, referee):
    problem, solution = marionette_answer
    open_loop = resimulate_open_loop(solution, problem, referee=referee)
    assert open_loop.integrator == referee.description and "MultibodyPlant" in open_loop.integrator
    assert open_loop.drift_unit.startswith("m ")
    assert open_loop.max_drift < AGREEMENT  # the referee runs in t = W(tau): the warp is applied exactly
    np.testing.assert_allclose(open_loop.t[-1], solution.w[-1], rtol=1e-12)
    assert open_loop.settings["steps"] > 0 and open_loop.growth_rate > -1.0
    windowed = resimulate_windowed(solution, problem, window=0.1, referee=referee)
    assert windowed.restarts == (0, 10, 20, 30) and windowed.max_drift < AGREEMENT
    # the same answer's cost on the fine grid, whichever way it is simulated
    assert windowed.cost == pytest.approx(open_loop.cost, rel=1e-7)


def test_marionette_closed_loop_holds_a_perturbed_start_and_a_changed_string(marionette_answer, system, referee):
    problem, solution = marionette_answer
    nominal = resimulate_closed_loop(solution, problem, referee=referee)
    # a faithful answer needs (almost) no feedback: it tracks the Hermite nominal, O(h^4) from the motion
    assert nominal.max_drift < 1e-5 and nominal.feedback_ratio < 1e-2
    offset = marionette_start_perturbation(seed=0)
    perturbed = resimulate_closed_loop(solution, problem, start_offset=offset, plant=with_string_constant(system, 1.05))
    assert perturbed.completed and perturbed.settings["k1"] == pytest.approx(1.05 * system.parameters.k1)
    assert perturbed.feedback_ratio > 10 * nominal.feedback_ratio
    assert np.all(np.abs(perturbed.u) <= 3.0)
    # the start is 4 mm off at the points (0.01 rad on every joint); the loop brings it back
    assert perturbed.knot_drift[0] > 1e-3 and perturbed.knot_drift[-1] < 0.25 * perturbed.knot_drift[0]
