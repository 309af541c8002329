"""The marionette's closed-form dynamics (paper eqs. 52-54) against Drake's MultibodyPlant and finite differences."""

import numpy as np
import pytest

from workbench.errors import DimensionError, InputError
from workbench.marionette.body_plan import STRINGS
from workbench.marionette.model import load_marionette_plant, marionette_body_name
from workbench.marionette.system import Marionette, StringForces
from workbench.systems.base import ControlSystem

# Drake and the closed form compute the same sums in a different order: agreement to
# 1e-9 (the bar) leaves room for rounding of O(1) quantities, ~1e-16 each.
DRAKE_TOL = 1e-9
# central differences with step 1e-6 on O(1..1e3) functions: truncation ~1e-12 * f''', rounding ~1e-10 * |f|.
FD_STEP = 1e-6
FD_REL_TOL = 1e-6


@pytest.fixture(scope="module")
def system():
    return Marionette()


@pytest.fixture(scope="module")
def drake():
    plant, _ = load_marionette_plant()
    return plant, plant.CreateDefaultContext()


def _hanging_state(system, rng, spread=0.3):
    """A random state whose strings are near their rest lengths (where the optimiser works)."""
    q = rng.normal(size=11) * spread
    rho = system.points(q)
    p = np.zeros((4, 2))
    for i, (k, j) in enumerate(STRINGS):
        p[j] = rho[k] + [0.0, system.parameters.rest_lengths[i]] + rng.normal(size=2) * 0.01
    return np.concatenate([q, rng.normal(size=11), p.ravel()])


def _to_drake(par, v):
    out = np.zeros(11)
    out[par.drake_q_index] = v
    return out


def test_mass_matrix_bias_gravity_and_point_jacobians_match_multibody_plant(system, drake):
    from pydrake.multibody.tree import JacobianWrtVariable

    plant, ctx = drake
    par = system.parameters
    idx = par.drake_q_index
    rng = np.random.default_rng(20240501)
    zero = np.zeros(11)
    for _ in range(5):
        q, nu = rng.normal(size=11), rng.normal(size=11)
        plant.SetPositions(ctx, _to_drake(par, q))
        plant.SetVelocities(ctx, _to_drake(par, nu))
        M_drake = plant.CalcMassMatrix(ctx)[np.ix_(idx, idx)]
        np.testing.assert_allclose(system.mass_matrix(q), M_drake, rtol=0, atol=DRAKE_TOL)
        Cnu = system.inverse_dynamics(q, nu, np.zeros(8), zero, gravity=False, strings=False, damping=False)
        np.testing.assert_allclose(Cnu, plant.CalcBiasTerm(ctx)[idx], rtol=0, atol=DRAKE_TOL)
        tau_g = -system.inverse_dynamics(q, zero, np.zeros(8), zero, strings=False, damping=False)
        np.testing.assert_allclose(tau_g, plant.CalcGravityGeneralizedForces(ctx)[idx], rtol=0, atol=DRAKE_TOL)
        # Drake's forward dynamics (gravity, joint damping = the paper's mu nu, no strings) solves our R = 0
        xdot = plant.EvalTimeDerivatives(ctx).CopyToVector()
        a_drake = xdot[plant.num_positions() :][idx]
        R = system.inverse_dynamics(q, nu, np.zeros(8), a_drake, strings=False)
        np.testing.assert_allclose(R, 0.0, atol=DRAKE_TOL * max(1.0, np.abs(a_drake).max()))
        J = system.point_jacobians(q)
        rho = system.points(q)
        for k in range(10):
            body = plant.GetBodyByName(marionette_body_name(k))
            J_drake = plant.CalcJacobianTranslationalVelocity(
                ctx,
                JacobianWrtVariable.kV,
                body.body_frame(),
                body.default_com(),
                plant.world_frame(),
                plant.world_frame(),
            )
            np.testing.assert_allclose(J[k], J_drake[[0, 2]][:, idx], rtol=0, atol=DRAKE_TOL)
            position = plant.EvalBodyPoseInWorld(ctx, body).multiply(body.default_com())
            np.testing.assert_allclose(rho[k], position[[0, 2]], rtol=0, atol=DRAKE_TOL)
            assert abs(position[1]) < DRAKE_TOL  # the figure stays in the x-z plane


