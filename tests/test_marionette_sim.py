"""Hanging equilibrium, energy conservation, and the Drake Diagram simulation of the marionette."""

import numpy as np
import pytest

from workbench.errors import InputError
from workbench.marionette.simulation import (
    handle_path,
    hanging_equilibrium,
    simulate_marionette,
    simulate_marionette_ivp,
)
from workbench.marionette.system import Marionette

P0 = np.array([0.18, 0.55, -0.18, 0.55, 0.10, 0.22, -0.10, 0.22])  # left-right mirror-symmetric handles


@pytest.fixture(scope="module")
def system():
    return Marionette()


@pytest.fixture(scope="module")
def equilibrium(system):
    return hanging_equilibrium(system, P0)


def test_equilibrium_is_solved_stable_and_mirror_symmetric(system, equilibrium):
    assert equilibrium.residual <= 1e-8  # the bar on the largest generalized force
    R = system.residual(equilibrium.state, None, 0.0, np.zeros(11))[0]
    assert np.abs(R).max() == pytest.approx(equilibrium.residual)
    assert equilibrium.min_stiffness > 0  # a minimum of U, so the puppet hangs (not balances)
    rho = system.points(equilibrium.q)
    # symmetric handles, symmetric figure: pelvis and head on x = 0, hands mirrored (x -> -x)
    assert abs(rho[5, 0]) < 1e-9 and abs(rho[0, 0]) < 1e-9
    np.testing.assert_allclose(rho[1], rho[3] * [-1, 1], atol=1e-9)
    np.testing.assert_allclose(rho[8], rho[9] * [-1, 1], atol=1e-9)
    # it hangs below its hand strings' ends
    assert rho[:, 1].max() < P0[1]


def test_equilibrium_moves_with_the_handles(system, equilibrium):
    shifted = hanging_equilibrium(system, P0 + np.tile([0.1, 0.05], 4))  # solved afresh from the default guess
    # translating all string ends translates the hanging figure rigidly (gravity is uniform)
    np.testing.assert_allclose(system.points(shifted.q), system.points(equilibrium.q) + [0.1, 0.05], atol=1e-8)


def test_energy_is_conserved_without_damping(system, equilibrium):
    undamped = Marionette(parameters=system.parameters.replace(mu=0.0))
    x0 = equilibrium.state.copy()
    x0[11:22] = np.random.default_rng(1).normal(size=11) * 0.5
    run = simulate_marionette_ivp(undamped, x0, lambda t: np.zeros(8), 0.5)
    energies = np.array([undamped.energy(x) for x in run.states])
    drift = np.abs(energies - energies[0]).max() / abs(energies[0])
    assert drift < 1e-4  # the bar; DOP853 at rtol 1e-11 gives ~1e-12
    # and the run is not trivially still: kinetic energy is a sizeable part of E
    assert 0.5 * x0[11:22] @ system.mass_matrix(x0[:11]) @ x0[11:22] > 0.01


def test_damping_dissipates_energy(system, equilibrium):
    x0 = equilibrium.state.copy()
    x0[11:22] = np.random.default_rng(2).normal(size=11) * 0.5
    run = simulate_marionette_ivp(system, x0, lambda t: np.zeros(8), 0.5)
    energies = np.array([system.energy(x) for x in run.states])
    # dE/dt = -mu |nu|^2 <= 0 with fixed string ends; allow integration error 1e-9 J
    assert np.all(np.diff(energies) <= 1e-9)
    assert energies[-1] < energies[0]


def test_drake_diagram_matches_reference_integrator_and_moves_the_handles(system, equilibrium):
    p_of_t, u_of_t = handle_path(P0, 0.03, 0.5)
    drake_run = simulate_marionette(system, equilibrium.state, u_of_t, 0.5, frame_dt=0.1, accuracy=1e-10)
    ivp_run = simulate_marionette_ivp(system, equilibrium.state, u_of_t, 0.5, frame_dt=0.1)
    np.testing.assert_allclose(drake_run.times, ivp_run.times)
    # the Diagram's input is a cubic fit of u sampled every 1 ms: ~1e-6 m error in p, and in the response
    np.testing.assert_allclose(drake_run.states, ivp_run.states, atol=1e-5)
    np.testing.assert_allclose(ivp_run.p[-1], p_of_t(0.5), atol=1e-9)
    assert np.abs(drake_run.q[-1] - equilibrium.q).max() > 1e-3  # it swung
    assert drake_run.sim_seconds_per_second > 0


def test_bad_string_ends_are_refused(system):
    with pytest.raises(InputError, match="string ends p"):
        hanging_equilibrium(system, np.full(8, np.nan))
    with pytest.raises(InputError, match="8 entries"):
        hanging_equilibrium(system, np.zeros(6))
