"""Three re-simulations of a :class:`~workbench.optim.solution.TrackingSolution`: is the answer a motion the system makes?

Each integrates the *continuous* system with the answer's inputs between knots interpolated as the
transcription assumes (:mod:`workbench.referee.trajectory`: ``u``, ``v`` piecewise linear in
reference time ``tau``), by an error-controlled integrator that is not the optimiser's scheme:

* the marionette (:class:`~workbench.marionette.system.Marionette`) on the referee,
  :class:`~workbench.referee.marionette_referee.MarionetteReferee` (Drake's ``Simulator`` on the
  SDF's ``MultibodyPlant``, ``runge_kutta5`` at target accuracy 1e-10, in system time ``t``);
* any other :class:`~workbench.systems.base.ControlSystem` by scipy's ``solve_ivp`` (DOP853,
  ``rtol`` 1e-10, ``atol`` 1e-12) on ``dx/dtau = v f(x, u, t)``, restarted at every knot so
  that no kink of the interpolated inputs is stepped over.

The three (:func:`resimulate_open_loop`, :func:`resimulate_windowed`, :func:`resimulate_closed_loop`):

* **open loop** from the problem's ``x0``: what the answer's inputs do to the system.  With it,
  ``growth_rate`` (:func:`growth_rate`): ``log sigma_max(Phi) / W(T)``, the largest growth rate
  [1/s of system time] of perturbations, ``Phi`` the state-transition matrix of the linearisation
  along the answer over the horizon.  A faithful answer of an unstable motion drifts open loop.
* **windowed**: restarted from the answer's own state every ``window`` seconds of reference time
  (0.5 s by default): the discretisation's faithfulness, independently of stability.
* **closed loop**: a time-varying LQR along the answer (:func:`tvlqr_gains`, a discrete Riccati
  recursion on the exact Jacobians ``v f_x``, ``v f_u`` of ``dx/dtau = v f(x, u, t)``), the
  feedback added to the answer's ``u`` and the sum clipped to the problem's ``u_min``/``u_max``,
  simulated from ``x0`` (optionally perturbed) on the system (optionally another: a changed plant
  parameter); ``feedback_ratio`` = RMS feedback / RMS nominal input.

Each returns a :class:`Resimulation`: states, outputs and inputs on the fine grid (``subdivisions``
steps per knot interval, 10 by default), the cost (5)/(34)/(7) of the simulated motion by Simpson's
rule on that grid (with the problem's own weights, reference and output warp ``s_c``, the answer's
``c``), ``cost_relative_error`` against the answer's reported cost, and the drift at the knots:
the simulated outputs against the answer's, in output units (for the marionette the distance of
each of its ten points, metres).
"""

from __future__ import annotations

import bisect
import contextlib
import functools
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from workbench.errors import DimensionError, InputError, SolverError
from workbench.optim.problem import TrackingProblem, as_weight_matrix
from workbench.optim.schemes import interval_ends
from workbench.optim.solution import TrackingSolution
from workbench.referee.trajectory import AnswerTrajectory
from workbench.systems.base import ControlSystem, check_finite, format_vector

__all__ = [
    "Resimulation",
    "resimulate_open_loop",
    "resimulate_windowed",
    "resimulate_intervals",
    "resimulate_closed_loop",
    "growth_rate",
    "tvlqr_gains",
    "answer_trajectory",
    "DEFAULT_WINDOW",
    "DEFAULT_SUBDIVISIONS",
    "SCIPY_METHOD",
    "SCIPY_RTOL",
    "SCIPY_ATOL",
]

#: the windowed re-simulation's restart period [s of reference time].
DEFAULT_WINDOW = 0.5
#: fine-grid steps per knot interval (even: Simpson's rule).
DEFAULT_SUBDIVISIONS = 10
#: the integrator of systems other than the marionette, and its tolerances.
SCIPY_METHOD = "DOP853"
SCIPY_RTOL = 1e-10
SCIPY_ATOL = 1e-12


