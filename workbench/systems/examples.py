"""The paper's small systems, with analytic Jacobians.

* :class:`DampedOscillator`: eq. (6), ``x1' = x2``, ``x2' = -omega0^2 x1 - 2 zeta omega0 x2 + u``, ``y = x1``.
* :class:`SignalGenerator`: eqs. (19)-(20), ``x' = y_sig'(t)``, ``x(0) = y_sig(0)``, ``y = x``: no input;
  under a time warp its output is ``y_sig o w`` (Example 2.3).
* :class:`VanDerPol`: ``x1' = x2``, ``x2' = mu (1 - x1^2) x2 - x1 + u``, ``y = (x1, x2)``.
* :class:`DrivenPendulum`: ``theta'' = -(g/l) sin theta - b theta' + u / (m l^2)``, ``y = (theta, theta')``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from workbench.errors import InputError
from workbench.systems.base import ControlSystem, check_finite

__all__ = ["DampedOscillator", "SignalGenerator", "VanDerPol", "DrivenPendulum"]


def _accepts_symbolic(function) -> bool:
    from pydrake.symbolic import Expression, Variable

    try:
        with np.errstate(all="ignore"):  # numpy flags object-array arithmetic spuriously
            result = np.atleast_1d(function(Expression(Variable("t"))))
    except Exception:
        return False
    return all(isinstance(item, Expression) for item in result.ravel())


@dataclass
class DampedOscillator(ControlSystem):
    """Eq. (6). Fields: ``omega0`` [rad/s] > 0, ``zeta`` (dimensionless, 0 < zeta < 1 underdamped)."""

    omega0: float = 1.0
    zeta: float = 0.3
    num_states: int = field(default=2, init=False)
    num_inputs: int = field(default=1, init=False)
    num_outputs: int = field(default=1, init=False)
    name: str = field(default="damped oscillator", init=False)

    def __post_init__(self):
        if not self.omega0 > 0:
            raise InputError(f"omega0 must be > 0, got {self.omega0}")
        if not self.zeta >= 0:
            raise InputError(f"zeta must be >= 0, got {self.zeta}")
        self.output_matrix = np.array([[1.0, 0.0]])
        self.A = np.array([[0.0, 1.0], [-(self.omega0**2), -2 * self.zeta * self.omega0]])
        self.Bu = np.array([[0.0], [1.0]])

    def f_jacobians(self, x, u, t):
        x = np.asarray(x, float)
        u = np.asarray(u, float).reshape(1)
        return self.A @ x + self.Bu @ u, self.A, self.Bu, np.zeros(2)

    def f_symbolic(self, x, u, t):
        return self.A @ x + self.Bu @ u


class SignalGenerator(ControlSystem):
    """Eqs. (19)-(20): ``dx/dt = y_sig'(t)``, ``y = x``; no input.

    Build from a function and its first two derivatives (:meth:`from_function`) or
    from samples (:meth:`from_samples`, a C2 cubic spline so that ``y_sig'`` is smooth
    for the optimiser).  ``initial_state`` is ``y_sig(0)``.
    """

    num_inputs = 0
    time_varying = True

    def __init__(
        self,
        value: Callable,
        derivative: Callable,
        second_derivative: Callable,
        dimension: int,
        name: str = "signal generator",
        symbolic: bool = False,
    ):
        self.symbolic = symbolic
        self.value = value
        self.derivative = derivative
        self.second_derivative = second_derivative
        self.num_states = int(dimension)
        self.num_outputs = int(dimension)
        self.output_matrix = np.eye(self.num_states)
        self.name = name

    @classmethod
    def from_function(cls, value, derivative, second_derivative, dimension: int = 1, name="signal generator"):
        """From callables of ``t``; if written with numpy functions they also accept Drake symbolic
        expressions, and the transcription then keeps the dynamics in C++."""
        return cls(value, derivative, second_derivative, dimension, name, symbolic=_accepts_symbolic(derivative))

    @classmethod
    def from_samples(cls, times: np.ndarray, values: np.ndarray, name: str = "signal generator"):
        """A signal from samples (K,), (K,) or (K, p); clamped to its end values outside ``[t_0, t_K]``."""
        times = check_finite(f"{name}: times", times)
        values = check_finite(f"{name}: values", values)
        if values.ndim == 1:
            values = values[:, None]
        if values.shape[0] != times.size or times.size < 4:
            raise InputError(
                f"{name}: need at least 4 samples with one value row per time, got {values.shape} and {times.shape}"
            )
        if np.any(np.diff(times) <= 0):
            raise InputError(f"{name}: times must be strictly increasing")
        spline = CubicSpline(times - times[0], values, axis=0, bc_type="natural")
        d1, d2 = spline.derivative(1), spline.derivative(2)
        end = times[-1] - times[0]

        def inside(t):
            return (t >= 0.0) & (t <= end)

        def value(t):
            return spline(np.clip(t, 0.0, end))

        def derivative(t):
            # Beyond the samples the signal holds still, so warping past the end gains nothing.
            return np.where(inside(t), 1.0, 0.0) * d1(np.clip(t, 0.0, end))

        def second(t):
            return np.where(inside(t), 1.0, 0.0) * d2(np.clip(t, 0.0, end))

        return cls(value, derivative, second, values.shape[1], name)

    @property
    def initial_state(self) -> np.ndarray:
        return np.atleast_1d(np.asarray(self.value(0.0), float)).reshape(self.num_states)

    def f_symbolic(self, x, u, t):
        if not self.symbolic:
            return None
        return np.atleast_1d(self.derivative(t)).reshape(self.num_states)

    def f_jacobians(self, x, u, t):
        n = self.num_states
        f = np.atleast_1d(np.asarray(self.derivative(t), float)).reshape(n)
        f_t = np.atleast_1d(np.asarray(self.second_derivative(t), float)).reshape(n)
        return f, np.zeros((n, n)), np.zeros((n, 0)), f_t


@dataclass
class VanDerPol(ControlSystem):
    """``x1' = x2``, ``x2' = mu (1 - x1^2) x2 - x1 + u``; output both states. Field ``mu`` (dimensionless)."""

    mu: float = 1.0
    num_states: int = field(default=2, init=False)
    num_inputs: int = field(default=1, init=False)
    num_outputs: int = field(default=2, init=False)
    name: str = field(default="Van der Pol oscillator", init=False)

    def __post_init__(self):
        self.output_matrix = np.eye(2)

    def f_jacobians(self, x, u, t):
        x1, x2 = np.asarray(x, float)
        u = float(np.asarray(u, float).reshape(1)[0])
        f = np.array([x2, self.mu * (1 - x1**2) * x2 - x1 + u])
        f_x = np.array([[0.0, 1.0], [-2 * self.mu * x1 * x2 - 1.0, self.mu * (1 - x1**2)]])
        return f, f_x, np.array([[0.0], [1.0]]), np.zeros(2)

    def f_symbolic(self, x, u, t):
        return np.array([x[1], self.mu * (1 - x[0] ** 2) * x[1] - x[0] + u[0]])


@dataclass
class DrivenPendulum(ControlSystem):
    """``theta'' = -(g/l) sin theta - b theta' + u/(m l^2)``; output ``(theta, theta')``.

    Fields: ``length`` l [m], ``mass`` m [kg], ``damping`` b [1/s], ``gravity`` g [m/s^2]; ``u`` is a torque [N m].
    """

    length: float = 1.0
    mass: float = 1.0
    damping: float = 0.1
    gravity: float = 9.81
    num_states: int = field(default=2, init=False)
    num_inputs: int = field(default=1, init=False)
    num_outputs: int = field(default=2, init=False)
    name: str = field(default="driven pendulum", init=False)

    def __post_init__(self):
        if not (self.length > 0 and self.mass > 0):
            raise InputError("pendulum length and mass must be > 0")
        self.output_matrix = np.eye(2)

    def f_jacobians(self, x, u, t):
        theta, omega = np.asarray(x, float)
        u = float(np.asarray(u, float).reshape(1)[0])
        g_l = self.gravity / self.length
        inertia = self.mass * self.length**2
        f = np.array([omega, -g_l * np.sin(theta) - self.damping * omega + u / inertia])
        f_x = np.array([[0.0, 1.0], [-g_l * np.cos(theta), -self.damping]])
        return f, f_x, np.array([[0.0], [1.0 / inertia]]), np.zeros(2)

    def f_symbolic(self, x, u, t):
        g_l = self.gravity / self.length
        return np.array([x[1], -g_l * np.sin(x[0]) - self.damping * x[1] + u[0] / (self.mass * self.length**2)])
