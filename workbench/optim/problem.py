"""The time- and output-warped tracking problem (paper eqs. 3-5 and 34), as data.

In reference time ``tau`` the state is ``(x, t)`` and the inputs ``(u, v)``::

    dx/dtau = v f(x, u, t),   dt/dtau = v,   x(0) = x0,   t(0) = 0,     (3)

and the cost is (5), extended by an output warp ``s`` as in (34)::

    J = int_0^T ||y - s(r_bar)||_Q^2 + v ||u||_{R_u}^2 + R_v (v - 1)^2 dtau  +  J_outwarp(c).

``v >= v_min > 0`` keeps ``w = t(tau)`` strictly increasing.  With
``effort="system_time_average"`` the cost is the paper's (7) instead: the tracking
error averaged over reference time, ``(1/T) int ||y - r||_Q^2 dtau``, and the effort
averaged over system time, ``(1/w(T)) int v ||u||_R^2 dtau``, which for a linear
warp is ``(1/T) int ||u||_R^2 dtau``; no ``R_v`` term.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.errors import DimensionError, InputError
from workbench.optim.reference import Reference
from workbench.optim.schemes import TRAPEZOID, CollocationScheme, HermiteSimpsonScheme, TrapezoidScheme
from workbench.systems.base import ControlSystem, check_finite, format_vector
from workbench.warps.time import NonparametricWarp, TimeWarp

__all__ = ["TrackingProblem", "as_weight_matrix"]


def as_weight_matrix(name: str, value, size: int) -> np.ndarray:
    """A scalar, a (size,) diagonal or a (size, size) symmetric positive semidefinite matrix, as a matrix."""
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = array * np.eye(size)
    elif array.ndim == 1:
        if array.size != size:
            raise DimensionError(f"{name} has {array.size} diagonal entries, expected {size}")
        array = np.diag(array)
    if array.shape != (size, size):
        raise DimensionError(f"{name} has shape {array.shape}, expected ({size}, {size})")
    check_finite(name, array)
    if not np.allclose(array, array.T):
        raise InputError(f"{name} must be symmetric")
    if size and np.min(np.linalg.eigvalsh(array)) < -1e-12 * max(1.0, np.abs(array).max()):
        raise InputError(
            f"{name} must be positive semidefinite (a weight), got eigenvalue {np.min(np.linalg.eigvalsh(array)):.3g}"
        )
    return array


def _real(name: str, value, allow_inf: bool = False) -> float:
    """``value`` as a float, or an :class:`InputError` naming ``name``: a real number, not NaN, finite unless ``allow_inf``.

    ``float()`` alone would take ``True`` and ``"1e3"`` and let NaN through every comparison.
    """
    array = np.asarray(value) if not isinstance(value, (str, bytes)) else None
    if isinstance(value, (bool, np.bool_)) or array is None or array.ndim != 0 or array.dtype.kind not in "iuf":
        raise InputError(f"{name} must be a real number, got {value!r}")
    number = float(array)
    if np.isnan(number) or (not allow_inf and not np.isfinite(number)):
        raise InputError(f"{name} must be {'a number, not NaN' if allow_inf else 'finite'}, got {number}")
    return number


def _num_knots(value) -> int:
    """``num_knots`` as an int >= 3 (two trapezoid intervals), refusing bools, floats and strings by name.

    ``int()`` would turn 5.5 into 5 and True into 1 silently, and fail on ``"abc"`` with a bare ValueError.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(f"num_knots must be an integer >= 3, got {value!r} ({type(value).__name__})")
    if value < 3:
        raise InputError(f"num_knots must be >= 3, got {value}")
    return int(value)