@dataclass(frozen=True)
class Resimulation:
    """One re-simulation of an answer.

    Fields (``M`` fine-grid points, ``N`` knots; knot ``k`` is fine point ``k * subdivisions``):
        kind: ``"open_loop"``, ``"windowed"``, ``"intervals"`` (restarted at every interval) or ``"closed_loop"``.
        tau: (M,) reference time [s]; t: (M,) system time ``W(tau)`` [s].
        x: (M, n) simulated states; y: (M, p) their outputs; u: (M, m) inputs applied;
            u_nominal: (M, m) the answer's inputs; target: (M, p) the warped reference ``s_c(r_bar)``.
            Where the windowed run restarts, ``x``/``y`` hold the state arriving from the previous window.
        knot_drift: (N,) at each knot the largest drift of a point (marionette) or output coordinate.
        cost: the cost (5)/(34)/(7) of the simulated motion (Simpson on the fine grid); cost_terms: its terms.
        reported_cost: the answer's own cost; cost_relative_error: ``|cost - reported| / reported``.
        rms_drift, max_drift: RMS (over time, by the trapezoid rule in ``tau`` on the knots, and over the
            points or coordinates: a graded mesh's fine start counts for its duration, not its knot count) and
            largest drift, in ``drift_unit`` (metres of the marionette's points, else output units).
        tracking_rms: RMS (the same way) distance of the simulated outputs from ``target`` at the knots, same
            unit; reported_tracking_rms: the answer's own.
        growth_rate: [1/s] open loop only (else None), see :func:`growth_rate`.
        feedback_ratio: closed loop only (else None): RMS of ``u - u_nominal`` over RMS of ``u_nominal``.
        integrator, accuracy: what integrated it, and its tolerance (Drake's target accuracy or scipy's rtol).
        interpolation: the inputs between knots (:data:`~workbench.referee.trajectory.INTERPOLATION`).
        restarts: knot indices where the simulation (re)started from a state.
        settings: the options (window, start offset, plant, subdivisions, integrator steps, ...).
        message: empty, or why the simulation stopped early (its remaining samples NaN, cost and drifts inf).
        wall_seconds: wall time of the simulation.
    """

    kind: str
    tau: np.ndarray
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    u_nominal: np.ndarray
    target: np.ndarray
    knot_drift: np.ndarray
    cost: float
    cost_terms: dict
    reported_cost: float
    cost_relative_error: float
    rms_drift: float
    max_drift: float
    drift_unit: str
    tracking_rms: float
    reported_tracking_rms: float
    growth_rate: float | None
    feedback_ratio: float | None
    integrator: str
    accuracy: float
    interpolation: str
    restarts: tuple
    settings: dict = field(default_factory=dict)
    message: str = ""
    wall_seconds: float = 0.0

    @property
    def completed(self) -> bool:
        """Whether the simulation reached the end of the horizon."""
        return not self.message

    def summary(self) -> dict:
        """The scalar facts, JSON-ready (the keys a study's summary reports)."""
        out = {
            "kind": self.kind,
            "cost": float(self.cost),
            "cost_terms": {k: float(v) for k, v in self.cost_terms.items()},
            "reported_cost": float(self.reported_cost),
            "cost_relative_error": float(self.cost_relative_error),
            "rms_drift": float(self.rms_drift),
            "max_drift": float(self.max_drift),
            "drift_unit": self.drift_unit,
            "tracking_error": float(self.tracking_rms),
            "reported_tracking_error": float(self.reported_tracking_rms),
            "integrator": self.integrator,
            "accuracy": float(self.accuracy),
            "interpolation": self.interpolation,
            "completed": self.completed,
            "message": self.message,
            "wall_seconds": float(self.wall_seconds),
            "settings": _jsonable(self.settings),
        }
        if self.growth_rate is not None:
            out["growth_rate"] = float(self.growth_rate)
        if self.feedback_ratio is not None:
            out["feedback_ratio"] = float(self.feedback_ratio)
        return out


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value


# ---------------------------------------------------------------------- the answer
def answer_trajectory(
    solution: TrackingSolution, problem: TrackingProblem, subdivisions: int = DEFAULT_SUBDIVISIONS
) -> AnswerTrajectory:
    """The answer's :class:`~workbench.referee.trajectory.AnswerTrajectory` (checked against the problem)."""
    if not isinstance(problem, TrackingProblem):
        raise InputError(f"problem must be a TrackingProblem, got {type(problem).__name__}")
    tau = np.asarray(solution.tau, float)
    if tau.shape != (problem.num_points,):
        raise DimensionError(f"the answer has {tau.size} knots, the problem {problem.num_points}")
    x = np.asarray(solution.x, float)
    if x.shape[1:] != (problem.system.num_states,):
        raise DimensionError(f"the answer's states have shape {x.shape}, the system {problem.system.num_states}")
    return AnswerTrajectory(
        tau, x, solution.u, solution.v, problem.system, subdivisions, problem.scheme.input_interpolation
    )


def _is_marionette(system) -> bool:
    module = sys.modules.get("workbench.marionette.system")  # not loaded: no marionette exists (and numba stays out)
    return module is not None and isinstance(system, module.Marionette)