def test_residual_jacobians_match_central_differences(system):
    rng = np.random.default_rng(7)
    for _ in range(3):
        x = _hanging_state(system, rng)
        a = rng.normal(size=11)
        R, R_x, R_u, R_t, R_F = system.residual(x, np.zeros(8), 0.0, a)
        fd = np.empty((11, 30))
        for i in range(30):
            d = np.zeros(30)
            d[i] = FD_STEP
            fd[:, i] = (system.residual(x + d, None, 0.0, a)[0] - system.residual(x - d, None, 0.0, a)[0]) / (
                2 * FD_STEP
            )
        scale = max(1.0, np.abs(fd).max())
        np.testing.assert_allclose(R_x, fd, rtol=0, atol=FD_REL_TOL * scale)
        fd_F = np.empty((11, 11))
        for i in range(11):
            d = np.zeros(11)
            d[i] = FD_STEP
            fd_F[:, i] = (system.residual(x, None, 0.0, a + d)[0] - system.residual(x, None, 0.0, a - d)[0]) / (
                2 * FD_STEP
            )
        np.testing.assert_allclose(R_F, fd_F, rtol=0, atol=FD_REL_TOL * scale)
        assert R_u.shape == (11, 8) and not R_u.any() and R_t.shape == (11,) and not R_t.any()


def test_residual_vanishes_at_the_accelerations_of_f(system):
    rng = np.random.default_rng(3)
    x = _hanging_state(system, rng)
    a = system.f(x, np.zeros(8))[11:22]
    R = system.residual(x, None, 0.0, a)[0]
    assert np.abs(R).max() < 1e-10 * max(1.0, np.abs(system.residual(x, None, 0.0, np.zeros(11))[0]).max())


def test_explicit_jacobians_by_implicit_function_theorem_match_base_class_and_finite_differences(system):
    rng = np.random.default_rng(11)
    x = _hanging_state(system, rng)
    u = rng.normal(size=8)
    mine = system.f_jacobians(x, u, 0.0)
    base = ControlSystem.f_jacobians(system, x, u, 0.0)
    for a, b in zip(mine, base):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10)
    f, f_x, f_u, f_t = mine
    np.testing.assert_array_equal(f[:11], x[11:22])
    np.testing.assert_array_equal(f[22:], u)
    fd = np.empty((30, 30))
    for i in range(30):
        d = np.zeros(30)
        d[i] = FD_STEP
        fd[:, i] = (system.f(x + d, u) - system.f(x - d, u)) / (2 * FD_STEP)
    np.testing.assert_allclose(f_x, fd, rtol=0, atol=FD_REL_TOL * max(1.0, np.abs(fd).max()))
    np.testing.assert_array_equal(f_u[22:], np.eye(8))
    assert not f_t.any()


def test_output_is_point_major_positions_and_its_jacobian_matches_finite_differences(system):
    rng = np.random.default_rng(5)
    x = _hanging_state(system, rng)
    y, h_x = system.h_jacobian(x)
    np.testing.assert_array_equal(y, system.points(x[:11]).ravel())
    assert h_x.shape == (20, 30) and not h_x[:, 11:].any()
    assert set(system.output_state_indices.tolist()) == set(range(11))
    fd = np.empty((20, 30))
    for i in range(30):
        d = np.zeros(30)
        d[i] = FD_STEP
        fd[:, i] = (system.h(x + d) - system.h(x - d)) / (2 * FD_STEP)
    np.testing.assert_allclose(h_x, fd, rtol=0, atol=1e-8)


def test_the_vectorised_outputs_equal_the_per_state_output_and_jacobian(system):
    # The solvers evaluate the outputs at every point at once; the same formulas as h_jacobian, reassociated
    # by the vectorised products only, so they agree to roundoff of the O(1) m positions (1e-14).

    rng = np.random.default_rng(6)
    X = np.stack([_hanging_state(system, rng) for _ in range(5)])
    Y, H = system.outputs(X, jacobian=True)
    assert Y.shape == (5, 20) and H.shape == (5, 20, 30)
    np.testing.assert_allclose(system.outputs(X), Y, rtol=0, atol=0)
    looped_Y, looped_H = ControlSystem.outputs(system, X, jacobian=True)  # the default: h_jacobian per state
    np.testing.assert_allclose(Y, looped_Y, rtol=0, atol=1e-14)
    np.testing.assert_allclose(H, looped_H, rtol=0, atol=1e-14)
    with pytest.raises(DimensionError, match=r"outputs takes X \(N, 30\)"):
        system.outputs(X[:, :11])


