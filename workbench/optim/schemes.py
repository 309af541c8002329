"""The collocation schemes: one object for the transcription's defects, its quadrature, every forward pass and its adjoint.

In reference time the dynamics (3) are ``dx/dtau = v g``, ``g = f(x, u, t)``.  The decision
variables live on *points* ``tau`` (N,); a scheme says which linear combinations of the states
and of the rates ``vg_i = v_i g_i`` at those points vanish, each row ``r`` of its defects being

    d_r = sum_i alpha_{r i} x_i + sum_i beta_{r i} v_i g_i = 0        (per state component),

given by :meth:`~TrapezoidScheme.defect_terms` as two triplet lists ``(row, point, coefficient)``,
which the transcription, the Gauss-Newton SQP and the rollouts all read (so they never ask which
scheme they have); :meth:`~TrapezoidScheme.quadrature` gives the weights ``w`` (N,) with
``int_0^T c dtau ~ sum_i w_i c_i`` of the same order, and :meth:`~TrapezoidScheme.stages` the causal
order in which the rows fix the points (a forward pass solves one stage at a time by
:meth:`~TrapezoidScheme.solve_stage`).

* :class:`TrapezoidScheme` (points = knots, ``h_k = tau_{k+1} - tau_k``; second order)::

      d_k = x_{k+1} - x_k - h_k/2 (v_k g_k + v_{k+1} g_{k+1}),

  :meth:`TrapezoidScheme.weights` gives ``(a, b) = (h/2, h/2)``, the form the costate solver's
  discrete adjoint (27) is written in; the quadrature is the trapezoid rule.
* :class:`HermiteSimpsonScheme` (Drake's ``DirectCollocation`` in its separated form; points
  alternate interval ends and midpoints, ``tau_{2j+1} = (tau_{2j} + tau_{2j+2}) / 2``,
  ``H_j = tau_{2j+2} - tau_{2j}``; fourth order in the states): the state on interval ``j`` is the
  cubic Hermite interpolant of its end states and rates, whose value at the midpoint is the first
  row, and whose Simpson-rule integral of the rate, collocated at the midpoint, the second::

      x_{2j+1} - (x_{2j} + x_{2j+2}) / 2 - H_j/8 (vg_{2j} - vg_{2j+2}) = 0,
      x_{2j+2} - x_{2j} - H_j/6 (vg_{2j} + 4 vg_{2j+1} + vg_{2j+2}) = 0;

  the quadrature is Simpson's rule ``(H/6, 4H/6, H/6)``, exact for cubics.  A stage is one
  interval: the midpoint and the end together, ``2 (n + n_F)`` unknowns.

Every stage is Newton's method with the scheme's one pair of tolerances: it stops when
``|r|_inf <= newton_rtol (1 + |x|_inf)`` and, after ``max_newton`` iterations, accepts a residual
stalled below ``stall_rtol (1 + |x|_inf)`` (the roundoff floor of the marionette's stiff strings:
2.1e-13 measured on the puppet, 1.0e-10 on a CMU clip), else fails.

>>> import numpy as np
>>> scheme = TrapezoidScheme()
>>> a, b = scheme.weights(np.array([0.0, 0.5, 1.5]))
>>> a.tolist(), b.tolist()
([0.25, 0.5], [0.25, 0.5])
>>> # x' = -x over one step of 0.1 from x = 1: x1 = (1 - 0.05) / (1 + 0.05)
>>> z, error = scheme.solve_stage(lambda z: (z - 1.0 + 0.05 + 0.05 * z, np.eye(1) * 1.05), np.ones(1))
>>> round(float(z[0]), 12) == round(0.95 / 1.05, 12) and error <= 1e-12
True
>>> HERMITE_SIMPSON.quadrature(np.array([0.0, 0.5, 1.0])).tolist()  # Simpson: 1/6, 4/6, 1/6
[0.16666666666666666, 0.6666666666666666, 0.16666666666666666]
>>> HERMITE_SIMPSON.points(np.array([0.0, 1.0, 3.0])).tolist()  # the midpoints inserted
[0.0, 0.5, 1.0, 2.0, 3.0]
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from workbench.errors import DimensionError, InputError, SolverError

__all__ = [
    "TrapezoidScheme",
    "HermiteSimpsonScheme",
    "CollocationScheme",
    "DefectTerms",
    "StageNotConverged",
    "TRAPEZOID",
    "HERMITE_SIMPSON",
    "SCHEMES",
    "scheme_named",
    "graded_knots",
    "interval_ends",
]


class StageNotConverged(SolverError):
    """Newton on a stage did not reach the scheme's tolerances.

    ``error`` is the residual ``|r|_inf`` it ended at; ``reason`` one of ``"non-finite"`` (a
    diverged step: the residual is NaN or inf), ``"singular"`` (the stage Jacobian is singular)
    or ``"not converged"`` (above ``stall_rtol`` after ``max_newton`` iterations), so that a
    caller can say what happened with its own context (the knot, the system).
    """

    def __init__(self, message: str, error: float, reason: str = "not converged"):
        super().__init__(message)
        self.error = error
        self.reason = reason


class DefectTerms(NamedTuple):
    """A scheme's defect rows on given points, as triplets (see the module docstring).

    ``x_rows, x_points, x_coefficients`` (each (E_x,)): ``alpha_{r i}``; ``g_rows, g_points,
    g_coefficients`` (each (E_g,)): ``beta_{r i}``; ``num_rows``: the number of rows ``r`` (each
    stands for ``n`` scalar defects, one per state component).
    """

    x_rows: np.ndarray
    x_points: np.ndarray
    x_coefficients: np.ndarray
    g_rows: np.ndarray
    g_points: np.ndarray
    g_coefficients: np.ndarray
    num_rows: int

    def apply(self, x: np.ndarray, vg: np.ndarray) -> np.ndarray:
        """``d`` (num_rows, n) of states ``x`` (N, n) and rates ``vg`` (N, n): ``sum alpha x + sum beta vg`` per row."""
        d = np.zeros((self.num_rows, x.shape[1]))
        np.add.at(d, self.x_rows, self.x_coefficients[:, None] * x[self.x_points])
        np.add.at(d, self.g_rows, self.g_coefficients[:, None] * vg[self.g_points])
        return d

    def matrices(self, num_points: int):
        """``(S_x, S_g)`` dense (num_rows, num_points): ``d = S_x x + S_g (v g)`` for (num_points, n) ``x``, ``vg``."""
        S_x = np.zeros((self.num_rows, num_points))
        S_g = np.zeros((self.num_rows, num_points))
        np.add.at(S_x, (self.x_rows, self.x_points), self.x_coefficients)
        np.add.at(S_g, (self.g_rows, self.g_points), self.g_coefficients)
        return S_x, S_g


def _as_points(tau) -> np.ndarray:
    tau = np.asarray(tau, dtype=float).reshape(-1)
    if tau.size < 2 or not np.all(np.isfinite(tau)) or np.any(np.diff(tau) <= 0):
        raise InputError(f"collocation points must be >= 2 finite, strictly increasing values; got {tau.size} points")
    return tau


@dataclass(frozen=True)
class _NewtonStages:
    """The stage solver's tolerances (shared by every scheme).

    Fields:
        newton_rtol: a stage is solved when ``|r|_inf <= newton_rtol (1 + |x|_inf)``;
        stall_rtol: after ``max_newton`` iterations a residual below ``stall_rtol (1 + |x|_inf)`` is
            accepted as the roundoff floor;
        max_newton: Newton iterations per stage.
    """

    newton_rtol: float = 1e-12
    stall_rtol: float = 1e-9
    max_newton: int = 30

    name = "scheme"
    #: global order of the states' error in the step
    order = 0

    def defects(self, tau: np.ndarray, x: np.ndarray, vg: np.ndarray) -> np.ndarray:
        """``d`` (num_rows, n) of states ``x`` (N, n) and rates ``vg = v g`` (N, n) on the points ``tau``."""
        return self.defect_terms(tau).apply(x, vg)

    def defect_terms(self, tau: np.ndarray) -> DefectTerms:  # pragma: no cover - every scheme defines it
        raise NotImplementedError

    def solve_stage(
        self,
        residual: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
        z: np.ndarray,
        scale: Callable[[np.ndarray], float] | None = None,
    ) -> tuple[np.ndarray, float]:
        """Newton on ``residual(z) -> (r, dr/dz)`` from ``z``; ``(z, |r|_inf)`` or :class:`StageNotConverged`.

        ``scale(z)`` is the ``|x|_inf`` of the tolerances (default ``|z|_inf``).  A non-finite
        residual or a singular Jacobian fails at once.
        """
        size = (lambda v: float(np.max(np.abs(v), initial=0.0))) if scale is None else scale
        error = np.inf
        for _ in range(self.max_newton):
            r, jacobian = residual(z)
            error = float(np.max(np.abs(r), initial=0.0))
            if not np.isfinite(error):
                raise StageNotConverged("non-finite residual (a diverged step)", error, "non-finite")
            if error <= self.newton_rtol * (1.0 + size(z)):
                return z, error
            try:
                z = z - np.linalg.solve(jacobian, r)
            except np.linalg.LinAlgError:
                raise StageNotConverged("singular stage Jacobian", error, "singular") from None
        r, _ = residual(z)
        error = float(np.max(np.abs(r), initial=0.0))
        if np.isfinite(error) and error <= self.stall_rtol * (1.0 + size(z)):
            return z, error
        reason = "not converged" if np.isfinite(error) else "non-finite"
        raise StageNotConverged(f"Newton did not converge (residual {error:.3g})", error, reason)


@dataclass(frozen=True)
class TrapezoidScheme(_NewtonStages):
    """The trapezoid rule (see the module docstring) and its stage solver's tolerances."""

    name = "trapezoid"
    order = 2
    #: the input between points this scheme integrates (the referee applies it): piecewise linear
    input_interpolation = "linear"

    def points(self, knots) -> np.ndarray:
        """The decision points of a mesh of ``knots`` (K,): the knots themselves."""
        return _as_points(knots)

    def check_points(self, tau) -> np.ndarray:
        """``tau`` as (N,) floats, or an :class:`InputError`: any >= 2 strictly increasing points will do."""
        return _as_points(tau)

    def weights(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(a, b)``, each (N-1,): ``d_k = x_{k+1} - x_k - a_k v_k g_k - b_k v_{k+1} g_{k+1}``."""
        h = np.diff(np.asarray(tau, dtype=float))
        return 0.5 * h, 0.5 * h

    def defect_terms(self, tau: np.ndarray) -> DefectTerms:
        """Row ``k`` (N-1 rows): ``x_{k+1} - x_k - h_k/2 vg_k - h_k/2 vg_{k+1}``."""
        a, b = self.weights(tau)
        K = np.arange(a.size)
        return DefectTerms(
            x_rows=np.concatenate([K, K]),
            x_points=np.concatenate([K + 1, K]),
            x_coefficients=np.concatenate([np.ones(K.size), -np.ones(K.size)]),
            g_rows=np.concatenate([K, K]),
            g_points=np.concatenate([K, K + 1]),
            g_coefficients=np.concatenate([-a, -b]),
            num_rows=int(K.size),
        )

    def quadrature(self, tau: np.ndarray) -> np.ndarray:
        """(N,) trapezoid weights: ``int c dtau ~ sum_i w_i c_i``."""
        h = np.diff(np.asarray(tau, dtype=float))
        weights = np.zeros(h.size + 1)
        weights[:-1] += h / 2
        weights[1:] += h / 2
        return weights

    def stages(self, num_points: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """``[(rows, unknown points)]`` in causal order: row ``k`` fixes point ``k+1``."""
        return [(np.array([k]), np.array([k + 1])) for k in range(num_points - 1)]


@dataclass(frozen=True)
class HermiteSimpsonScheme(_NewtonStages):
    """Separated Hermite-Simpson collocation (see the module docstring); points: ends and midpoints."""

    name = "hermite_simpson"
    order = 4
    #: the input between points: quadratic on each interval through its end and midpoint values
    input_interpolation = "quadratic"

    def points(self, knots) -> np.ndarray:
        """The decision points of a mesh of ``knots`` (K,): the knots and their midpoints, (2K - 1,)."""
        knots = _as_points(knots)
        tau = np.empty(2 * knots.size - 1)
        tau[0::2] = knots
        tau[1::2] = 0.5 * (knots[:-1] + knots[1:])
        return tau

    def check_points(self, tau) -> np.ndarray:
        """``tau`` (N,): an odd number >= 3 of points whose odd entries are their neighbours' midpoints."""
        tau = _as_points(tau)
        if tau.size < 3 or tau.size % 2 == 0:
            raise DimensionError(
                f"Hermite-Simpson needs an odd number >= 3 of points (interval ends and midpoints), got {tau.size}"
            )
        middle = 0.5 * (tau[0:-1:2] + tau[2::2])
        error = np.abs(tau[1::2] - middle)
        if np.any(error > 1e-12 * (1.0 + np.abs(middle))):
            j = int(np.argmax(error))
            raise InputError(
                f"Hermite-Simpson point {2 * j + 1} (tau = {tau[2 * j + 1]:.9g}) is not the midpoint "
                f"{middle[j]:.9g} of its interval: build the points with HermiteSimpsonScheme.points(knots)"
            )
        return tau

    def defect_terms(self, tau: np.ndarray) -> DefectTerms:
        """Rows ``2j`` (Hermite midpoint) and ``2j+1`` (Simpson) of interval ``j`` (see the module docstring)."""
        tau = np.asarray(tau, dtype=float)
        J = np.arange((tau.size - 1) // 2)
        H = tau[2 * J + 2] - tau[2 * J]
        start, middle, end = 2 * J, 2 * J + 1, 2 * J + 2
        row_h, row_s = 2 * J, 2 * J + 1
        ones = np.ones(J.size)
        return DefectTerms(
            x_rows=np.concatenate([row_h, row_h, row_h, row_s, row_s]),
            x_points=np.concatenate([middle, start, end, end, start]),
            x_coefficients=np.concatenate([ones, -0.5 * ones, -0.5 * ones, ones, -ones]),
            g_rows=np.concatenate([row_h, row_h, row_s, row_s, row_s]),
            g_points=np.concatenate([start, end, start, middle, end]),
            g_coefficients=np.concatenate([-H / 8, H / 8, -H / 6, -4 * H / 6, -H / 6]),
            num_rows=int(2 * J.size),
        )

    def quadrature(self, tau: np.ndarray) -> np.ndarray:
        """(N,) Simpson weights ``(H/6, 4H/6, H/6)`` per interval: ``int c dtau ~ sum_i w_i c_i``."""
        tau = np.asarray(tau, dtype=float)
        H = tau[2::2] - tau[0:-1:2]
        weights = np.zeros(tau.size)
        weights[0:-1:2] += H / 6
        weights[2::2] += H / 6
        weights[1::2] += 4 * H / 6
        return weights

    def stages(self, num_points: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """``[(rows, unknown points)]``: interval ``j``'s two rows fix its midpoint and end together."""
        return [(np.array([2 * j, 2 * j + 1]), np.array([2 * j + 1, 2 * j + 2])) for j in range((num_points - 1) // 2)]


#: a collocation scheme (what the solvers ask of one: points, check_points, defect_terms, quadrature, stages,
#: solve_stage, defects, name, order)
CollocationScheme = TrapezoidScheme | HermiteSimpsonScheme

#: the default scheme
TRAPEZOID = TrapezoidScheme()
#: fourth-order separated Hermite-Simpson
HERMITE_SIMPSON = HermiteSimpsonScheme()
#: the schemes by name (a study's ``--scheme``)
SCHEMES: dict[str, CollocationScheme] = {"trapezoid": TRAPEZOID, "hermite_simpson": HERMITE_SIMPSON}


def scheme_named(name: str) -> CollocationScheme:
    """The scheme called ``name`` (a key of :data:`SCHEMES`), or an :class:`InputError` listing them."""
    try:
        return SCHEMES[name]
    except (KeyError, TypeError):
        raise InputError(f"unknown collocation scheme {name!r}; choose from {sorted(SCHEMES)}") from None


def graded_knots(duration: float, segments) -> np.ndarray:
    """Knots on ``[0, duration]`` with a step per segment: ``segments`` = ``[(until [s], step [s]), ...]``.

    Each segment ends at ``until`` (increasing; the last is extended to ``duration``, and segments
    beyond ``duration`` are dropped) and is cut into equal steps no longer than ``step``, so that
    every segment boundary is a knot.

    >>> graded_knots(1.0, [(0.1, 0.05), (1.0, 0.3)]).round(3).tolist()
    [0.0, 0.05, 0.1, 0.4, 0.7, 1.0]
    >>> graded_knots(0.2, [(0.1, 0.05), (0.7, 0.1), (6.0, 0.3)]).round(3).tolist()
    [0.0, 0.05, 0.1, 0.2]
    """
    duration = float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise InputError(f"graded_knots: duration must be finite and > 0, got {duration}")
    pieces = [np.zeros(1)]
    start = 0.0
    for index, (until, step) in enumerate(segments):
        if start >= duration:  # a mesh for a longer span: its later segments lie beyond this one
            break
        until = min(float(until), duration)
        if index == len(segments) - 1:
            until = duration
        if not (np.isfinite(step) and step > 0):
            raise InputError(f"graded_knots: segment {index} has step {step}; steps must be finite and > 0")
        if until <= start:
            raise InputError(f"graded_knots: segment {index} ends at {until} s, not after {start} s")
        count = int(np.ceil((until - start) / step - 1e-9))
        pieces.append(np.linspace(start, until, count + 1)[1:])
        start = until
    return np.concatenate(pieces)


def interval_ends(scheme: CollocationScheme, num_points: int) -> np.ndarray:
    """(J,) the last point of each of the scheme's intervals on ``num_points`` points: the points its stages fix
    last (every point after the first for the trapezoid, every other one for Hermite-Simpson).

    >>> interval_ends(HERMITE_SIMPSON, 7).tolist(), interval_ends(TRAPEZOID, 4).tolist()
    ([2, 4, 6], [1, 2, 3])
    """
    return np.array([int(np.max(points)) for _, points in scheme.stages(num_points)], dtype=int)
