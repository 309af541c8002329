"""Your own system: a hand-written cart-pole tracks a time-warped copy of its own motion, and the warp comes back.

    python -m examples.own_system --out DIR [--quick] [--knots N] [--warp polynomial|nonparametric]
                                  [--dynamics explicit|implicit|drake] [--solver gauss_newton|snopt|ipopt] ...

Run it from the project's root (``examples`` is a folder there, not an installed package).  The
recipe for a system of one's own (docs/own_system.md):

1. write ``f(x, u, t)``, ``h(x)`` and their Jacobians (here :func:`cart_pole_dynamics`,
   :func:`cart_pole_output`) and wrap them in ``workbench.FunctionSystem`` (:func:`cart_pole_system`);
2. give it, a ``Reference`` (samples of the output to imitate), the initial state and the weights
   to ``TrackingProblem`` (:func:`build_problem`);
3. ``Transcription(problem).solve(...)`` (:func:`run`).

The experiment (a recovery check, as ``studies.ex21``): the cart-pole is driven from rest by a known
force ``u*(t)`` and its outputs ``y*(t)`` (cart position, pole-tip position) are recorded; the
reference is that response re-timed by a known cubic warp, ``r(tau) = y*(w*(tau))``.  So
``w = w*, u = u* o w*`` tracks it exactly, and the solver, which knows neither ``u*`` nor ``w*``
(it starts from ``u = 0``, ``w(tau) = tau``), should find them: ``max_abs_warp_error`` =
``max_k |w(tau_k) - w*(tau_k)|`` [s].  Why the warp is identifiable although the force is free:
given both outputs, the pole's equation ``l phi'' + s'' cos phi + g sin phi = 0`` contains gravity,
a time scale of its own, so a re-timed motion is no motion of the cart-pole unless the warp is right.

``--dynamics`` states the same cart-pole three ways (the same numbers to ~1e-9 s):
``explicit`` (a ``FunctionSystem`` from ``f``, ``h`` and hand-written Jacobians), ``implicit`` (a
``ControlSystem`` giving ``M(q) q'' + c(q, q') - B u = 0``, no mass matrix inverted) and ``drake``
(Drake's own ``MultibodyPlant`` of ``examples/multibody/cart_pole/cart_pole.sdf``, wrapped in a
``FunctionSystem`` whose Jacobians come from AutoDiffXd: the workbench takes no Drake ``System``
directly, this adapter is how one is used).
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from workbench import (
    ControlSystem,
    FunctionSystem,
    ImplicitForm,
    InputError,
    NonparametricWarp,
    PolynomialWarp,
    Reference,
    StudyError,
    TrackingProblem,
    Transcription,
    check_output_folder,
    faithfulness_warning,
    fonc_residual,
    option,
    referee_report,
    save_answers,
    study_main,
    study_output_dir,
    validate_config,
    write_json,
)

__all__ = [
    "CartPole",
    "OwnSystemConfig",
    "cart_pole_dynamics",
    "cart_pole_output",
    "cart_pole_system",
    "ImplicitCartPole",
    "drake_cart_pole_system",
    "known_force",
    "warp_star",
    "warp_rate_star",
    "xi_star",
    "recorded_reference",
    "warp_error_estimate",
    "build_problem",
    "run",
    "main",
]


# ----------------------------------------------------------------------------------- the system
@dataclass(frozen=True)
class CartPole:
    """A cart on a rail and a pole hinged on it, a point mass at the pole's end (Drake's ``cart_pole.sdf``).

    Fields (the SDF's values): ``cart_mass`` m_c [kg], ``pole_mass`` m_p [kg] (at the tip), ``length``
    l [m] (hinge to tip, massless rod), ``gravity`` g [m/s^2].
    """

    cart_mass: float = 10.0
    pole_mass: float = 1.0
    length: float = 0.5
    gravity: float = 9.81


#: state x = (s [m], phi [rad], ds/dt [m/s], dphi/dt [rad/s]); input u = (force on the cart [N],);
#: output y = (s [m], s + l sin phi [m]).
NUM_STATES, NUM_INPUTS, NUM_OUTPUTS = 4, 1, 2


def cart_pole_dynamics(params: CartPole, x: np.ndarray, u: np.ndarray):
    """``(f, f_x, f_u)``: ``dx/dt`` (4,) and its exact Jacobians (4, 4), (4, 1).

    ``s`` is the cart's position along the rail [m], ``phi`` the pole's angle from hanging straight
    down [rad] (counter-clockwise seen with the rail pointing right, so the tip is at
    ``(s + l sin phi, -l cos phi)``), ``u`` the horizontal force on the cart [N].  Lagrange's equations
    of ``T = 1/2 (m_c + m_p) s'^2 + m_p l s' phi' cos phi + 1/2 m_p l^2 phi'^2``, ``V = -m_p g l cos phi``::

        (m_c + m_p) s'' + m_p l cos phi phi'' - m_p l sin phi phi'^2 = u
        m_p l cos phi s''   + m_p l^2 phi''   + m_p g l sin phi      = 0

    solved for the accelerations (``D = m_c + m_p sin^2 phi > 0``, the mass matrix's determinant over
    ``m_p l^2``)::

        s''   = (u + m_p sin phi (l phi'^2 + g cos phi)) / D                          =: N1 / D
        phi'' = (-u cos phi - m_p l phi'^2 sin phi cos phi - (m_c + m_p) g sin phi) / (l D)  =: N2 / (l D)

    Jacobians by the quotient rule, ``dD/dphi = 2 m_p sin phi cos phi``::

        dN1/dphi = m_p (l phi'^2 cos phi + g cos 2phi)        dN1/dphi' = 2 m_p l phi' sin phi
        dN2/dphi = u sin phi - m_p l phi'^2 cos 2phi - (m_c + m_p) g cos phi
                                                               dN2/dphi' = -2 m_p l phi' sin phi cos phi
        ds''/du = 1 / D,   dphi''/du = -cos phi / (l D);   nothing depends on s or s' (or t).
    """
    mc, mp, l, g = params.cart_mass, params.pole_mass, params.length, params.gravity
    _, phi, ds, dphi = x
    force = u[0]
    S, C = np.sin(phi), np.cos(phi)
    D = mc + mp * S * S
    D_phi = 2.0 * mp * S * C
    N1 = force + mp * S * (l * dphi * dphi + g * C)
    N2 = -force * C - mp * l * dphi * dphi * S * C - (mc + mp) * g * S
    N1_phi = mp * (l * dphi * dphi * C + g * (C * C - S * S))
    N2_phi = force * S - mp * l * dphi * dphi * (C * C - S * S) - (mc + mp) * g * C
    f = np.array([ds, dphi, N1 / D, N2 / (l * D)])
    f_x = np.zeros((4, 4))
    f_x[0, 2] = 1.0
    f_x[1, 3] = 1.0
    f_x[2, 1] = (N1_phi * D - N1 * D_phi) / D**2
    f_x[3, 1] = (N2_phi * D - N2 * D_phi) / (l * D**2)
    f_x[2, 3] = 2.0 * mp * l * dphi * S / D
    f_x[3, 3] = -2.0 * mp * dphi * S * C / D
    f_u = np.array([[0.0], [0.0], [1.0 / D], [-C / (l * D)]])
    return f, f_x, f_u


def cart_pole_output(params: CartPole, x: np.ndarray):
    """``(y, h_x)``: ``y = (s, s + l sin phi)`` [m], the cart and the tip's horizontal position, and (2, 4)."""
    l = params.length
    y = np.array([x[0], x[0] + l * np.sin(x[1])])
    h_x = np.array([[1.0, 0.0, 0.0, 0.0], [1.0, l * np.cos(x[1]), 0.0, 0.0]])
    return y, h_x


def cart_pole_system(params: CartPole = CartPole()) -> FunctionSystem:
    """The cart-pole as a :class:`workbench.FunctionSystem`: ``f``, ``h`` and their exact Jacobians.

    ``f_fn(x, u, t) -> (n,)``, ``f_jac(x, u, t) -> (f_x (n, n), f_u (n, m), f_t (n,))``, ``h_fn(x) -> (p,)``,
    ``h_jac(x) -> (p, n)``; without ``f_jac``/``h_jac`` the workbench takes central differences.
    """
    return FunctionSystem(
        num_states=NUM_STATES,
        num_inputs=NUM_INPUTS,
        num_outputs=NUM_OUTPUTS,
        f_fn=lambda x, u, t: cart_pole_dynamics(params, x, u)[0],
        f_jac=lambda x, u, t: (*cart_pole_dynamics(params, x, u)[1:], np.zeros(NUM_STATES)),
        h_fn=lambda x: cart_pole_output(params, x)[0],
        h_jac=lambda x: cart_pole_output(params, x)[1],
        name="cart-pole",
    )


class ImplicitCartPole(ControlSystem):
    """The same cart-pole in the implicit-affine form: ``F = q''`` solves ``M(q) F + c(q, q') - B u = 0``.

    ``dx/dt = A_x x + A_F F`` with ``A_x`` copying the rates into ``dq/dt`` and ``A_F`` putting ``F`` in
    the rates' rows; ``R = M(phi) F + c(phi, phi') - (u, 0)`` [N, N m] with::

        M = [[m_c + m_p, m_p l cos phi], [m_p l cos phi, m_p l^2]],   c = (-m_p l phi'^2 sin phi, m_p g l sin phi)

    ``R`` depends on ``x`` only through ``(phi, phi')`` (``state_indices``): the transcription then
    passes only those to the callback, and no mass matrix is inverted inside the optimiser.
    ``f_jacobians`` (used by the costate solver and the initial rollout) follows from the implicit
    function theorem (:class:`workbench.ControlSystem`).
    """

    num_states, num_inputs, num_outputs = NUM_STATES, NUM_INPUTS, NUM_OUTPUTS
    name = "cart-pole (implicit form)"

    def __init__(self, params: CartPole = CartPole()):
        self.params = params
        A_x = np.zeros((4, 4))
        A_x[0, 2] = A_x[1, 3] = 1.0
        A_F = np.zeros((4, 2))
        A_F[2, 0] = A_F[3, 1] = 1.0
        self._form = ImplicitForm(
            A_x=A_x,
            A_u=np.zeros((4, 1)),
            A_F=A_F,
            residual=self._residual,
            state_indices=np.array([1, 3]),
            uses_input=True,
            uses_time=False,
        )

    def _residual(self, x_sub, u, t, F):
        """``(R (2,), R_x_sub (2, 2), R_u (2, 1), R_t (2,), R_F (2, 2))`` with ``x_sub = (phi, phi')``."""
        mc, mp, l, g = self.params.cart_mass, self.params.pole_mass, self.params.length, self.params.gravity
        phi, dphi = x_sub
        S, C = np.sin(phi), np.cos(phi)
        M = np.array([[mc + mp, mp * l * C], [mp * l * C, mp * l * l]])
        c = np.array([-mp * l * dphi * dphi * S, mp * g * l * S])
        R = M @ F + c - np.array([u[0], 0.0])
        R_x = np.array(
            [
                [-mp * l * S * F[1] - mp * l * dphi * dphi * C, -2.0 * mp * l * dphi * S],
                [-mp * l * S * F[0] + mp * g * l * C, 0.0],
            ]
        )
        return R, R_x, np.array([[-1.0], [0.0]]), np.zeros(2), M

    def implicit_form(self) -> ImplicitForm:
        return self._form

    def h_jacobian(self, x):
        return cart_pole_output(self.params, np.asarray(x, float))


DRAKE_CART_POLE_SDF = "drake/examples/multibody/cart_pole/cart_pole.sdf"


def drake_cart_pole_system(params: CartPole = CartPole()) -> FunctionSystem:
    """Drake's ``MultibodyPlant`` of :data:`DRAKE_CART_POLE_SDF` as a :class:`workbench.FunctionSystem`.

    The workbench takes a :class:`workbench.ControlSystem`, not a Drake ``System``; this adapter is how
    a continuous Drake system is used: ``f`` from ``EvalTimeDerivatives`` in a ``Context``, ``f_x, f_u``
    from the same on the plant's ``AutoDiffXd`` clone (seeded with the identity on ``(x, u)``).  The
    plant's state ``(q, v)`` is ``(s, phi, s', phi')`` and its one actuator (``CartSlider``) pushes the
    cart, as in :func:`cart_pole_dynamics`; the output ``h`` is kinematics and stays hand-written.
    ``params`` must be the SDF's (checked).  One AutoDiff evaluation costs ~0.1 ms.
    """
    from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
    from pydrake.common import FindResourceOrThrow
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import MultibodyPlant

    plant = MultibodyPlant(time_step=0.0)
    Parser(plant).AddModels(FindResourceOrThrow(DRAKE_CART_POLE_SDF))
    plant.Finalize()
    sdf = CartPole(
        cart_mass=plant.GetBodyByName("Cart").default_mass(),
        pole_mass=plant.GetBodyByName("Pole").default_mass(),
        length=CartPole().length,
        gravity=-float(plant.gravity_field().gravity_vector()[2]),
    )
    if sdf != params:
        raise InputError(f"drake_cart_pole_system: the SDF's parameters are {sdf}, not {params}")
    context = plant.CreateDefaultContext()
    plant_ad = plant.ToAutoDiffXd()
    context_ad = plant_ad.CreateDefaultContext()

    def f_fn(x, u, t):
        plant.SetPositionsAndVelocities(context, x)
        plant.get_actuation_input_port().FixValue(context, u)
        return plant.EvalTimeDerivatives(context).CopyToVector()

    def f_jac(x, u, t):
        z = InitializeAutoDiff(np.concatenate([x, u])).reshape(-1)
        plant_ad.SetPositionsAndVelocities(context_ad, z[:NUM_STATES])
        plant_ad.get_actuation_input_port().FixValue(context_ad, z[NUM_STATES:])
        gradient = ExtractGradient(plant_ad.EvalTimeDerivatives(context_ad).CopyToVector())
        return gradient[:, :NUM_STATES], gradient[:, NUM_STATES:], np.zeros(NUM_STATES)

    return FunctionSystem(
        num_states=NUM_STATES,
        num_inputs=NUM_INPUTS,
        num_outputs=NUM_OUTPUTS,
        f_fn=f_fn,
        f_jac=f_jac,
        h_fn=lambda x: cart_pole_output(params, x)[0],
        h_jac=lambda x: cart_pole_output(params, x)[1],
        name="cart-pole (Drake MultibodyPlant)",
    )


SYSTEMS = {"explicit": cart_pole_system, "implicit": ImplicitCartPole, "drake": drake_cart_pole_system}


# ------------------------------------------------------------------------------ the experiment
@dataclass
class OwnSystemConfig:
    """Settings of the example (defaults: the numbers in docs/own_system.md)."""

    knots: int = field(default=401, metadata=option("knots of the transcription on tau in [0, duration]", minimum=3))
    warp: str = field(
        default="polynomial",
        metadata=option(
            "time warp sought: the cubic polynomial family (26), which contains w*, or the nonparametric one",
            choices=("polynomial", "nonparametric"),
        ),
    )
    dynamics: str = field(
        default="explicit",
        metadata=option(
            "how the cart-pole is stated: FunctionSystem (f, h, Jacobians), implicit form, Drake MultibodyPlant",
            choices=tuple(SYSTEMS),
        ),
    )
    # Gauss-Newton: the cost is a sum of squares that (nearly) vanishes at the answer, its best case.
    # Measured at 101 knots: 18 iterations, 0.7 s; SNOPT the same answer in 1315 iterations, 28 s;
    # IPOPT stopped at its 3000-iteration limit (206 s).
    solver: str = field(
        default="gauss_newton", metadata=option("the solver", choices=("gauss_newton", "snopt", "ipopt"))
    )
    tolerance: float = field(default=1e-10, metadata=option("optimality tolerance of the solver", above=0.0))
    max_iterations: int = field(default=200, metadata=option("solver iterations at most", minimum=1))
    time_limit: float | None = field(
        default=None, metadata=option("wall time of the solve (default: none)", unit="s", above=0.0)
    )
    duration: float = field(default=4.0, metadata=option("length T of the reference", unit="s", above=0.0))
    warp_amplitude: float = field(
        default=0.75,
        metadata=option(
            "a of w*(tau) = tau + a tau (tau - T)(tau - T/2) / T^2: w*' runs from 1 + a/2 down to 1 - a/4",
            above=-2.0,
            below=4.0,
        ),
    )
    force_amplitude: float = field(
        default=20.0,
        metadata=option("A of the known force u*(t) = A (sin 2.2t + 0.5 sin(5t + 0.5))", unit="N", minimum=0.0),
    )
    initial_angle: float = field(
        default=0.0,
        metadata=option(
            "pole angle at t = 0 (the cart-pole starts at rest; 0 = hanging)", unit="rad", minimum=-3.0, maximum=3.0
        ),
    )
    # Q in 1/m^2: 1e4 counts the tracking error in cm, so the initial cost is O(1e5) and the solvers'
    # relative tolerances mean something at the answer.
    Q: float = field(default=1e4, metadata=option("tracking weight Q of (5), per output", unit="1/(m^2 s)", above=0.0))
    # Small, but not 0: trapezoidal collocation barely sees an input that alternates from knot to knot,
    # and R_u > 0 keeps that mode from wandering (measured, R_u = 0 at 101 knots: Gauss-Newton still
    # not converged after 200 iterations; R_u = 1e-8: rms input error 5.6 N instead of 1.2 N).
    R_u: float = field(default=1e-6, metadata=option("effort weight R_u of (5)", unit="1/(N^2 s)", minimum=0.0))
    R_v: float = field(default=1e-4, metadata=option("time-warp weight R_v of (5)", unit="1/s", minimum=0.0))
    v_min: float = field(default=0.2, metadata=option("lower bound of the warp rate v = w'", above=0.0))
    v_max: float = field(default=5.0, metadata=option("upper bound of the warp rate v = w'", above=0.0))
    reference_samples: int = field(
        default=2001, metadata=option("samples of r(tau) on [0, T] (linearly interpolated between)", minimum=2)
    )

    @classmethod
    def quick(cls) -> OwnSystemConfig:
        return cls(knots=101)

    def check(self) -> None:
        if self.v_min >= self.v_max:
            raise InputError(f"--v-min ({self.v_min:g}) must be below --v-max ({self.v_max:g})")
        low, high = 1.0 - self.warp_amplitude / 4.0, 1.0 + self.warp_amplitude / 2.0
        if self.warp_amplitude < 0:
            low, high = high, low
        if not (self.v_min <= low and high <= self.v_max):
            raise InputError(
                f"--warp-amplitude {self.warp_amplitude:g} makes w*' run over [{low:g}, {high:g}], "
                f"outside [--v-min, --v-max] = [{self.v_min:g}, {self.v_max:g}]"
            )


def known_force(config: OwnSystemConfig, t: np.ndarray) -> np.ndarray:
    """``u*(t)`` [N], the force that made the recorded motion (system time ``t`` [s])."""
    return config.force_amplitude * (np.sin(2.2 * t) + 0.5 * np.sin(5.0 * t + 0.5))


def warp_star(config: OwnSystemConfig, tau: np.ndarray) -> np.ndarray:
    """``w*(tau) = tau + a tau (tau - T)(tau - T/2) / T^2`` [s]: ``w*(0) = 0``, ``w*(T) = T``, ``w*'`` > 0."""
    T, a = config.duration, config.warp_amplitude
    return tau + a * tau * (tau - T) * (tau - T / 2) / T**2


def warp_rate_star(config: OwnSystemConfig, tau: np.ndarray) -> np.ndarray:
    """``v* = w*'(tau) = 1 + a (3 tau^2 - 3 T tau + T^2/2) / T^2``."""
    T, a = config.duration, config.warp_amplitude
    return 1.0 + a * (3 * tau**2 - 3 * T * tau + T**2 / 2) / T**2


def xi_star(config: OwnSystemConfig) -> list:
    """``w*`` in the coefficients of the polynomial warp (26), ``w = xi_1 tau + xi_2 tau^2 + xi_3 tau^3``."""
    T, a = config.duration, config.warp_amplitude
    return [1.0 + a / 2, -1.5 * a / T, a / T**2]


def initial_state(config: OwnSystemConfig) -> np.ndarray:
    return np.array([0.0, config.initial_angle, 0.0, 0.0])


def recorded_reference(config: OwnSystemConfig, params: CartPole = CartPole()) -> Reference:
    """``r(tau) = y*(w*(tau))``: the cart-pole's response to ``u*`` from rest, re-timed by ``w*``.

    ``y*`` by DOP853 at ``rtol = atol = 1e-12`` (errors ~1e-10 m, far below the collocation's), sampled
    at ``reference_samples`` reference times.  The transcription reads ``r`` at its knots; with the
    defaults (2001 samples; 101, 201 or 401 knots) every knot is a sample, else linear interpolation
    adds up to ``dtau^2/8 max |r''|`` ~5e-6 m at 2001 samples (``|r''|`` <= ~11 m/s^2, the tip's).
    """
    tau = np.linspace(0.0, config.duration, config.reference_samples)
    t = warp_star(config, tau)

    def rhs(time_, x):
        return cart_pole_dynamics(params, x, np.array([known_force(config, time_)]))[0]

    result = solve_ivp(
        rhs, (0.0, float(t[-1])), initial_state(config), method="DOP853", rtol=1e-12, atol=1e-12, t_eval=t
    )
    if not result.success:
        raise StudyError(f"simulating the cart-pole under u* failed: {result.message}")
    y = np.array([cart_pole_output(params, x)[0] for x in result.y.T])
    return Reference(times=tau, values=y, name="cart-pole response to u*, re-timed by w*")


def build_problem(config: OwnSystemConfig) -> TrackingProblem:
    warp = PolynomialWarp(3) if config.warp == "polynomial" else NonparametricWarp()
    return TrackingProblem(
        SYSTEMS[config.dynamics](),
        recorded_reference(config),
        x0=initial_state(config),
        Q=config.Q,
        R_u=config.R_u,
        R_v=config.R_v,
        time_warp=warp,
        num_knots=config.knots,
        v_min=config.v_min,
        v_max=config.v_max,
    )


def warp_error_estimate(config: OwnSystemConfig, params: CartPole = CartPole()) -> float:
    """The warp error that trapezoidal collocation alone causes, ``(g/l) h^2/12 int_0^T v*^3 dtau`` [s].

    Given the cart's track, the pole is a pendulum of frequency ``omega = sqrt(g/l)``.  The trapezoid
    rule turns it by ``2 atan(omega h_t / 2) = omega h_t (1 - (omega h_t)^2/12 + ...)`` per step of
    system time ``h_t = v h`` (``h = T/(N-1)``), i.e. the discrete pole swings slow by
    ``(omega v h)^2/12``; the solver makes up for it by running the warp fast by as much, and the
    error accumulates: ``w - w* ~ int (omega h)^2/12 v*^3 dtau``.  O(h^2): 4x smaller per doubling.
    """
    tau = np.linspace(0.0, config.duration, 4001)
    h = config.duration / (config.knots - 1)
    rate = warp_rate_star(config, tau)
    return float(params.gravity / params.length * h**2 / 12 * np.trapezoid(rate**3, tau))


def plot(path, config: OwnSystemConfig, problem: TrackingProblem, solution, unwarped: Reference):
    """Outputs against the reference, the warp against w*, the input found against u* o w*."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tau = solution.tau
    fine = np.linspace(0.0, config.duration, 801)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    reference = problem.reference(fine)
    for j, (label, colour) in enumerate((("cart s", "C0"), ("tip s + l sin φ", "C3"))):
        axes[0].plot(fine, reference[:, j], colour, lw=2.5, alpha=0.4, label=f"r: {label}")
        axes[0].plot(tau, solution.y[:, j], colour + "--", lw=1.2, label=f"y∘w: {label}")
        axes[0].plot(fine, unwarped(fine)[:, j], colour + ":", lw=1, label=f"y*(τ), not re-timed: {label}")
    axes[0].set_xlabel("reference time τ [s]")
    axes[0].set_ylabel("position [m]")
    axes[0].set_title(f"outputs: rms error {tracking_rms(problem, solution):.1e} m")
    axes[0].legend(fontsize=7, loc="best")
    error = solution.w - warp_star(config, tau)
    axes[1].plot(tau, warp_star(config, tau) - tau, "k", lw=2.5, alpha=0.5, label="w*(τ) − τ")
    axes[1].plot(tau, solution.w - tau, "C1--", lw=1.5, label=f"w(τ) − τ ({config.warp})")
    axes[1].set_xlabel("reference time τ [s]")
    axes[1].set_ylabel("[s]")
    axes[1].set_title(f"warp: max |w − w*| = {np.abs(error).max():.1e} s")
    axes[1].legend(loc="best")
    axes[2].plot(fine, known_force(config, warp_star(config, fine)), "k", lw=2.5, alpha=0.5, label="u*(w*(τ))")
    axes[2].plot(tau, solution.u[:, 0], "C2--", lw=1.2, label="u, found")
    axes[2].set_xlabel("reference time τ [s]")
    axes[2].set_ylabel("force on the cart [N]")
    axes[2].set_title(f"input ({config.dynamics} dynamics, {config.knots} knots)")
    axes[2].legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tracking_rms(problem: TrackingProblem, solution) -> float:
    """``sqrt(tracking / (Q p T))`` [m]: the root-mean-square output error over both outputs and ``[0, T]``."""
    return float(
        np.sqrt(solution.cost_terms["tracking"] / (problem.Q[0, 0] * problem.system.num_outputs * problem.duration))
    )


def run(config: OwnSystemConfig, out) -> dict:
    """Simulate, build, solve, check the FONCs, re-simulate the answer (the referee); ``own_system.png``,
    ``solution.npz`` and ``summary.json`` into ``out``."""
    validate_config(config)
    check_output_folder(out)
    started = time.perf_counter()
    problem = build_problem(config)
    transcription = Transcription(problem)
    solution = transcription.solve(
        solver=config.solver,
        tolerance=config.tolerance,
        max_iterations=config.max_iterations,
        time_limit=config.time_limit,
    )
    if not solution.success:
        raise StudyError(f"the {config.solver} solve failed: {solution.status}: {solution.message}")
    tau = solution.tau
    error = solution.w - warp_star(config, tau)
    # The paper's first-order conditions (12)-(13), (28) at the transcription's answer.
    solution.fonc_residual = float(fonc_residual(problem, solution))
    input_error = solution.u[:, 0] - known_force(config, solution.w)
    summary = {
        "max_abs_warp_error": float(np.abs(error).max()),
        "warp_error_estimate": warp_error_estimate(config),
        "tau_of_max_warp_error": float(tau[np.argmax(np.abs(error))]),
        "cost": solution.cost,
        "cost_terms": solution.cost_terms,
        "initial_cost": solution.initial_cost,
        "tracking_rms_m": tracking_rms(problem, solution),
        # u at the last knot acts on half an interval only and is weakly determined: left out.
        "rms_input_error_N": float(np.sqrt(np.mean(input_error[:-1] ** 2))),
        "status": str(solution.status),
        "success": bool(solution.success),
        "iterations": solution.iterations,
        "solve_seconds": solution.solve_seconds,
        "build_seconds": transcription.build_seconds,
        "fonc_residual": solution.fonc_residual,
        "system": problem.system.name,
        "solution": solution.summary(),
        "settings": asdict(config),
    }
    if config.warp == "polynomial":
        summary["xi"] = solution.theta.tolist()
        summary["xi_exact"] = xi_star(config)
    # Is the answer a motion the cart-pole makes?  The referee (issue 15) integrates the continuous system
    # (DOP853) with the answer's force and warp rate between knots as the trapezoid rule assumes: open loop,
    # restarted every 0.5 s from the answer's states, under a time-varying LQR (also from a perturbed start).
    referee_started = time.perf_counter()
    referee = referee_report(problem, solution)
    warning = faithfulness_warning(referee, "own_system", marionette=False)
    if warning:
        print(warning, file=sys.stderr, flush=True)
    summary.update(referee)
    summary["faithfulness_warning"] = warning
    summary["referee_warnings"] = [warning] if warning else []
    summary["referee_seconds"] = time.perf_counter() - referee_started
    summary["solution_file"] = "solution.npz"
    summary["solution_labels"] = ["answer"]
    # y*(tau), the recorded motion not re-timed, for the figure.
    unwarped = recorded_reference(OwnSystemConfig(**{**asdict(config), "warp_amplitude": 0.0}))
    summary["seconds"] = time.perf_counter() - started
    with study_output_dir(out, "own_system") as folder:
        plot(folder / "own_system.png", config, problem, solution, unwarped)
        save_answers(folder / "solution.npz", [solution], ["answer"])
        write_json(folder / "summary.json", summary)
    return summary


def report(summary: dict, out) -> str:
    return (
        f"own_system: max |w - w*| = {summary['max_abs_warp_error']:.2e} s "
        f"(collocation estimate {summary['warp_error_estimate']:.1e}), tracking rms "
        f"{summary['tracking_rms_m']:.1e} m, {summary['status']} in {summary['solve_seconds']:.1f} s -> {out}"
    )


def main(argv=None) -> int:
    return study_main("examples.own_system", OwnSystemConfig, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
