"""The paper's small systems: analytic Jacobians against finite differences, symbolic f against numeric f."""

import numpy as np
import pytest
from pydrake.symbolic import Expression, Variable

from workbench.systems.base import FunctionSystem
from workbench.systems.examples import DampedOscillator, DrivenPendulum, SignalGenerator, VanDerPol

SYSTEMS = [
    DampedOscillator(2.0, 0.3),
    VanDerPol(1.5),
    DrivenPendulum(length=1.3, damping=0.2),
    SignalGenerator.from_function(np.sin, np.cos, lambda t: -np.sin(t)),
]


def central_differences(function, point, step=1e-6):
    point = np.asarray(point, float)
    columns = []
    for i in range(point.size):
        e = np.zeros_like(point)
        e[i] = step
        columns.append((function(point + e) - function(point - e)) / (2 * step))
    return np.array(columns).T


@pytest.mark.parametrize("system", SYSTEMS, ids=lambda s: s.name)
def test_jacobians_match_finite_differences(system):
    rng = np.random.default_rng(7)
    x, u, t = rng.normal(size=system.num_states), rng.normal(size=system.num_inputs), 0.7
    f, f_x, f_u, f_t = system.f_jacobians(x, u, t)
    # Central differences with step 1e-6 on O(1) smooth functions: truncation ~1e-12, rounding ~1e-10.
    np.testing.assert_allclose(f_x, central_differences(lambda z: system.f(z, u, t), x), atol=1e-8)
    if system.num_inputs:
        np.testing.assert_allclose(f_u, central_differences(lambda z: system.f(x, z, t), u), atol=1e-8)
    np.testing.assert_allclose(f_t, central_differences(lambda z: system.f(x, u, z[0]), [t])[:, 0], atol=1e-8)


@pytest.mark.parametrize("system", SYSTEMS, ids=lambda s: s.name)
def test_symbolic_dynamics_equal_numeric_dynamics(system):
    rng = np.random.default_rng(3)
    x, u, t = rng.normal(size=system.num_states), rng.normal(size=system.num_inputs), 0.4
    xs = np.array([Variable(f"x{i}") for i in range(system.num_states)])
    us = np.array([Variable(f"u{i}") for i in range(system.num_inputs)])
    ts = Variable("t")
    with np.errstate(all="ignore"):
        expressions = system.f_symbolic(xs, us, Expression(ts))
    assert expressions is not None
    env = {**dict(zip(xs, x)), **dict(zip(us, u)), ts: t}
    values = np.array([(e if isinstance(e, Expression) else Expression(e)).Evaluate(env) for e in expressions])
    np.testing.assert_allclose(values, system.f(x, u, t), atol=1e-14)


def test_sampled_signal_generator_follows_its_samples():
    times = np.linspace(0.0, 3.0, 61)
    generator = SignalGenerator.from_samples(times, np.sin(times))
    assert generator.f_symbolic(None, None, None) is None  # splines stay numeric
    # A natural cubic spline through 61 samples of sin: error ~ h^4 |sin''''| / 384 ~ 1e-8 inside.
    np.testing.assert_allclose(generator.f([0.0], [], 1.0), [np.cos(1.0)], atol=1e-5)
    # Past the last sample the signal holds still, so a warp gains nothing by running past it.
    assert generator.f([0.0], [], 5.0)[0] == 0.0


def test_function_system_finite_difference_jacobians():
    system = FunctionSystem(2, 1, 1, f_fn=lambda x, u, t: np.array([x[1], -np.sin(x[0]) + u[0]]), C=[[1.0, 0.0]])
    _, f_x, f_u, _ = system.f_jacobians(np.array([0.3, 0.1]), np.array([0.2]), 0.0)
    np.testing.assert_allclose(f_x, [[0.0, 1.0], [-np.cos(0.3), 0.0]], atol=1e-8)
    np.testing.assert_allclose(f_u, [[0.0], [1.0]], atol=1e-8)
