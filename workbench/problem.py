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
from typing import Any, Optional

import numpy as np

from workbench.errors import DimensionError, InputError
from workbench.reference import Reference
from workbench.systems import ControlSystem, check_finite
from workbench.time_warps import LinearWarp, NonparametricWarp, PolynomialWarp, TimeWarp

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
        raise InputError(f"{name} must be positive semidefinite (a weight), got eigenvalue {np.min(np.linalg.eigvalsh(array)):.3g}")
    return array


@dataclass
class TrackingProblem:
    """Everything that defines one warped tracking problem.

    Fields:
        system: the :class:`~workbench.systems.ControlSystem` (n states, m inputs, p outputs).
        reference: the reference ``r_bar`` (p outputs), duration ``T`` seconds of reference time.
        x0: (n,) initial state.
        Q: (p, p) tracking weight (scalar or diagonal accepted).
        R_u: (m, m) effort weight.
        R_v: time-warp regularisation weight (>= 0), per (v - 1)^2 per second.
        time_warp: a :class:`~workbench.time_warps.TimeWarp` (default nonparametric).
        output_warp: None (identity) or an output warp with ``linear_map``/``regularizer``.
        num_knots: N, uniform knots on ``[0, T]``.
        v_min, v_max: bounds on ``v = w'`` at every knot (``v_min > 0``).
        u_min, u_max: optional (m,) input bounds.
        effort: ``"paper5"`` (eq. 5) or ``"system_time_average"`` (eq. 7, linear warps only).
        x_min, x_max: optional (n,) state bounds at every knot (``-inf``/``inf`` entries allowed).
        F_max: optional bound ``|F| <= F_max`` on the auxiliary values of the implicit form
            (for a mechanical system the accelerations): it keeps the solver's trial points out of
            regions where stiff forces overflow, without changing any physical solution inside it.
        c_min, c_max: optional (nc,) bounds on the output-warp parameters.
    """

    system: ControlSystem
    reference: Reference
    x0: np.ndarray
    Q: Any = 1.0
    R_u: Any = 0.0
    R_v: float = 0.0
    time_warp: TimeWarp = field(default_factory=NonparametricWarp)
    output_warp: Optional[Any] = None
    num_knots: int = 101
    v_min: float = 0.05
    v_max: Optional[float] = None
    u_min: Optional[np.ndarray] = None
    u_max: Optional[np.ndarray] = None
    effort: str = "paper5"
    x_min: Optional[np.ndarray] = None
    x_max: Optional[np.ndarray] = None
    F_max: Optional[float] = None
    c_min: Optional[np.ndarray] = None
    c_max: Optional[np.ndarray] = None

    def __post_init__(self):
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
        if not (np.isfinite(self.R_v) and self.R_v >= 0):
            raise InputError(f"R_v must be finite and >= 0, got {self.R_v}")
        if not (np.isfinite(self.v_min) and self.v_min > 0):
            raise InputError(f"v_min must be > 0 so that the time warp stays strictly increasing, got {self.v_min}")
        if self.v_max is not None and not (self.v_max > self.v_min):
            raise InputError(f"v_max = {self.v_max} must exceed v_min = {self.v_min}")
        if int(self.num_knots) < 3:
            raise InputError(f"num_knots must be >= 3, got {self.num_knots}")
        self.num_knots = int(self.num_knots)
        for bound_name in ("u_min", "u_max"):
            bound = getattr(self, bound_name)
            if bound is not None:
                bound = np.broadcast_to(np.asarray(bound, dtype=float), (m,)).copy()
                if np.any(np.isnan(bound)):
                    raise InputError(f"{bound_name} has NaN entries")
                setattr(self, bound_name, bound)
        for bound_name in ("x_min", "x_max"):
            bound = getattr(self, bound_name)
            if bound is not None:
                bound = np.broadcast_to(np.asarray(bound, dtype=float), (n,)).copy()
                if np.any(np.isnan(bound)):
                    raise InputError(f"{bound_name} has NaN entries")
                setattr(self, bound_name, bound)
        if self.x_min is not None and np.any(self.x0 < self.x_min):
            raise InputError(f"x0 lies below x_min at index {int(np.argmax(self.x0 < self.x_min))}")
        if self.x_max is not None and np.any(self.x0 > self.x_max):
            raise InputError(f"x0 lies above x_max at index {int(np.argmax(self.x0 > self.x_max))}")
        if self.F_max is not None and not (self.F_max > 0):
            raise InputError(f"F_max must be > 0, got {self.F_max}")
        if self.effort not in ("paper5", "system_time_average"):
            raise InputError(f"effort must be 'paper5' or 'system_time_average', got {self.effort!r}")
        if self.effort == "system_time_average" and not isinstance(self.time_warp, LinearWarp):
            raise InputError("effort='system_time_average' (eq. 7) is implemented for the linear time warp only")
        if self.output_warp is not None:
            nc = self.output_warp.num_parameters
            A, _ = self.output_warp.linear_map(self.reference.values[:2])
            if A.shape[1] != p:
                raise DimensionError(f"output warp maps {A.shape[1]} outputs, but {system.name} has {p}")
            if A.shape[2] != nc:
                raise DimensionError(f"output warp has {nc} parameters but its linear map uses {A.shape[2]}")
            for bound_name in ("c_min", "c_max"):
                bound = getattr(self, bound_name)
                if bound is not None:
                    setattr(self, bound_name, np.broadcast_to(np.asarray(bound, dtype=float), (nc,)).copy())

    @property
    def duration(self) -> float:
        return self.reference.duration

    @property
    def tau(self) -> np.ndarray:
        """(N,) knots of reference time, seconds."""
        return np.linspace(0.0, self.duration, self.num_knots)

    @property
    def quadrature_weights(self) -> np.ndarray:
        """(N,) trapezoid weights on the knots: ``int g dtau ~ sum_k weights_k g_k``."""
        h = np.diff(self.tau)
        weights = np.zeros(self.num_knots)
        weights[:-1] += h / 2
        weights[1:] += h / 2
        return weights

    @property
    def tracking_scale(self) -> float:
        """``1/T`` for the averaged cost (7), else 1."""
        return 1.0 / self.duration if self.effort == "system_time_average" else 1.0

    def quadrature_cost_terms(self, e: np.ndarray, u: np.ndarray, v: np.ndarray) -> dict:
        """``tracking``, ``effort`` and ``time_warp`` of (5)/(34)/(7) by the trapezoid rule on the knots.

        Shapes: ``e = y - s(r_bar)`` (N, p), ``u`` (N, m), ``v`` (N,).  The transcription and the
        costate solver both evaluate their cost through this one function.
        """
        w = self.quadrature_weights
        tracking = self.tracking_scale * float(np.sum(w * np.einsum("kp,pq,kq->k", e, self.Q, e)))
        uRu = np.einsum("km,mn,kn->k", u, self.R_u, u) if u.shape[1] else np.zeros(w.size)
        if self.effort == "system_time_average":
            return {"tracking": tracking, "effort": float(np.sum(w * uRu)) / self.duration, "time_warp": 0.0}
        return {"tracking": tracking, "effort": float(np.sum(w * v * uRu)),
                "time_warp": self.R_v * float(np.sum(w * (v - 1.0) ** 2))}

    def reference_on_knots(self) -> np.ndarray:
        """(N, p) ``r_bar(tau_k)``."""
        return self.reference(self.tau)

    def check_time_warp_parameters(self, theta: np.ndarray) -> None:
        if isinstance(self.time_warp, PolynomialWarp):
            self.time_warp.check_parameters(theta, self.tau, self.v_min)