# ---------------------------------------------------------------------- integrators
class _NonFinite(Exception):
    pass


class _ScipyEngine:
    """``dx/dtau = v f(x, u, t)`` by ``solve_ivp``, one call per knot interval, sampled on the fine grid."""

    def __init__(self, system: ControlSystem, traj: AnswerTrajectory, rtol: float, atol: float, method: str):
        self.system, self.traj = system, traj
        self.rtol, self.atol, self.method = float(rtol), float(atol), method
        self.integrator = f"scipy solve_ivp {method} on dx/dtau = v f(x, u, t), restarted at every knot"
        self.accuracy = self.rtol
        self.stats = {"rtol": self.rtol, "atol": self.atol, "derivative_evaluations": 0}

    def run(self, x_start, k_start: int, k_end: int, controller):
        traj, system, S = self.traj, self.system, self.traj.subdivisions
        n = system.num_states
        out = np.empty(((k_end - k_start) * S + 1, n))
        out[0] = x_start
        x = np.asarray(x_start, float)

        def rhs(s, z):
            f = np.asarray(system.f(z, controller(s, z), traj.t_at(s)), float)
            if not np.all(np.isfinite(f)):
                raise _NonFinite(s, z)
            return traj.v_at(s) * f

        for k in range(k_start, k_end):
            s_eval = traj.fine_tau[k * S : (k + 1) * S + 1]
            try:
                result = solve_ivp(
                    rhs, (s_eval[0], s_eval[-1]), x, method=self.method, t_eval=s_eval, rtol=self.rtol, atol=self.atol
                )
            except _NonFinite as bad:
                raise SolverError(
                    f"{system.name}: f turned non-finite at tau = {bad.args[0]:.6g} s, x = {format_vector(bad.args[1])}"
                ) from None
            self.stats["derivative_evaluations"] += int(result.nfev)
            if not result.success or result.y.shape[1] != s_eval.size or not np.all(np.isfinite(result.y)):
                raise SolverError(
                    f"{system.name}: {self.method} failed in the knot interval from tau = {s_eval[0]:.6g} s: {result.message}"
                )
            i0 = (k - k_start) * S
            out[i0 + 1 : i0 + S + 1] = result.y[:, 1:].T
            x = result.y[:, -1]
        return out, _outputs(system, out)


class _RefereeEngine:
    """The marionette on :class:`MarionetteReferee`, in system time ``t = W(tau)``."""

    def __init__(self, referee, traj: AnswerTrajectory):
        self.referee, self.traj = referee, traj
        self.integrator = referee.description
        self.accuracy = referee.accuracy
        self.stats = {"steps": 0, "derivative_evaluations": 0, "k1": float(referee.parameters.k1)}

    def run(self, x_start, k_start: int, k_end: int, controller):
        traj, S = self.traj, self.traj.subdivisions
        times = traj.fine_t[k_start * S : k_end * S + 1]
        run = self.referee.simulate(x_start, times, lambda t, x: controller(traj.tau_of_t(t), x))
        self.stats["steps"] += run.steps
        self.stats["derivative_evaluations"] += run.derivative_evaluations
        return run.states, run.points.reshape(times.size, -1)


def _outputs(system: ControlSystem, xs: np.ndarray) -> np.ndarray:
    if system.output_matrix is not None:
        return xs @ np.asarray(system.output_matrix, float).T
    return np.array([system.h(x) for x in xs])


def _engine(problem, traj, plant, referee, rtol, atol, method, accuracy):
    """The integrator for ``plant`` (default the problem's system): the referee for a marionette, else scipy."""
    plant = problem.system if plant is None else plant
    if not isinstance(plant, ControlSystem):
        raise InputError(f"plant must be a ControlSystem, got {type(plant).__name__}")
    s = problem.system
    if (plant.num_states, plant.num_inputs, plant.num_outputs) != (s.num_states, s.num_inputs, s.num_outputs):
        raise DimensionError(f"plant {plant.name} has other dimensions than the problem's {s.name}")
    if _is_marionette(plant):
        if referee is None:
            from workbench.referee.marionette_referee import REFEREE_ACCURACY, MarionetteReferee

            referee = MarionetteReferee(
                parameters=plant.parameters, accuracy=REFEREE_ACCURACY if accuracy is None else accuracy
            )
        return _RefereeEngine(referee, traj), plant
    if referee is not None:
        raise InputError("a referee is for the marionette only; this plant is integrated by scipy")
    for name, value in (("rtol", rtol), ("atol", atol)):
        if not (np.isfinite(value) and value > 0):
            raise InputError(f"{name} must be > 0, got {value}")
    return _ScipyEngine(plant, traj, rtol, atol, method), plant


