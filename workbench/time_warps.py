"""Time-warp parametrizations ``v = w' = phi_v(theta)`` on the knots of reference time (paper section 2.2).

Every parametrization is linear in its parameters ``theta`` (nθ,), so on knots
``tau`` (N,) it is described by two matrices:

* ``B`` (N, nθ): ``v(tau_k) = B[k] @ theta``;
* ``D`` (N-1, nθ): ``w(tau_{k+1}) - w(tau_k) = D[k] @ theta``, the exact integral of
  ``v`` over the interval (for the nonparametric warp ``v`` is read as piecewise
  linear between knots, so ``D`` is the trapezoid rule).

with ``w(0) = 0``.  The transcription keeps ``v`` as ``B theta`` inside the
bilinear collocation defects and requires ``B theta >= v_min > 0`` at every knot,
so that ``w`` is strictly increasing there.

======================  ==================================  ============================
warp                    ``w(tau)``                           paper
======================  ==================================  ============================
Nonparametric           ``int_0^tau v``, ``v`` free           eqs. (3)-(5)
LinearWarp              ``xi tau``                           eq. (9)
PolynomialWarp          ``sum_{i=1}^{N_v} xi_i tau^i``        eq. (26), constraint on v_1
BSplineWarp             ``v = sum_i xi_i tri((K-1)/T tau - (i-1))``  Example 2.4, eq. (33)
======================  ==================================  ============================

>>> import numpy as np
>>> tau = np.linspace(0.0, 2.0, 5)
>>> B, D = LinearWarp().matrices(tau)
>>> (B @ [3.0]).tolist(), (np.cumsum(D @ [3.0])).tolist()
([3.0, 3.0, 3.0, 3.0, 3.0], [1.5, 3.0, 4.5, 6.0])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import InputError

__all__ = [
    "TimeWarp",
    "NonparametricWarp",
    "LinearWarp",
    "PolynomialWarp",
    "BSplineWarp",
    "tri",
    "warp_from_parameters",
]


def tri(s: np.ndarray) -> np.ndarray:
    """The triangular basis function (33): ``1 - |s|`` on ``|s| <= 1``, else 0."""
    s = np.asarray(s, dtype=float)
    return np.maximum(0.0, 1.0 - np.abs(s))


def _check_knots(tau: np.ndarray) -> np.ndarray:
    tau = np.asarray(tau, dtype=float)
    if tau.ndim != 1 or tau.size < 2 or tau[0] != 0.0 or np.any(np.diff(tau) <= 0):
        raise InputError("knots tau must be 1-D, start at 0 and be strictly increasing")
    return tau


class TimeWarp:
    """Interface: ``num_parameters(N)``, ``matrices(tau) -> (B, D)``, ``identity(tau) -> theta``."""

    name = "time warp"

    def num_parameters(self, num_knots: int) -> int:
        raise NotImplementedError

    def matrices(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def identity(self, tau: np.ndarray) -> np.ndarray:
        """Parameters of ``w(tau) = tau`` (v = 1)."""
        raise NotImplementedError

    def evaluate(self, theta: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(v, w)`` on the knots, shapes (N,), (N,)."""
        B, D = self.matrices(tau)
        theta = np.asarray(theta, dtype=float)
        return B @ theta, np.concatenate([[0.0], np.cumsum(D @ theta)])

    def fit(self, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Least-squares parameters whose ``v`` on the knots is closest to ``v`` (for initial guesses)."""
        B, _ = self.matrices(tau)
        return np.linalg.lstsq(B, np.asarray(v, dtype=float), rcond=None)[0]


@dataclass(frozen=True)
class NonparametricWarp(TimeWarp):
    """``v`` free at every knot, piecewise linear between them (paper eqs. 3-5): ``theta = v``, ``B = I``."""

    name = "nonparametric"

    def num_parameters(self, num_knots: int) -> int:
        return int(num_knots)

    def matrices(self, tau):
        tau = _check_knots(tau)
        N = tau.size
        h = np.diff(tau)
        D = np.zeros((N - 1, N))
        D[np.arange(N - 1), np.arange(N - 1)] = h / 2
        D[np.arange(N - 1), np.arange(1, N)] = h / 2
        return np.eye(N), D

    def identity(self, tau):
        return np.ones(np.asarray(tau).size)

    def fit(self, v, tau):
        return np.asarray(v, dtype=float).copy()


@dataclass(frozen=True)
class LinearWarp(TimeWarp):
    """``w(tau) = xi tau`` (9): one parameter, ``v = xi`` everywhere."""

    name = "linear"

    def num_parameters(self, num_knots: int) -> int:
        return 1

    def matrices(self, tau):
        tau = _check_knots(tau)
        return np.ones((tau.size, 1)), np.diff(tau)[:, None]

    def identity(self, tau):
        return np.ones(1)


@dataclass(frozen=True)
class PolynomialWarp(TimeWarp):
    """``w(tau) = sum_{i=1}^{N_v} xi_i tau^i`` (26), so ``v_1 = w' = sum_i i xi_i tau^(i-1)`` (27).

    Fields:
        degree: ``N_v >= 1``.  ``v_1 > 0`` is enforced at every knot by the
        transcription (``B theta >= v_min``).
    """

    degree: int = 2
    name = "polynomial"

    def __post_init__(self):
        if int(self.degree) < 1:
            raise InputError(f"PolynomialWarp.degree must be >= 1, got {self.degree}")

    def num_parameters(self, num_knots: int) -> int:
        return int(self.degree)

    def matrices(self, tau):
        tau = _check_knots(tau)
        i = np.arange(1, self.degree + 1)
        B = i[None, :] * tau[:, None] ** (i[None, :] - 1)
        W = tau[:, None] ** i[None, :]
        return B, np.diff(W, axis=0)

    def identity(self, tau):
        theta = np.zeros(self.degree)
        theta[0] = 1.0
        return theta

    def check_parameters(self, theta: np.ndarray, tau: np.ndarray, v_min: float) -> None:
        """Raise :class:`InputError` if ``v_1 = w'`` would fall below ``v_min`` at a knot."""
        B, _ = self.matrices(tau)
        v = B @ np.asarray(theta, dtype=float)
        if np.any(v < v_min):
            k = int(np.argmin(v))
            raise InputError(
                f"polynomial time warp: v_1 = w'(tau) = {v[k]:.6g} < v_min = {v_min} at tau = {tau[k]:.6g}; "
                "the warp would not be strictly increasing"
            )


@dataclass(frozen=True)
class BSplineWarp(TimeWarp):
    """Uniform linear b-spline ``v(tau) = sum_{i=1}^K xi_i tri((K-1)/T tau - (i-1))`` (Example 2.4, eq. 33).

    Fields:
        samples: ``K >= 2``, the number of uniformly spaced samples of ``v`` on ``[0, T]``.
    ``w`` is its exact integral (piecewise quadratic), evaluated exactly on the knots.
    """

    samples: int = 8
    name = "b-spline"

    def __post_init__(self):
        if int(self.samples) < 2:
            raise InputError(f"BSplineWarp.samples must be >= 2, got {self.samples}")

    def num_parameters(self, num_knots: int) -> int:
        return int(self.samples)

    def _integral(self, tau: np.ndarray, T: float) -> np.ndarray:
        """``int_0^tau tri((K-1)/T s - (i-1)) ds`` for every knot and basis function, (N, K)."""
        K = self.samples
        scale = (K - 1) / T
        s = scale * tau[:, None] - np.arange(K)[None, :]

        def tri_integral(a):  # int_{-inf}^{a} tri
            a = np.clip(a, -1.0, 1.0)
            return np.where(a <= 0, 0.5 * (1 + a) ** 2, 1.0 - 0.5 * (1 - a) ** 2)

        return (tri_integral(s) - tri_integral(-np.arange(K)[None, :] * np.ones_like(s))) / scale

    def matrices(self, tau):
        tau = _check_knots(tau)
        T = tau[-1]
        K = self.samples
        B = tri((K - 1) / T * tau[:, None] - np.arange(K)[None, :])
        return B, np.diff(self._integral(tau, T), axis=0)

    def identity(self, tau):
        return np.ones(self.samples)


def warp_from_parameters(name: str, **kwargs) -> TimeWarp:
    """Build a warp by name: ``nonparametric``, ``linear``, ``polynomial`` (degree), ``bspline`` (samples)."""
    table = {
        "nonparametric": NonparametricWarp,
        "linear": LinearWarp,
        "polynomial": PolynomialWarp,
        "bspline": BSplineWarp,
        "b-spline": BSplineWarp,
    }
    if name not in table:
        raise InputError(f"unknown time warp {name!r}; choose one of {sorted(table)}")
    return table[name](**kwargs)
