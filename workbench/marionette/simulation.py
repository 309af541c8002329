"""Simulating the marionette: its hanging equilibrium, a Drake ``Diagram``, and a scipy reference integrator.

* :func:`hanging_equilibrium` solves ``dU/dq(q, p) = 0`` for the configuration ``q`` that
  hangs still from given string ends ``p`` (``U = U_grav + U_spring``, paper section 3.3),
  by a trust-region minimisation of ``U`` polished with Newton steps on its gradient, the
  generalized static force.  It reports the largest remaining generalized force.
* :class:`MarionetteLeafSystem` wraps :class:`workbench.marionette.system.Marionette` as a Drake
  ``LeafSystem`` (continuous state x (30,), input port ``u`` = dp/dt (8,), output ports
  ``y`` (20,) and ``state`` (30,)); :func:`build_marionette_diagram` feeds it the
  derivative of a string-end path and :func:`simulate_marionette` runs it in a
  ``Simulator`` with an error-controlled Runge-Kutta integrator.
* :func:`simulate_marionette_ivp` integrates the same ``f`` with ``scipy.integrate.solve_ivp``
  (DOP853), for tight-tolerance checks such as energy conservation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import LeafSystem

from workbench.errors import InputError, SolverError
from workbench.marionette.system import NUM_P, NUM_Q, Marionette
from workbench.systems.base import check_finite

__all__ = [
    "Equilibrium",
    "hanging_equilibrium",
    "MarionetteLeafSystem",
    "build_marionette_diagram",
    "simulate_marionette",
    "simulate_marionette_ivp",
    "SimulationResult",
    "handle_path",
]


@dataclass(frozen=True)
class Equilibrium:
    """A hanging equilibrium ``dU/dq (q, p) = 0`` (paper eq. 53 with ``nu = 0``, ``dnu/dt = 0``).

    Fields: ``q`` (11,), ``p`` (8,) m, ``residual`` = ``max |dU/dq|`` (N or N m) at ``q``,
    ``min_stiffness`` the smallest eigenvalue of the Hessian of ``U`` (positive: stable),
    ``iterations`` of the minimiser plus Newton polish.
    """

    q: np.ndarray
    p: np.ndarray
    residual: float
    min_stiffness: float
    iterations: int

    @property
    def state(self) -> np.ndarray:
        """``x = (q, 0, p)`` (30,)."""
        return np.concatenate([self.q, np.zeros(NUM_Q), self.p])


def _static(system: Marionette, q, p):
    x = np.concatenate([q, np.zeros(NUM_Q), p])
    R, R_x, *_ = system.residual(x, None, 0.0, np.zeros(NUM_Q))
    H = R_x[:, :NUM_Q]
    return R, 0.5 * (H + H.T)  # at nu = 0, a = 0: the gradient and Hessian of U


def hanging_equilibrium(system: Marionette, p, q0=None, tol: float = 1e-10, max_newton: int = 20) -> Equilibrium:
    """The configuration hanging still from string ends ``p`` (8,) (or (4, 2)), solved, not guessed.

    ``q0`` (11,) is the starting guess (default: the SDF pose with the pelvis under the
    middle of the handles, a rest length below them).  Raises :class:`SolverError` when the
    largest generalized force does not fall below ``tol``.
    """
    from scipy.optimize import minimize

    p = check_finite("string ends p", np.ravel(p))
    if p.shape != (NUM_P,):
        raise InputError(f"string ends p must have 8 entries (p1x, p1z, ..., p4x, p4z), got {p.shape}")
    if q0 is None:
        ends = p.reshape(4, 2)
        q0 = np.zeros(NUM_Q)
        q0[0] = ends[:, 0].mean()
        q0[1] = ends[:2, 1].mean() - np.max(system.parameters.rest_lengths[[0, 2]]) - 0.1
    q0 = check_finite("q0", q0)

    def energy(q):
        return system.potential_energy(q, p)

    def gradient(q):
        return _static(system, q, p)[0]

    def hessian(q):
        return _static(system, q, p)[1]

    result = minimize(
        energy, q0, jac=gradient, hess=hessian, method="trust-exact", options={"gtol": 1e-9, "maxiter": 500}
    )
    q = result.x
    iterations = int(result.nit)
    g, H = _static(system, q, p)
    for _ in range(max_newton):
        if np.abs(g).max() <= tol * 1e-2:
            break
        q = q - np.linalg.solve(H, g)
        g, H = _static(system, q, p)
        iterations += 1
    residual = float(np.abs(g).max())
    if not residual <= tol:
        raise SolverError(
            f"hanging equilibrium not found: largest generalized force {residual:.3g} > {tol:g} ({result.message})"
        )
    return Equilibrium(
        q=q, p=p, residual=residual, min_stiffness=float(np.linalg.eigvalsh(H).min()), iterations=iterations
    )


def handle_path(p0, amplitude, frequency, phase=None):
    """String ends moving sinusoidally about ``p0``: ``p(t) = p0 + amplitude * sin(2 pi f t + phase)``.

    ``p0``, ``amplitude`` and ``phase`` are (8,) (m, m, rad); ``frequency`` Hz.  Returns
    ``(p, u)`` as functions of t with shapes (8,), ``u = dp/dt``; ``p(0) = p0`` when the phase is 0.
    """
    p0 = check_finite("p0", np.ravel(p0))
    amplitude = check_finite("amplitude", np.ravel(amplitude) * np.ones(NUM_P))
    phase = np.zeros(NUM_P) if phase is None else check_finite("phase", np.ravel(phase) * np.ones(NUM_P))
    omega = 2 * np.pi * float(frequency)

    def p(t):
        return p0 + amplitude * (np.sin(omega * t + phase) - np.sin(phase))

    def u(t):
        return amplitude * omega * np.cos(omega * t + phase)

    return p, u


class MarionetteLeafSystem(LeafSystem):
    """Drake ``LeafSystem``: continuous state ``x`` (30,), input ``u`` (8,), outputs ``y`` (20,) and ``state`` (30,)."""

    def __init__(self, system: Marionette):
        super().__init__()
        self.system = system
        self.DeclareContinuousState(NUM_Q, NUM_Q, NUM_P)  # q, nu (= dq/dt), and p as "misc" state
        self.u_port = self.DeclareVectorInputPort("u", NUM_P)
        self.DeclareVectorOutputPort("y", system.num_outputs, self._calc_y, {self.all_state_ticket()})
        self.DeclareVectorOutputPort("state", system.num_states, self._calc_state, {self.all_state_ticket()})

    def DoCalcTimeDerivatives(self, context, derivatives):
        x = context.get_continuous_state_vector().CopyToVector()
        u = self.u_port.Eval(context)
        derivatives.get_mutable_vector().SetFromVector(self.system.f(x, u))

    def _calc_y(self, context, output):
        x = context.get_continuous_state_vector().CopyToVector()
        output.SetFromVector(self.system.points(x[:NUM_Q]).ravel())

    def _calc_state(self, context, output):
        output.SetFromVector(context.get_continuous_state_vector().CopyToVector())


def build_marionette_diagram(system: Marionette, u_of_t, t_final: float, sample_dt: float = 1e-3):
    """``Diagram``: a ``TrajectorySource`` of ``u = dp/dt`` (sampled every ``sample_dt`` s, cubic) into the marionette.

    Returns ``(diagram, leaf)``; the leaf's ``state`` output carries ``x``.
    """
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    times = np.linspace(0.0, t_final, max(4, int(np.ceil(t_final / sample_dt)) + 1))
    values = np.stack([np.ravel(u_of_t(t)) for t in times], axis=1)
    check_finite("u(t)", values)
    builder = DiagramBuilder()
    source = builder.AddSystem(
        TrajectorySource(PiecewisePolynomial.CubicShapePreserving(times, values, zero_end_point_derivatives=False))  # type: ignore[call-overload]  # stub too narrow
    )
    leaf = builder.AddSystem(MarionetteLeafSystem(system))
    builder.Connect(source.get_output_port(), leaf.get_input_port(0))
    builder.ExportOutput(leaf.GetOutputPort("y"), "y")
    builder.ExportOutput(leaf.GetOutputPort("state"), "state")
    return builder.Build(), leaf


@dataclass(frozen=True)
class SimulationResult:
    """A simulated run: ``times`` (N,) s, ``states`` (N, 30), ``wall_seconds`` of integration."""

    times: np.ndarray
    states: np.ndarray
    wall_seconds: float

    @property
    def sim_seconds_per_second(self) -> float:
        """Simulated seconds per wall-clock second."""
        return float((self.times[-1] - self.times[0]) / max(self.wall_seconds, 1e-12))

    @property
    def q(self) -> np.ndarray:
        return self.states[:, :NUM_Q]

    @property
    def p(self) -> np.ndarray:
        return self.states[:, 2 * NUM_Q :]


def simulate_marionette(
    system: Marionette,
    x0,
    u_of_t,
    t_final: float,
    frame_dt: float = 1 / 60,
    accuracy: float = 1e-8,
    integrator: str = "runge_kutta5",
) -> SimulationResult:
    """Simulate the Drake ``Diagram`` from ``x0`` (30,) for ``t_final`` s; states sampled every ``frame_dt`` s."""
    from pydrake.systems.analysis import ResetIntegratorFromFlags, Simulator

    x0 = check_finite("x0", x0)
    if x0.shape != (system.num_states,):
        raise InputError(f"x0 must have shape ({system.num_states},), got {x0.shape}")
    diagram, leaf = build_marionette_diagram(system, u_of_t, t_final)
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    leaf_context = leaf.GetMyMutableContextFromRoot(context)
    leaf_context.SetContinuousState(x0)
    integ = ResetIntegratorFromFlags(simulator, integrator, 0.01)
    integ.set_target_accuracy(accuracy)
    simulator.Initialize()
    times = np.arange(0.0, t_final + 0.5 * frame_dt, frame_dt)
    states = np.empty((len(times), system.num_states))
    start = time.perf_counter()
    for i, t in enumerate(times):
        if t > 0:
            simulator.AdvanceTo(t)
        states[i] = leaf_context.get_continuous_state_vector().CopyToVector()
    wall = time.perf_counter() - start
    return SimulationResult(times=times, states=states, wall_seconds=wall)


def simulate_marionette_ivp(
    system: Marionette, x0, u_of_t, t_final: float, frame_dt: float = 1 / 60, rtol: float = 1e-11, atol: float = 1e-12
) -> SimulationResult:
    """Integrate ``dx/dt = f(x, u(t))`` with scipy's DOP853 at tight tolerance (reference runs, energy checks)."""
    from scipy.integrate import solve_ivp

    x0 = check_finite("x0", x0)
    times = np.arange(0.0, t_final + 0.5 * frame_dt, frame_dt)
    times = times[times <= t_final]
    start = time.perf_counter()
    solution = solve_ivp(
        lambda t, x: system.f(x, u_of_t(t)), (0.0, times[-1]), x0, method="DOP853", t_eval=times, rtol=rtol, atol=atol
    )
    wall = time.perf_counter() - start
    if solution.status != 0:
        raise SolverError(f"solve_ivp failed: {solution.message}")
    return SimulationResult(times=solution.t, states=solution.y.T, wall_seconds=wall)