def test_zero_configuration_is_the_sdf_pose(system):
    rho = system.points(np.zeros(11))
    # pelvis at the origin, head straight above it, feet below the knees (sdf/marionette.sdf)
    np.testing.assert_allclose(rho[5], [0.0, 0.0])
    np.testing.assert_allclose(rho[0], [0.0, 0.24])
    np.testing.assert_allclose(rho[8], [0.05, -0.28])
    # a quarter turn of the head rod (about +y) swings the head from +z to +x
    q = np.zeros(11)
    q[2] = np.pi / 2
    np.testing.assert_allclose(system.points(q)[0], [0.24, 0.0], atol=1e-15)


def test_string_force_pulls_toward_string_end_and_stiffens_with_stretch():
    strings = StringForces(k1=0.03, k2=100.0, rest_lengths=np.full(4, 0.3))
    direction = np.array([[0.6, -0.8]] * 4)  # mass below-right of its string end
    lengths = np.array([0.28, 0.30, 0.32, 0.34])
    delta = direction * lengths[:, None]
    force = strings.force_on_mass(delta)
    # along the string, towards p_j: anti-parallel to delta = rho_i - p_j
    unit = force / np.linalg.norm(force, axis=1)[:, None]
    np.testing.assert_allclose(unit, -direction, atol=1e-15)
    magnitude = np.linalg.norm(force, axis=1)
    assert np.all(np.diff(magnitude) > 0)
    stiffness = np.diff(magnitude) / np.diff(lengths)
    assert np.all(np.diff(stiffness) > 0)  # it stiffens: the force is convex in the stretch
    # hand value at the rest length: |F| = 2 k1 k2 l
    assert magnitude[1] == pytest.approx(2 * 0.03 * 100.0 * 0.30, rel=1e-12)
    # the Hessian is the derivative of the gradient
    _, grad, s = strings.evaluate(delta)
    H = strings.hessians(delta, s)
    for axis in range(2):
        d = np.zeros((4, 2))
        d[:, axis] = FD_STEP
        fd = (strings.evaluate(delta + d)[1] - strings.evaluate(delta - d)[1]) / (2 * FD_STEP)
        np.testing.assert_allclose(H[:, :, axis], fd, rtol=1e-7)


def test_non_finite_or_misshapen_states_are_refused(system):
    x = _hanging_state(system, np.random.default_rng(0))
    bad = x.copy()
    bad[13] = np.nan
    with pytest.raises(InputError, match="marionette state x.*non-finite.*13"):
        system.residual(bad, None, 0.0, np.zeros(11))
    bad[13] = np.inf
    with pytest.raises(InputError, match="non-finite"):
        system.f(bad, np.zeros(8))
    with pytest.raises(InputError, match="non-finite"):
        system.h_jacobian(bad)
    with pytest.raises(InputError, match="u has non-finite"):
        system.f(x, np.full(8, np.nan))
    with pytest.raises(DimensionError, match="shape \\(30,\\)"):
        system.f(x[:29], np.zeros(8))


def test_damping_enters_only_as_mu_nu(system):
    # parameters.replace gives a variant model (used for the mu = 0 energy check)
    x = _hanging_state(system, np.random.default_rng(2))
    undamped = Marionette(parameters=system.parameters.replace(mu=0.0))
    difference = system.residual(x, None, 0.0, np.zeros(11))[0] - undamped.residual(x, None, 0.0, np.zeros(11))[0]
    np.testing.assert_allclose(difference, system.parameters.mu * x[11:22], atol=1e-14)


def test_compiled_kernel_matches_numpy_reference(system):
    from workbench.marionette import kernel as marionette_kernel

    if not marionette_kernel.AVAILABLE:
        pytest.skip("numba not installed: only the numpy reference runs")
    assert system.compiled
    reference = Marionette(parameters=system.parameters, compiled=False)
    rng = np.random.default_rng(13)
    for _ in range(5):
        x = _hanging_state(system, rng)
        a = rng.normal(size=11)
        u = rng.normal(size=8)
        # same formulas, different summation order: agreement to rounding, 1e-12 relative
        for mine, ref in zip(system.residual(x, None, 0.0, a), reference.residual(x, None, 0.0, a)):
            np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))
        for mine, ref in zip(system.f_jacobians(x, u), reference.f_jacobians(x, u)):
            np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))
        np.testing.assert_allclose(
            system.f(x, u), reference.f(x, u), rtol=0, atol=1e-12 * max(1.0, np.abs(reference.f(x, u)).max())
        )