# ---------------------------------------------------------------------- quadrature, drift
def _simpson_weights(traj: AnswerTrajectory, k_start: int, k_end: int) -> np.ndarray:
    """Composite Simpson weights on the fine points of knot intervals ``k_start .. k_end - 1``."""
    S = traj.subdivisions
    base = np.ones(S + 1)
    base[1:-1:2] = 4.0
    base[2:-1:2] = 2.0
    w = np.zeros((k_end - k_start) * S + 1)
    for k in range(k_start, k_end):
        i0 = (k - k_start) * S
        w[i0 : i0 + S + 1] += base * (traj.h[k] / S / 3.0)
    return w


def _target(problem: TrackingProblem, solution: TrackingSolution, tau: np.ndarray) -> np.ndarray:
    r = problem.reference(tau)
    if problem.output_warp is None or solution.c is None:
        return r
    return np.asarray(problem.output_warp.apply(solution.c, r), float)


def _integrands(problem: TrackingProblem, e, u, v) -> dict:
    Q, R = problem.Q, problem.R_u
    tracking = problem.tracking_scale * np.einsum("kp,pq,kq->k", e, Q, e)
    uRu = np.einsum("km,mn,kn->k", u, R, u) if u.shape[1] else np.zeros(len(e))
    if problem.effort == "system_time_average":
        return {"tracking": tracking, "effort": uRu / problem.duration, "time_warp": np.zeros(len(e))}
    return {"tracking": tracking, "effort": v * uRu, "time_warp": problem.R_v * (v - 1.0) ** 2}


def _output_warp_cost(problem, solution) -> float:
    if problem.output_warp is None or solution.c is None:
        return 0.0
    return float(problem.output_warp.regularizer(solution.c)[0])


def _time_rms(distances: np.ndarray, tau: np.ndarray) -> float:
    """``sqrt(int mean_g d^2 dtau / T)`` of per-knot distances (N, G), by the trapezoid rule on the knots ``tau``."""
    tau = np.asarray(tau, float)
    h = np.diff(tau)
    weights = np.zeros(tau.size)
    weights[:-1] += h / 2
    weights[1:] += h / 2
    return float(np.sqrt(np.sum(weights * np.mean(np.asarray(distances, float) ** 2, axis=1)) / (tau[-1] - tau[0])))


def _drift_groups(system) -> tuple[int, str]:
    if _is_marionette(system):
        return 2, "m (distance of each of the marionette's ten points)"
    return 1, "output units (each output coordinate)"


def _distances(a: np.ndarray, b: np.ndarray, group: int) -> np.ndarray:
    """(N, p / group) distances of ``a`` and ``b`` (N, p), point by point."""
    d = (a - b).reshape(a.shape[0], -1, group)
    return np.sqrt(np.sum(d * d, axis=2))


