"""The answer between its knots as the re-simulations assume it (workbench.referee.trajectory)."""

import numpy as np
import pytest
from scipy.integrate import quad

from workbench.errors import DimensionError, InputError
from workbench.referee.trajectory import AnswerTrajectory
from workbench.systems.examples import DampedOscillator

SYSTEM = DampedOscillator(omega0=2.0, zeta=0.2)


def _trajectory(N=9, subdivisions=10, seed=4):
    rng = np.random.default_rng(seed)
    tau = np.linspace(0.0, 2.0, N)
    tau[1:-1] += rng.uniform(-0.3, 0.3, N - 2) * (tau[1] - tau[0])  # non-uniform knots, none closer than 0.4 h
    x = rng.normal(size=(N, 2))
    u = rng.normal(size=(N, 1))
    v = rng.uniform(0.5, 1.8, N)
    return AnswerTrajectory(tau, x, u, v, SYSTEM, subdivisions)


def test_inputs_and_rate_are_linear_between_knots_and_match_them_on_the_knots():
    traj = _trajectory()
    np.testing.assert_allclose(traj.u_at(traj.tau), traj.u, rtol=0, atol=1e-15)
    np.testing.assert_allclose(traj.v_at(traj.tau), traj.v, rtol=0, atol=1e-15)
    mid = 0.5 * (traj.tau[:-1] + traj.tau[1:])
    np.testing.assert_allclose(traj.u_at(mid), 0.5 * (traj.u[:-1] + traj.u[1:]), rtol=0, atol=1e-14)
    # the scalar fast path gives the array path's values
    for s in (0.0, 0.37, mid[3], 2.0):
        np.testing.assert_allclose(traj.u_at(s), traj.u_at(np.array([s]))[0], rtol=0, atol=1e-15)
        assert traj.v_at(s) == pytest.approx(float(traj.v_at(np.array([s]))[0]), abs=1e-15)


def test_system_time_is_the_integral_of_the_rate_and_its_inverse_is_exact():
    traj = _trajectory()
    for s in (0.3, 1.1, 1.99):
        integral = quad(lambda r: float(traj.v_at(r)), 0.0, s, points=traj.tau[1:-1], epsabs=1e-14)[0]
        assert traj.t_at(s) == pytest.approx(integral, abs=1e-12)
    s = np.linspace(0.0, 2.0, 301)
    np.testing.assert_allclose(traj.tau_of_t(traj.t_at(s)), s, rtol=0, atol=1e-12)
    for value in s[::37]:
        assert traj.tau_of_t(float(traj.t_at(value))) == pytest.approx(value, abs=1e-12)


def test_nominal_state_interpolates_the_knots_with_the_dynamics_slopes():
    traj = _trajectory()
    np.testing.assert_allclose(traj.x_nominal(traj.tau), traj.x, rtol=0, atol=1e-12)
    # one-sided differences into each interval, Richardson-extrapolated: error ~ step^2 x''', ~1e-7 here
    step = 1e-5
    for k in range(traj.num_knots - 1):
        s = traj.tau[k]

        def forward(e, s=s):
            return (traj.x_nominal(s + e) - traj.x_nominal(s)) / e

        slope = 2 * forward(step / 2) - forward(step)
        np.testing.assert_allclose(slope, traj.slopes[k], rtol=1e-6, atol=1e-6)


def test_nominal_state_of_a_trapezoid_answer_is_the_trapezoids_quadratic():
    # States made to satisfy the trapezoid defects: the Hermite cubic then has no cubic term.
    N, T = 6, 1.5
    tau = np.linspace(0.0, T, N)
    h = tau[1] - tau[0]
    u = np.sin(3 * tau)[:, None]
    x = np.zeros((N, 2))
    x[0] = [0.3, -0.2]
    A, B = SYSTEM.A, SYSTEM.Bu
    I2 = np.eye(2)
    for k in range(N - 1):
        x[k + 1] = np.linalg.solve(I2 - h / 2 * A, (I2 + h / 2 * A) @ x[k] + h / 2 * (B @ (u[k] + u[k + 1])))
    traj = AnswerTrajectory(tau, x, u, np.ones(N), SYSTEM, 4)
    g = np.array([SYSTEM.f(xk, uk, 0.0) for xk, uk in zip(x, u)])
    s = np.linspace(0.0, h, 7)
    quadratic = x[2] + np.outer(s, g[2]) + np.outer(s**2 / (2 * h), g[3] - g[2])
    np.testing.assert_allclose(traj.x_nominal(tau[2] + s), quadratic, rtol=0, atol=1e-12)


def test_fine_grid_holds_every_knot():
    traj = _trajectory(subdivisions=6)
    assert traj.fine_tau.size == (traj.num_knots - 1) * 6 + 1
    np.testing.assert_array_equal(traj.fine_tau[:: traj.subdivisions], traj.tau)
    assert np.all(np.diff(traj.fine_tau) > 0)


def test_bad_answers_are_refused_by_name():
    tau = np.linspace(0.0, 1.0, 5)
    with pytest.raises(InputError, match="rate v"):
        AnswerTrajectory(tau, np.zeros((5, 2)), np.zeros((5, 1)), -np.ones(5), SYSTEM)
    with pytest.raises(DimensionError, match="needs"):
        AnswerTrajectory(tau, np.zeros((5, 3)), np.zeros((5, 1)), np.ones(5), SYSTEM)
    with pytest.raises(InputError, match="subdivisions"):
        AnswerTrajectory(tau, np.zeros((5, 2)), np.zeros((5, 1)), np.ones(5), SYSTEM, subdivisions=3)
    with pytest.raises(InputError, match="non-finite"):
        AnswerTrajectory(tau, np.full((5, 2), np.nan), np.zeros((5, 1)), np.ones(5), SYSTEM)
