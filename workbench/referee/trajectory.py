"""An answer between its knots, as the transcription assumes it: the inputs every re-simulation applies.

The trapezoid scheme (:mod:`workbench.optim.schemes`) uses the answer only on its knots
``tau_k``: ``x_{k+1} - x_k = h_k/2 (v_k g_k + v_{k+1} g_{k+1})``, ``g = f(x, u, t)``.  The
continuous motion it stands for, and the one the referee simulates, is:

* ``u(tau)`` and ``v(tau)`` piecewise linear in reference time between the knots' values
  (what the trapezoid rule integrates exactly);
* ``t = W(tau) = int_0^tau v``, hence piecewise quadratic, and its inverse ``tau(t)`` (``v > 0``)
  for simulators that run in system time;
* the nominal state between knots, for the closed loop's feedback, the cubic Hermite
  interpolant of ``x_k`` with slopes ``dx/dtau = v_k f(x_k, u_k, t_k)``: for an answer that
  satisfies the trapezoid defects it is the trapezoid's own quadratic interpolant
  (piecewise-linear ``dx/dtau``).

:data:`INTERPOLATION` says this in one line for results and summaries.

Hermite-Simpson (``input_interpolation="quadratic"``): its points alternate interval ends and
midpoints, and on interval ``[tau_{2j}, tau_{2j+2}]`` the scheme's input is the quadratic through
``u_{2j}, u_{2j+1}, u_{2j+2}`` (the reading of separated Hermite-Simpson under which its local
error is ``O(H^5)``: a smooth input within each interval, continuous at its ends; Kelly, "An
Introduction to Trajectory Optimization", SIAM Review 2017, section 4), and so is ``v``: the scheme
collocates ``v f`` at the three points, so its reading of ``v`` is the same quadratic, and
``t = int v`` is then cubic on each interval (Simpson's rule at its end).  Measured on a puppet answer
whose ``v`` falls from 2.2 to 1.3 over its first 0.25 s: read piecewise linear, ``v`` put a kink into
``v f`` at every midpoint and the answer drifted 34 mm in its first 0.5 s window; read quadratic,
0.02 mm.  A quadratic ``v`` that dips to 0 or below inside an interval is refused (``t`` would not be
increasing).  :data:`INTERPOLATION_HERMITE_SIMPSON` says this; :func:`interpolation_of` picks the line.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from workbench.errors import DimensionError, InputError
from workbench.systems.base import ControlSystem, check_finite

__all__ = ["AnswerTrajectory", "INTERPOLATION", "INTERPOLATION_HERMITE_SIMPSON", "interpolation_of"]

#: the interpolation every re-simulation assumes between knots (stated in its result).
INTERPOLATION = (
    "u and v piecewise linear in reference time tau between knots (as the trapezoid rule assumes); "
    "t = int v dtau; nominal state between knots: cubic Hermite with slopes v f(x, u, t)"
)
#: the same for a Hermite-Simpson answer (points: interval ends and midpoints).
INTERPOLATION_HERMITE_SIMPSON = (
    "u and v quadratic on each Hermite-Simpson interval through its end and midpoint values; t = int v dtau "
    "(cubic on each interval); nominal state between points: cubic Hermite with slopes v f(x, u, t)"
)


def interpolation_of(input_interpolation: str) -> str:
    """The one-line statement of what an answer is between its points, for ``"linear"`` or ``"quadratic"`` inputs."""
    return INTERPOLATION_HERMITE_SIMPSON if input_interpolation == "quadratic" else INTERPOLATION


class AnswerTrajectory:
    """An answer's knots ``tau`` (N,), states ``x`` (N, n), inputs ``u`` (N, m), rates ``v`` (N,), interpolated.

    ``subdivisions`` (even, >= 2): each knot interval is split into that many equal steps for the
    fine grid :attr:`fine_tau` (``(N-1) subdivisions + 1`` points, knot ``k`` at index
    ``k * subdivisions``), on which results are sampled and the cost is integrated by Simpson's rule.
    """

    def __init__(
        self, tau, x, u, v, system: ControlSystem, subdivisions: int = 10, input_interpolation: str = "linear"
    ):
        tau = check_finite("tau", tau).reshape(-1)
        N = tau.size
        if N < 2 or np.any(np.diff(tau) <= 0):
            raise InputError("the answer's knots tau must be strictly increasing, at least two")
        n, m = system.num_states, system.num_inputs
        x = check_finite("x", x)
        u = check_finite("u", np.asarray(u, float).reshape(N, m) if np.size(u) == N * m else np.asarray(u, float))
        v = check_finite("v", v).reshape(-1)
        if x.shape != (N, n) or u.shape != (N, m) or v.shape != (N,):
            raise DimensionError(
                f"the answer has x {x.shape}, u {u.shape}, v {v.shape} on {N} knots; "
                f"{system.name} needs ({N}, {n}), ({N}, {m}), ({N},)"
            )
        if np.any(v <= 0):
            raise InputError(f"the answer's rate v must be > 0 on every knot (min {v.min():g})")
        if not isinstance(subdivisions, (int, np.integer)) or subdivisions < 2 or subdivisions % 2:
            raise InputError(f"subdivisions must be an even integer >= 2 (Simpson's rule), got {subdivisions!r}")
        if input_interpolation not in ("linear", "quadratic"):
            raise InputError(f"input_interpolation must be 'linear' or 'quadratic', got {input_interpolation!r}")
        if input_interpolation == "quadratic" and (N < 3 or N % 2 == 0):
            raise DimensionError(f"a quadratic input needs an odd number >= 3 of points (ends, midpoints), got {N}")
        self.input_interpolation = input_interpolation
        self.interpolation = interpolation_of(input_interpolation)
        self.system = system
        self.tau, self.x, self.u, self.v = tau, x, u, v
        self.h = np.diff(tau)
        self.subdivisions = int(subdivisions)
        if input_interpolation == "quadratic":
            self._build_quadratic_rate()
            # W at the points: the exact integral of the quadratic v (Simpson's rule at each interval's end)
            self.t_knots = self._t_quadratic(
                np.arange(N - 1) - np.arange(N - 1) % 2, np.r_[0.0, 0.5][np.arange(N - 1) % 2]
            )
            self.t_knots = np.concatenate([self.t_knots, [self._t_end]])
        else:
            # W at the knots: the exact integral of the piecewise-linear v
            self.t_knots = np.concatenate([[0.0], np.cumsum(0.5 * self.h * (v[:-1] + v[1:]))])
        # slopes dx/dtau at the knots, for the Hermite nominal state
        self.slopes = np.array([v[k] * np.asarray(system.f(x[k], u[k], self.t_knots[k]), float) for k in range(N)])
        # increments per interval (the last row repeated, for the right end) and Python lists for scalar look-ups
        self.du = np.vstack([np.diff(u, axis=0), np.zeros((1, m))])
        self.dv = np.concatenate([np.diff(v), [0.0]])
        self._tau_list, self._h_list = tau.tolist(), self.h.tolist()
        self._t_list, self._v_list, self._dv_list = self.t_knots.tolist(), v.tolist(), self.dv.tolist()
        steps = np.linspace(0.0, 1.0, self.subdivisions + 1)[:-1]
        self.fine_tau = np.concatenate([(tau[:-1, None] + self.h[:, None] * steps[None, :]).ravel(), tau[-1:]])

    def _build_quadratic_rate(self):
        """Per Hermite-Simpson interval ``j`` (points ``2j, 2j+1, 2j+2``, length ``H_j``): ``v = a + b sigma + c sigma^2``
        in ``sigma = (s - tau_{2j}) / H_j``, and ``t`` at its start; refuses a ``v`` that is not positive inside."""
        v, tau = self.v, self.tau
        starts = np.arange(0, self.tau.size - 1, 2)
        v0, vm, v1 = v[starts], v[starts + 1], v[starts + 2]
        a, b, c = v0, -3 * v0 + 4 * vm - v1, 2 * v0 - 4 * vm + 2 * v1
        H = tau[starts + 2] - tau[starts]
        # The smallest v inside an interval: at the vertex when it lies within (0, 1) and c > 0.
        with np.errstate(divide="ignore", invalid="ignore"):
            vertex = np.where(c > 0, -b / (2 * c), -1.0)
        inside = (vertex > 0) & (vertex < 1)
        low = np.minimum(np.minimum(v0, v1), np.where(inside, a + b * vertex + c * vertex**2, np.inf))
        if np.any(low <= 0):
            j = int(np.argmax(low <= 0))
            raise InputError(
                f"the answer's rate v, read as the quadratic through its interval's three points, falls to "
                f"{low[j]:.3g} <= 0 inside [{tau[2 * j]:g}, {tau[2 * j + 2]:g}] s"
            )
        self._quad = (a, b, c, H)
        increments = H * (a + b / 2 + c / 3)  # Simpson's rule on each interval
        self._t_starts = np.concatenate([[0.0], np.cumsum(increments)])
        self._t_end = float(self._t_starts[-1])
        self._quad_lists = list(zip(a.tolist(), b.tolist(), c.tolist(), H.tolist()))
        self._t_start_list = self._t_starts.tolist()

    def _t_quadratic(self, start, sigma):
        """``t`` at fraction ``sigma`` of the interval whose first point is ``start`` (arrays)."""
        a, b, c, H = (q[start // 2] for q in self._quad)
        return self._t_starts[start // 2] + H * sigma * (a + sigma * (b / 2 + sigma * c / 3))

    def _interval(self, s):
        """``(first point, sigma)`` of the Hermite-Simpson interval containing ``s`` (scalar or arrays)."""
        k, _ = self._locate(s)
        start = k - (k % 2)
        sigma = (np.asarray(s, float) - self.tau[start]) / (self.tau[start + 2] - self.tau[start])
        return start, sigma

    # -- sizes ---------------------------------------------------------------
    @property
    def num_knots(self) -> int:
        return int(self.tau.size)

    @property
    def duration(self) -> float:
        """Reference-time horizon ``T`` [s]."""
        return float(self.tau[-1] - self.tau[0])

    @property
    def system_duration(self) -> float:
        """System-time horizon ``W(T)`` [s]."""
        return float(self.t_knots[-1])

    def fine_index(self, k: int) -> int:
        """Index of knot ``k`` on the fine grid."""
        return int(k) * self.subdivisions

    # -- evaluation ----------------------------------------------------------
    def _locate(self, s):
        """``(k, theta)``: the knot interval of ``s`` and the fraction of it (scalar fast path, or arrays)."""
        if np.ndim(s) == 0:
            s = float(s)
            k = min(max(bisect.bisect_right(self._tau_list, s) - 1, 0), self.num_knots - 2)
            return k, (s - self._tau_list[k]) / self._h_list[k]
        k = np.clip(np.searchsorted(self.tau, s, side="right") - 1, 0, self.num_knots - 2)
        return k, (np.asarray(s, float) - self.tau[k]) / self.h[k]

    def u_at(self, s):
        """``u(s)`` (m,) for a scalar ``s``, or (K, m) for (K,) reference times.

        Quadratic inputs: on interval ``j`` with ``sigma = (s - tau_{2j}) / H_j`` the Lagrange basis on the nodes
        ``0, 1/2, 1``: ``u = 2 (sigma - 1/2)(sigma - 1) u_{2j} - 4 sigma (sigma - 1) u_{2j+1} + 2 sigma (sigma - 1/2) u_{2j+2}``.
        """
        if self.input_interpolation == "quadratic":
            start, sigma = self._interval(s)
            if np.ndim(sigma):
                sigma = sigma[:, None]
            return (
                2 * (sigma - 0.5) * (sigma - 1) * self.u[start]
                - 4 * sigma * (sigma - 1) * self.u[start + 1]
                + 2 * sigma * (sigma - 0.5) * self.u[start + 2]
            )
        k, th = self._locate(s)
        if np.ndim(th):
            th = th[:, None]
        return self.u[k] + th * self.du[k]

    def v_at(self, s):
        """``v(s)``, scalar or (K,)."""
        if self.input_interpolation == "quadratic":
            start, sigma = self._interval(s)
            a, b, c, _ = (q[start // 2] for q in self._quad)
            value = a + sigma * (b + sigma * c)
            return float(value) if np.ndim(value) == 0 else value
        k, th = self._locate(s)
        return self.v[k] + th * self.dv[k]

    def t_at(self, s):
        """``t = W(s) = int_0^s v`` [s], scalar or (K,)."""
        if self.input_interpolation == "quadratic":
            value = self._t_quadratic(*self._interval(s))
            return float(value) if np.ndim(value) == 0 else value
        k, th = self._locate(s)
        return self.t_knots[k] + self.h[k] * th * (self.v[k] + 0.5 * self.dv[k] * th)

    def _tau_of_t_quadratic(self, t):
        """Newton on the interval's cubic ``t(sigma)`` (increasing: ``dt/dsigma = H v > 0``), safeguarded
        by bisection; converged to roundoff in a few steps from the chord's guess."""
        t = np.asarray(t, float)
        j = np.clip(np.searchsorted(self._t_starts, t, side="right") - 1, 0, self._t_starts.size - 2)
        a, b, c, H = (q[j] for q in self._quad)
        t0, t1 = self._t_starts[j], self._t_starts[j + 1]
        target = t - t0
        lo, hi = np.zeros_like(target), np.ones_like(target)
        sigma = np.clip(target / np.where(t1 > t0, t1 - t0, 1.0), 0.0, 1.0)
        for _ in range(60):
            value = H * sigma * (a + sigma * (b / 2 + sigma * c / 3)) - target
            lo = np.where(value < 0, sigma, lo)
            hi = np.where(value > 0, sigma, hi)
            slope = H * (a + sigma * (b + sigma * c))
            step = sigma - value / slope
            sigma_next = np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi))
            if np.all(np.abs(sigma_next - sigma) <= 1e-15):
                sigma = sigma_next
                break
            sigma = sigma_next
        return self.tau[2 * j] + sigma * (self.tau[2 * j + 2] - self.tau[2 * j])

    def _tau_of_t_quadratic_scalar(self, t: float) -> float:
        """:meth:`_tau_of_t_quadratic` for one ``t``, in Python floats (the simulator asks once per step)."""
        j = min(max(bisect.bisect_right(self._t_start_list, t) - 1, 0), len(self._t_start_list) - 2)
        a, b, c, H = self._quad_lists[j]
        t0, t1 = self._t_start_list[j], self._t_start_list[j + 1]
        target = t - t0
        lo, hi = 0.0, 1.0
        sigma = min(max(target / (t1 - t0), 0.0), 1.0) if t1 > t0 else 0.0
        for _ in range(60):
            value = H * sigma * (a + sigma * (b / 2 + sigma * c / 3)) - target
            if value < 0:
                lo = sigma
            elif value > 0:
                hi = sigma
            else:
                break
            step = sigma - value / (H * (a + sigma * (b + sigma * c)))
            following = step if lo < step < hi else 0.5 * (lo + hi)
            if abs(following - sigma) <= 1e-15:
                sigma = following
                break
            sigma = following
        start = 2 * j
        return self._tau_list[start] + sigma * (self._tau_list[start + 2] - self._tau_list[start])

    def tau_of_t(self, t):
        """The reference time of system time ``t``, the inverse of :meth:`t_at` (scalar or (K,))."""
        if self.input_interpolation == "quadratic":
            if np.ndim(t) == 0:
                return self._tau_of_t_quadratic_scalar(float(t))
            return self._tau_of_t_quadratic(t)
        if np.ndim(t) == 0:
            t = float(t)
            k = min(max(bisect.bisect_right(self._t_list, t) - 1, 0), self.num_knots - 2)
            h, vk = self._h_list[k], self._v_list[k]
            a = 0.5 * h * self._dv_list[k]
            b = h * vk
            c = t - self._t_list[k]
            # a th^2 + b th = c with b > 0: the root continuous in a (no cancellation as a -> 0)
            return self._tau_list[k] + h * 2.0 * c / (b + math.sqrt(max(b * b + 4.0 * a * c, 0.0)))
        k = np.clip(np.searchsorted(self.t_knots, t, side="right") - 1, 0, self.num_knots - 2)
        h = self.h[k]
        a = 0.5 * h * self.dv[k]
        b = h * self.v[k]
        c = np.asarray(t, float) - self.t_knots[k]
        th = 2.0 * c / (b + np.sqrt(np.maximum(b * b + 4.0 * a * c, 0.0)))
        return self.tau[k] + h * th

    def x_nominal(self, s):
        """The nominal state (n,) at a scalar ``s`` (or (K, n) at (K,) times): cubic Hermite on the knots."""
        k, th = self._locate(s)
        if np.ndim(th):
            th = th[:, None]
        h = self.h[k] if np.ndim(k) == 0 else self.h[k][:, None]
        h00 = 2 * th**3 - 3 * th**2 + 1
        h10 = th**3 - 2 * th**2 + th
        h01 = -2 * th**3 + 3 * th**2
        h11 = th**3 - th**2
        return h00 * self.x[k] + h10 * h * self.slopes[k] + h01 * self.x[k + 1] + h11 * h * self.slopes[k + 1]

    @property
    def fine_t(self) -> np.ndarray:
        """System time ``W`` on the fine grid."""
        return self.t_at(self.fine_tau)