# ---------------------------------------------------------------------- linearisation
def _one_blas_thread():
    """A context with the BLAS on one thread: the small matrices here are 100-500 times slower with OpenBLAS's
    threads waking for each (measured with another process on the second core: scipy's ``expm`` of a 2 x 2
    matrix 7.7 ms against 16 us).  ``threadpoolctl`` where installed (it comes with scikit-learn), else nothing."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a plain environment runs as it is
        return contextlib.nullcontext()
    return threadpool_limits(1)


def _linearise(traj: AnswerTrajectory, system: ControlSystem):
    """``A = v f_x``, ``B = v f_u`` of ``dx/dtau`` at the nominal states on the fine grid: (M, n, n), (M, n, m)."""
    s = traj.fine_tau
    X, U, V, T = traj.x_nominal(s), traj.u_at(s), traj.v_at(s), traj.t_at(s)
    n, m = system.num_states, system.num_inputs
    A = np.empty((s.size, n, n))
    B = np.empty((s.size, n, m))
    for j in range(s.size):
        _, f_x, f_u, _ = system.f_jacobians(X[j], U[j], T[j])
        A[j] = V[j] * np.asarray(f_x, float)
        B[j] = V[j] * np.asarray(f_u, float).reshape(n, m)
    return A, B


def _growth_rate(traj: AnswerTrajectory, A: np.ndarray) -> float:
    """``log sigma_max(Phi(T)) / W(T)``, ``Phi`` the product of ``expm(delta (A_j + A_{j+1}) / 2)`` on the fine grid."""
    n = A.shape[1]
    phi = np.eye(n)
    log_scale = 0.0
    steps = np.diff(traj.fine_tau)
    for j, delta in enumerate(steps):
        phi = expm(0.5 * delta * (A[j] + A[j + 1])) @ phi
        norm = np.linalg.norm(phi, 2)
        if not np.isfinite(norm) or norm <= 0:
            return float("inf")
        phi /= norm
        log_scale += np.log(norm)
    return float((log_scale + np.log(np.linalg.norm(phi, 2))) / traj.system_duration)


def _single_threaded(function):
    @functools.wraps(function)
    def wrapper(*args, **kwargs):
        with _one_blas_thread():
            return function(*args, **kwargs)

    return wrapper


@_single_threaded
def growth_rate(
    solution: TrackingSolution, problem: TrackingProblem, subdivisions: int = DEFAULT_SUBDIVISIONS
) -> float:
    """The answer's instability [1/s of system time]: ``log sigma_max(Phi) / W(T)``.

    ``Phi`` is the state-transition matrix over the horizon of the linearisation
    ``d(dx)/dtau = v f_x(x(tau), u(tau), t(tau)) dx`` along the answer (nominal state between
    knots, :class:`~workbench.referee.trajectory.AnswerTrajectory`), from the system's exact
    ``f_jacobians`` on the fine grid, each step ``expm`` of the step's mean matrix (exact for
    a linear time-invariant system: ``x' = a x + u`` gives ``a``).  Positive: perturbations
    grow about ``e^(rate t)`` and an open-loop re-simulation drifts even if the answer is faithful.
    """
    traj = answer_trajectory(solution, problem, subdivisions)
    A, _ = _linearise(traj, problem.system)
    return _growth_rate(traj, A)


def _lqr_weights(problem: TrackingProblem, traj: AnswerTrajectory, state_weight, input_weight):
    """``Q_x`` (M, n, n) and ``R`` (m, m) of the tracking LQR (see :func:`tvlqr_gains`)."""
    system = problem.system
    n, m = system.num_states, system.num_inputs
    M = traj.fine_tau.size
    if state_weight is None:
        X = traj.x_nominal(traj.fine_tau)
        Qx = np.empty((M, n, n))
        for j in range(M):
            _, h_x = system.h_jacobian(X[j])
            h_x = np.asarray(h_x, float).reshape(system.num_outputs, n)
            Qx[j] = h_x.T @ problem.Q @ h_x
        floor = 1e-6 * max(1.0, float(np.max(np.abs(Qx))))
        Qx += floor * np.eye(n)
    else:
        Qx = np.broadcast_to(as_weight_matrix("state_weight", state_weight, n), (M, n, n))
    if input_weight is None:
        R = np.asarray(problem.R_u, float)
        if m and np.linalg.eigvalsh(R).min() <= 1e-12 * max(1.0, float(np.abs(R).max())):
            R = 1e-3 * max(float(np.linalg.eigvalsh(problem.Q).max()), 1e-12) * np.eye(m)
    else:
        R = as_weight_matrix("input_weight", input_weight, m)
        if m and np.linalg.eigvalsh(R).min() <= 0:
            raise InputError("input_weight must be positive definite")
    return Qx, R


def _riccati(traj: AnswerTrajectory, A, B, Qx, R) -> np.ndarray:
    """Gains (M, m, n) of the discrete Riccati recursion on the fine grid (zero-order-hold exact discretisation)."""
    M, n, m = B.shape
    K = np.zeros((M, m, n))
    P = Qx[-1].copy()
    block = np.zeros((n + m, n + m))
    for j in range(M - 2, -1, -1):
        delta = traj.fine_tau[j + 1] - traj.fine_tau[j]
        block[:n, :n] = 0.5 * delta * (A[j] + A[j + 1])
        block[:n, n:] = 0.5 * delta * (B[j] + B[j + 1])
        E = expm(block)
        Ad, Bd = E[:n, :n], E[:n, n:]
        BtP = Bd.T @ P
        K[j] = np.linalg.solve(R * delta + BtP @ Bd, BtP @ Ad)
        P = Qx[j] * delta + Ad.T @ P @ (Ad - Bd @ K[j])
        P = 0.5 * (P + P.T)
    K[-1] = K[-2] if M > 1 else K[-1]
    return K


@_single_threaded
def tvlqr_gains(
    solution: TrackingSolution,
    problem: TrackingProblem,
    state_weight=None,
    input_weight=None,
    subdivisions: int = DEFAULT_SUBDIVISIONS,
) -> tuple[np.ndarray, np.ndarray]:
    """Time-varying LQR gains along the answer: ``(tau (M,), K (M, m, n))``, feedback ``u = u_nom - K (x - x_nom)``.

    The linearisation ``A = v f_x``, ``B = v f_u`` of ``dx/dtau = v f(x, u, t)`` from the system's
    exact ``f_jacobians`` at the nominal states on the fine grid, discretised exactly per step
    (zero-order hold of the step's mean ``A``, ``B``), and the discrete Riccati recursion of
    ``sum delta (dx' Q_x dx + du' R du)`` backward from ``P = Q_x(T)``.  Weights: ``state_weight``
    (n, n) (default: the tracking weight through the output, ``h_x' Q h_x``, plus ``1e-6`` of its
    largest entry on every state), ``input_weight`` (m, m) (default: the problem's ``R_u`` when
    positive definite, else ``1e-3`` of ``Q``'s largest eigenvalue times ``I``).
    """
    traj = answer_trajectory(solution, problem, subdivisions)
    A, B = _linearise(traj, problem.system)
    Qx, R = _lqr_weights(problem, traj, state_weight, input_weight)
    return traj.fine_tau.copy(), _riccati(traj, A, B, Qx, R)


# ---------------------------------------------------------------------- the three re-simulations
def _run(
    kind,
    solution,
    problem,
    traj,
    engine,
    plant,
    starts,
    controller,
    growth=None,
    feedback=False,
    settings=None,
) -> Resimulation:
    """Simulate the windows ``starts`` [(knot, state), ...] under ``controller(tau, x) -> u``; assemble the result."""
    N, S = traj.num_knots, traj.subdivisions
    Mfine = traj.fine_tau.size
    n, m, p = plant.num_states, plant.num_inputs, plant.num_outputs
    X = np.full((Mfine, n), np.nan)
    Y = np.full((Mfine, p), np.nan)
    U = np.full((Mfine, m), np.nan)
    U_nom = traj.u_at(traj.fine_tau).reshape(Mfine, m)
    target = _target(problem, solution, traj.fine_tau)
    V = traj.v_at(traj.fine_tau)
    totals = {"tracking": 0.0, "effort": 0.0, "time_warp": 0.0}
    feedback_sq = nominal_sq = 0.0
    message = ""
    bounds = list(starts) + [(N - 1, None)]
    started = time.perf_counter()
    for (k_a, x_a), (k_b, _) in zip(bounds[:-1], bounds[1:]):
        i_a, i_b = k_a * S, k_b * S
        try:
            xs, ys = engine.run(np.asarray(x_a, float), k_a, k_b, controller)
        except SolverError as error:
            message = str(error)
            break
        fine = traj.fine_tau[i_a : i_b + 1]
        # A system without inputs (the signal generator (19)-(20)) has an empty (M, 0) input array.
        us = np.array([np.asarray(controller(s, xk), float).reshape(m) for s, xk in zip(fine, xs)])
        us = us.reshape(len(fine), m)
        weights = _simpson_weights(traj, k_a, k_b)
        terms = _integrands(problem, ys - target[i_a : i_b + 1], us, V[i_a : i_b + 1])
        for name in totals:
            totals[name] += float(weights @ terms[name])
        du = us - U_nom[i_a : i_b + 1]
        feedback_sq += float(weights @ np.sum(du * du, axis=1))
        nominal_sq += float(weights @ np.sum(U_nom[i_a : i_b + 1] ** 2, axis=1))
        first = 0 if k_a == starts[0][0] else 1  # a restart keeps the state arriving from the window before
        X[i_a + first : i_b + 1] = xs[first:]
        Y[i_a + first : i_b + 1] = ys[first:]
        U[i_a + first : i_b + 1] = us[first:]
    wall = time.perf_counter() - started

    group, unit = _drift_groups(plant)
    knots = np.arange(N) * S
    reported_y = np.asarray(solution.y, float)
    reported_target = np.asarray(solution.target, float)
    if message:
        cost = float("inf")
        terms = {**{k: float("inf") for k in totals}, "output_warp": _output_warp_cost(problem, solution)}
        knot_drift = np.full(N, np.inf)
        rms_drift = max_drift = tracking_rms = float("inf")
        ratio = float("inf") if feedback else None
    else:
        terms = {**totals, "output_warp": _output_warp_cost(problem, solution)}
        cost = float(sum(terms.values()))
        distances = _distances(Y[knots], reported_y, group)
        knot_drift = distances.max(axis=1)
        rms_drift = _time_rms(distances, traj.tau)
        max_drift = float(distances.max())
        tracking_rms = _time_rms(_distances(Y[knots], reported_target, group), traj.tau)
        if feedback:
            ratio = (
                float(np.sqrt(feedback_sq / nominal_sq)) if nominal_sq > 0 else (0.0 if feedback_sq == 0 else np.inf)
            )
        else:
            ratio = None
    reported = float(solution.cost)
    relative = abs(cost - reported) / abs(reported) if reported != 0 else (0.0 if cost == 0 else float("inf"))
    return Resimulation(
        kind=kind,
        tau=traj.fine_tau.copy(),
        t=traj.fine_t,
        x=X,
        y=Y,
        u=U,
        u_nominal=U_nom,
        target=target,
        knot_drift=knot_drift,
        cost=cost,
        cost_terms=terms,
        reported_cost=reported,
        cost_relative_error=float(relative),
        rms_drift=rms_drift,
        max_drift=max_drift,
        drift_unit=unit,
        tracking_rms=tracking_rms,
        reported_tracking_rms=_time_rms(_distances(reported_y, reported_target, group), traj.tau),
        growth_rate=growth,
        feedback_ratio=ratio,
        integrator=engine.integrator,
        accuracy=float(engine.accuracy),
        interpolation=traj.interpolation,
        restarts=tuple(int(k) for k, _ in starts),
        settings={**(settings or {}), "subdivisions": S, "plant": plant.name, **engine.stats},
        message=message,
        wall_seconds=wall,
    )


@_single_threaded
def resimulate_open_loop(
    solution: TrackingSolution,
    problem: TrackingProblem,
    *,
    subdivisions: int = DEFAULT_SUBDIVISIONS,
    rtol: float = SCIPY_RTOL,
    atol: float = SCIPY_ATOL,
    method: str = SCIPY_METHOD,
    accuracy: float | None = None,
    referee=None,
    with_growth_rate: bool = True,
) -> Resimulation:
    """The answer's inputs applied open loop from the problem's ``x0``; with the answer's :func:`growth_rate`.

    ``rtol``, ``atol``, ``method``: scipy's (systems other than the marionette); ``accuracy`` or a
    ready ``referee`` (:class:`~workbench.referee.marionette_referee.MarionetteReferee`): the marionette's.
    """
    traj = answer_trajectory(solution, problem, subdivisions)
    engine, plant = _engine(problem, traj, None, referee, rtol, atol, method, accuracy)
    growth = _growth_rate(traj, _linearise(traj, problem.system)[0]) if with_growth_rate else None

    def controller(s, x):
        return traj.u_at(s)

    return _run("open_loop", solution, problem, traj, engine, plant, [(0, problem.x0)], controller, growth=growth)


def _window_starts(traj: AnswerTrajectory, window: float) -> list[int]:
    """Knots nearest to ``0, W, 2W, ...`` (reference time), without repeats, the last knot excluded."""
    count = int(np.floor(traj.duration / window + 1e-9)) + 1
    marks = traj.tau[0] + window * np.arange(count)
    knots = sorted({int(np.argmin(np.abs(traj.tau - mark))) for mark in marks})
    return [k for k in knots if k < traj.num_knots - 1] or [0]


@_single_threaded
def resimulate_windowed(
    solution: TrackingSolution,
    problem: TrackingProblem,
    window: float = DEFAULT_WINDOW,
    *,
    subdivisions: int = DEFAULT_SUBDIVISIONS,
    rtol: float = SCIPY_RTOL,
    atol: float = SCIPY_ATOL,
    method: str = SCIPY_METHOD,
    accuracy: float | None = None,
    referee=None,
) -> Resimulation:
    """The answer's inputs open loop, restarted from the answer's own state at the knot nearest every
    ``window`` seconds of reference time: its faithfulness to the dynamics, independent of stability.

    The drift at a restart knot is that of the state arriving from the window before.
    """
    window = float(window)
    if not (np.isfinite(window) and window > 0):
        raise InputError(f"window must be > 0 seconds, got {window}")
    traj = answer_trajectory(solution, problem, subdivisions)
    engine, plant = _engine(problem, traj, None, referee, rtol, atol, method, accuracy)
    return _restarted("windowed", solution, problem, traj, engine, plant, _window_starts(traj, window), window)


def _restarted(kind, solution, problem, traj, engine, plant, restart_knots, window=None) -> Resimulation:
    """The answer's inputs open loop, restarted from the answer's state at the knots ``restart_knots``."""
    starts = [(k, traj.x[k]) for k in restart_knots]
    settings = None if window is None else {"window_seconds": window}

    def controller(s, x):
        return traj.u_at(s)

    return _run(kind, solution, problem, traj, engine, plant, starts, controller, settings=settings)


@_single_threaded
def resimulate_intervals(
    solution: TrackingSolution,
    problem: TrackingProblem,
    *,
    subdivisions: int = DEFAULT_SUBDIVISIONS,
    rtol: float = SCIPY_RTOL,
    atol: float = SCIPY_ATOL,
    method: str = SCIPY_METHOD,
    accuracy: float | None = None,
    referee=None,
) -> Resimulation:
    """The answer's inputs open loop, restarted from the answer's own state at the start of every interval of
    its scheme (every knot for the trapezoid, every interval end for Hermite-Simpson): the windowed run with
    one interval per window.

    At an interval's points ``knot_drift`` is then the scheme's *local* error there: what one interval of
    the continuous motion, started on the answer, leaves between it and the answer (``O(h^3)`` for the
    trapezoid, ``O(H^5)`` for Hermite-Simpson).  The windowed drift is these errors grown along the motion
    and summed over a window; :func:`~workbench.referee.refinement.local_errors` reads them per interval.
    """
    traj = answer_trajectory(solution, problem, subdivisions)
    engine, plant = _engine(problem, traj, None, referee, rtol, atol, method, accuracy)
    starts = [0] + interval_ends(problem.scheme, problem.num_points)[:-1].tolist()
    return _restarted("intervals", solution, problem, traj, engine, plant, starts)


@_single_threaded
def resimulate_closed_loop(
    solution: TrackingSolution,
    problem: TrackingProblem,
    *,
    start_offset=None,
    plant: ControlSystem | None = None,
    state_weight=None,
    input_weight=None,
    subdivisions: int = DEFAULT_SUBDIVISIONS,
    rtol: float = SCIPY_RTOL,
    atol: float = SCIPY_ATOL,
    method: str = SCIPY_METHOD,
    accuracy: float | None = None,
    referee=None,
) -> Resimulation:
    """The answer tracked by a time-varying LQR (:func:`tvlqr_gains`), from ``x0 + start_offset``, on ``plant``.

    ``u = clip(u_nom(tau) - K(tau) (x - x_nom(tau)), u_min, u_max)`` with the gains linear between
    fine-grid points and ``x_nom`` the answer's nominal state (cubic Hermite on the knots).  The gains
    come from the problem's system; ``plant`` (default the same) is what is simulated: for the
    marionette a :class:`~workbench.marionette.system.Marionette` whose string constants the referee
    applies (e.g. :func:`~workbench.referee.marionette_referee.with_string_constant` for ``k1`` +-5 %).
    ``start_offset`` (n,): e.g. :func:`~workbench.referee.marionette_referee.marionette_start_perturbation`.
    ``feedback_ratio`` = RMS(``u - u_nom``) / RMS(``u_nom``) over the horizon.
    """
    traj = answer_trajectory(solution, problem, subdivisions)
    engine, simulated = _engine(problem, traj, plant, referee, rtol, atol, method, accuracy)
    system = problem.system
    n, m = system.num_states, system.num_inputs
    x_start = np.array(problem.x0, float)
    offset_norm = 0.0
    if start_offset is not None:
        offset = check_finite("start_offset", start_offset).reshape(-1)
        if offset.shape != (n,):
            raise DimensionError(f"start_offset has {offset.size} entries, the system {n} states")
        x_start = x_start + offset
        offset_norm = float(np.linalg.norm(offset))
    if m:
        A, B = _linearise(traj, system)
        Qx, R = _lqr_weights(problem, traj, state_weight, input_weight)
        K = _riccati(traj, A, B, Qx, R)
    else:
        K = np.zeros((traj.fine_tau.size, 0, n))
    lower = -np.inf * np.ones(m) if problem.u_min is None else np.asarray(problem.u_min, float)
    upper = np.inf * np.ones(m) if problem.u_max is None else np.asarray(problem.u_max, float)
    fine = traj.fine_tau.tolist()
    last = len(fine) - 2
    dK = np.diff(K, axis=0)

    def controller(s, x):
        j = min(max(bisect.bisect_right(fine, s) - 1, 0), last)
        gain = K[j] + ((s - fine[j]) / (fine[j + 1] - fine[j])) * dK[j]
        return np.minimum(np.maximum(traj.u_at(s) - gain @ (x - traj.x_nominal(s)), lower), upper)

    settings = {
        "start_offset_norm": offset_norm,
        "gains_from": system.name,
        "max_gain": float(np.abs(K).max()) if K.size else 0.0,
    }
    return _run(
        "closed_loop",
        solution,
        problem,
        traj,
        engine,
        simulated,
        [(0, x_start)],
        controller,
        feedback=True,
        settings=settings,
    )