def _bound(name: str, value, size: int, what: str) -> np.ndarray:
    """An optional bound as a (size,) float vector (a scalar is repeated); NaN or a wrong size is refused."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name} must be numbers, got {value!r}") from error
    if array.ndim > 1 or (array.ndim == 1 and array.size != size):
        raise DimensionError(f"{name} has shape {array.shape}, expected a scalar or ({size},) (one per {what})")
    array = np.broadcast_to(array, (size,)).copy()
    if np.any(np.isnan(array)):
        raise InputError(f"{name} has NaN entries (first at index {int(np.argmax(np.isnan(array)))})")
    return array


def _check_bound_pair(lower_name: str, lower, upper_name: str, upper) -> None:
    """Refuse an empty box: a lower bound above its upper bound, ``+inf`` below or ``-inf`` above.

    A solver given such a box stops with a bare "invalid input" (SNOPT: kInvalidInput) that names no field.
    """
    if lower is not None and np.any(lower == np.inf):
        raise InputError(f"{lower_name} is +inf at index {int(np.argmax(lower == np.inf))}: no value lies above it")
    if upper is not None and np.any(upper == -np.inf):
        raise InputError(f"{upper_name} is -inf at index {int(np.argmax(upper == -np.inf))}: no value lies below it")
    if lower is not None and upper is not None and np.any(lower > upper):
        i = int(np.argmax(lower > upper))
        raise InputError(
            f"{lower_name} > {upper_name} at index {i} ({lower[i]:g} > {upper[i]:g}): the bounds admit no value"
        )


@dataclass
class TrackingProblem:
    """Everything that defines one warped tracking problem.

    Fields:
        system: the :class:`~workbench.systems.base.ControlSystem` (n states, m inputs, p outputs).
        reference: the reference ``r_bar`` (p outputs), duration ``T`` seconds of reference time.
        x0: (n,) initial state.
        Q: (p, p) tracking weight (scalar or diagonal accepted).
        R_u: (m, m) effort weight.
        R_v: time-warp regularisation weight (>= 0), per (v - 1)^2 per second.
        time_warp: a :class:`~workbench.warps.time.TimeWarp` (default nonparametric).
        output_warp: None (identity) or an output warp with ``linear_map``/``regularizer``.
        num_knots: K (an int >= 3), uniform knots on ``[0, T]`` (the interval ends of the mesh).
        scheme: the collocation scheme (:mod:`workbench.optim.schemes`, default the trapezoid); its
            :meth:`points` put the decision variables on the knots (trapezoid) or on the knots and
            their midpoints (Hermite-Simpson): ``N = num_points`` points ``tau``.
        knots: optional (K,) mesh ``0 = tau_0 < ... < tau_{K-1} = T`` [s] (a graded mesh, e.g.
            :func:`~workbench.optim.schemes.graded_knots`); it sets ``num_knots = K``.
        v_min, v_max: bounds on ``v = w'`` at every knot (``v_min > 0``).
        u_min, u_max: optional (m,) input bounds (a scalar is repeated).
        u_rate_max: optional (m,) bound on the inputs' rate of change in *system* time,
            ``|u_{j+1} - u_j| <= u_rate_max (t_{j+1} - t_j)`` between consecutive points [input units/s]
            (``inf`` entries allowed; for the marionette, whose inputs are handle velocities, the handles'
            acceleration): linear rows in ``(u, t)``, :mod:`workbench.optim.linear_rows`.
        u_initial: optional (m,) value the input is held to at ``tau = 0`` (e.g. handles at rest).
        effort: ``"paper5"`` (eq. 5) or ``"system_time_average"`` (eq. 7, linear warps only).
        x_min, x_max: optional (n,) state bounds at every knot (``-inf``/``inf`` entries allowed).
        F_max: optional bound ``|F| <= F_max`` on the auxiliary values of the implicit form
            (for a mechanical system the accelerations): it keeps the solver's trial points out of
            regions where stiff forces overflow, without changing any physical solution inside it.
        c_min, c_max: optional (nc,) bounds on the output-warp parameters.

    Construction validates every field (types, finiteness, ranges, each lower bound at most its
    upper bound) and evaluates the system once at ``(x0, u = 0, t = 0)``
    (:meth:`~workbench.systems.base.ControlSystem.check_evaluation`), raising an
    :class:`~workbench.errors.InputError` naming the field or function before any solve.
    """

    system: ControlSystem
    reference: Reference
    x0: np.ndarray
    Q: Any = 1.0
    R_u: Any = 0.0
    R_v: float = 0.0
    time_warp: TimeWarp = field(default_factory=NonparametricWarp)
    output_warp: Any | None = None
    num_knots: int = 101
    v_min: float = 0.05
    v_max: float | None = None
    u_min: np.ndarray | float | None = None
    u_max: np.ndarray | float | None = None
    u_rate_max: np.ndarray | float | None = None
    u_initial: np.ndarray | float | None = None
    effort: str = "paper5"
    x_min: np.ndarray | None = None
    x_max: np.ndarray | None = None
    F_max: float | None = None
    c_min: np.ndarray | None = None
    c_max: np.ndarray | None = None
    scheme: CollocationScheme = TRAPEZOID
    knots: np.ndarray | None = None

    def __post_init__(self):
        # The kinds first: anything else fails below as an AttributeError that names no field.
        for name, kind in (("system", ControlSystem), ("reference", Reference), ("time_warp", TimeWarp)):
            if not isinstance(getattr(self, name), kind):
                raise InputError(f"{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}")
        if self.output_warp is not None and not all(
            hasattr(self.output_warp, a) for a in ("num_parameters", "linear_map", "regularizer")
        ):
            raise InputError(f"output_warp must be None or an output warp, got {type(self.output_warp).__name__}")
        system = self.system
        system.check_dimensions()
        n, m, p = system.num_states, system.num_inputs, system.num_outputs
        self.x0 = check_finite("x0", self.x0).reshape(-1)
        if self.x0.size != n:
            raise DimensionError(f"x0 has {self.x0.size} entries but {system.name} has {n} states")
        if self.reference.dimension != p:
            raise DimensionError(
                f"reference {self.reference.name!r} has dimension {self.reference.dimension} "
                f"but {system.name} has {p} outputs"
            )
        self.Q = as_weight_matrix("Q", self.Q, p)
        self.R_u = as_weight_matrix("R_u", self.R_u, m)
        self.R_v = _real("R_v", self.R_v)
        if self.R_v < 0:
            raise InputError(f"R_v must be >= 0, got {self.R_v}")
        self.v_min = _real("v_min", self.v_min)
        if not self.v_min > 0:
            raise InputError(f"v_min must be > 0 so that the time warp stays strictly increasing, got {self.v_min}")
        if self.v_max is not None:
            self.v_max = _real("v_max", self.v_max, allow_inf=True)
            if not self.v_max > self.v_min:
                raise InputError(f"v_max = {self.v_max} must exceed v_min = {self.v_min}")
        if not isinstance(self.scheme, (TrapezoidScheme, HermiteSimpsonScheme)):
            raise InputError(f"scheme must be a collocation scheme (workbench.optim.schemes), got {self.scheme!r}")
        if self.knots is not None:
            knots = check_finite("knots", self.knots).reshape(-1)
            if knots.size < 3 or np.any(np.diff(knots) <= 0):
                raise InputError(f"knots must be >= 3 strictly increasing times, got {knots.size} values")
            if knots[0] != 0.0 or abs(knots[-1] - self.duration) > 1e-9 * max(1.0, self.duration):
                raise InputError(
                    f"knots must run from 0 to the reference's duration {self.duration:g} s, "
                    f"got [{knots[0]:g}, {knots[-1]:g}]"
                )
            knots[-1] = self.duration
            self.knots = knots
            self.num_knots = int(knots.size)
        self.num_knots = _num_knots(self.num_knots)
        mesh = np.linspace(0.0, self.duration, self.num_knots) if self.knots is None else self.knots
        self._tau = self.scheme.points(mesh)
        self._tau.setflags(write=False)
        for bound_name in ("u_min", "u_max"):
            if getattr(self, bound_name) is not None:
                setattr(self, bound_name, _bound(bound_name, getattr(self, bound_name), m, "input"))
        _check_bound_pair("u_min", self.u_min, "u_max", self.u_max)
        if self.u_rate_max is not None:
            self.u_rate_max = _bound("u_rate_max", self.u_rate_max, m, "input")
            if np.any(self.u_rate_max <= 0):
                i = int(np.argmax(self.u_rate_max <= 0))
                raise InputError(f"u_rate_max must be > 0 (inf for no bound), got {self.u_rate_max[i]:g} at index {i}")
        if self.u_initial is not None:
            self.u_initial = check_finite("u_initial", _bound("u_initial", self.u_initial, m, "input"))
            for name, bound, outside in (("u_min", self.u_min, np.less), ("u_max", self.u_max, np.greater)):
                if bound is not None and np.any(outside(self.u_initial, bound)):
                    i = int(np.argmax(outside(self.u_initial, bound)))
                    raise InputError(f"u_initial[{i}] = {self.u_initial[i]:g} lies outside {name} = {bound[i]:g}")
        for bound_name in ("x_min", "x_max"):
            if getattr(self, bound_name) is not None:
                setattr(self, bound_name, _bound(bound_name, getattr(self, bound_name), n, "state"))
        _check_bound_pair("x_min", self.x_min, "x_max", self.x_max)
        if self.x_min is not None and np.any(self.x0 < self.x_min):
            raise InputError(f"x0 lies below x_min at index {int(np.argmax(self.x0 < self.x_min))}")
        if self.x_max is not None and np.any(self.x0 > self.x_max):
            raise InputError(f"x0 lies above x_max at index {int(np.argmax(self.x0 > self.x_max))}")
        if self.F_max is not None:
            self.F_max = _real("F_max", self.F_max, allow_inf=True)
            if not self.F_max > 0:
                raise InputError(f"F_max must be > 0, got {self.F_max}")
        if self.effort not in ("paper5", "system_time_average"):
            raise InputError(f"effort must be 'paper5' or 'system_time_average', got {self.effort!r}")
        if self.effort == "system_time_average" and not self.time_warp.constant_rate:
            raise InputError("effort='system_time_average' (eq. 7) is implemented for the linear time warp only")
        if self.output_warp is not None:
            nc = self.output_warp.num_parameters
            A, _ = self.output_warp.linear_map(self.reference.values[:2])
            if A.shape[1] != p:
                raise DimensionError(f"output warp maps {A.shape[1]} outputs, but {system.name} has {p}")
            if A.shape[2] != nc:
                raise DimensionError(f"output warp has {nc} parameters but its linear map uses {A.shape[2]}")
            for bound_name in ("c_min", "c_max"):
                if getattr(self, bound_name) is not None:
                    setattr(
                        self, bound_name, _bound(bound_name, getattr(self, bound_name), nc, "output-warp parameter")
                    )
            _check_bound_pair("c_min", self.c_min, "c_max", self.c_max)
        elif self.c_min is not None or self.c_max is not None:
            raise InputError("c_min/c_max bound output-warp parameters, but the problem has no output_warp")
        # One evaluation of f, h and their Jacobians at the initial state, so that a wrong shape or a NaN
        # is refused here, naming the function, rather than deep inside a solve.  u = 0 as in the default
        # initial guess, moved inside the input bounds when they exclude it.
        u_probe = np.zeros(m) if self.u_initial is None else self.u_initial.copy()
        if self.u_min is not None:
            u_probe = np.maximum(u_probe, self.u_min)
        if self.u_max is not None:
            u_probe = np.minimum(u_probe, self.u_max)
        system.check_evaluation(
            self.x0,
            u_probe,
            0.0,
            where=f"the initial state x0 = {format_vector(self.x0)}, u = {format_vector(u_probe)}, t = 0",
        )

    @property
    def duration(self) -> float:
        return self.reference.duration

    @property
    def tau(self) -> np.ndarray:
        """(N,) decision points of reference time [s]: the scheme's points of the knots (read-only)."""
        return self._tau

    @property
    def num_points(self) -> int:
        """N, the number of decision points (``num_knots`` for the trapezoid, ``2 num_knots - 1`` for Hermite-Simpson)."""
        return int(self._tau.size)

    @property
    def quadrature_weights(self) -> np.ndarray:
        """(N,) the scheme's quadrature on the points: ``int g dtau ~ sum_k weights_k g_k``."""
        return self.scheme.quadrature(self.tau)

    @property
    def tracking_scale(self) -> float:
        """``1/T`` for the averaged cost (7), else 1."""
        return 1.0 / self.duration if self.effort == "system_time_average" else 1.0

    def quadrature_cost_terms(self, e: np.ndarray, u: np.ndarray, v: np.ndarray) -> dict:
        """``tracking``, ``effort`` and ``time_warp`` of (5)/(34)/(7) by the scheme's quadrature on the points.

        Shapes: ``e = y - s(r_bar)`` (N, p), ``u`` (N, m), ``v`` (N,).  The transcription and the
        costate solver both evaluate their cost through this one function.
        """
        w = self.quadrature_weights
        tracking = self.tracking_scale * float(np.sum(w * np.einsum("kp,pq,kq->k", e, self.Q, e)))
        uRu = np.einsum("km,mn,kn->k", u, self.R_u, u) if u.shape[1] else np.zeros(w.size)
        if self.effort == "system_time_average":
            return {"tracking": tracking, "effort": float(np.sum(w * uRu)) / self.duration, "time_warp": 0.0}
        return {
            "tracking": tracking,
            "effort": float(np.sum(w * v * uRu)),
            "time_warp": self.R_v * float(np.sum(w * (v - 1.0) ** 2)),
        }

    def reference_on_knots(self) -> np.ndarray:
        """(N, p) ``r_bar(tau_k)``."""
        return self.reference(self.tau)

    def check_time_warp_parameters(self, theta: np.ndarray) -> None:
        # A warp whose rate bounds are not a box on its parameters checks them itself, naming the knot.
        self.time_warp.check_parameters(theta, self.tau, self.v_min)
