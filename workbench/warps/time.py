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
    "WarpBounds",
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


@dataclass(frozen=True)
class WarpBounds:
    """The rate bounds ``v_min <= v <= v_max`` on the knots as constraints on ``theta``, as solvers ask for them.

    Fields:
        A: (r, nθ) rows, ``lower <= A theta <= upper`` (the knots' rows of ``B``, zero rows dropped);
        lower, upper: (r,) [1] (``upper`` is ``inf`` without ``v_max``);
        box: True when these rows are *equivalent* to simple bounds ``lower_theta <= theta <= upper_theta``
            (see :meth:`TimeWarp.theta_bounds`); a solver may then treat them as bounds on variables;
        inner_box: True when simple bounds on ``theta`` *imply* the rows (each row a convex combination
            of the parameters), so that clipping ``theta`` to them keeps ``v`` within bounds; ``box``
            implies ``inner_box``.
        theta_lower, theta_upper: (nθ,) those simple bounds (``v_min``, ``v_max`` on every parameter)
            when ``inner_box``, else None.
    """

    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    box: bool
    inner_box: bool
    theta_lower: np.ndarray | None
    theta_upper: np.ndarray | None

    def feasible(self, theta: np.ndarray, slack: float = 1e-12) -> bool:
        """``lower - slack <= A theta <= upper + slack``: the rows, with room for the roundoff of ``A theta``.

        A convex combination of parameters on a bound can exceed it by an ulp (``0.3 v + 0.7 v``
        need not be ``v``), so a ``theta`` clipped onto the inner box needs the slack to pass.
        """
        rows = self.A @ np.asarray(theta, dtype=float)
        return bool(np.all(rows >= self.lower - slack) and np.all(rows <= self.upper + slack))

    def clip(self, theta: np.ndarray) -> np.ndarray:
        """``theta`` clipped onto the inner box (a point of the feasible set); only when ``inner_box``."""
        if not self.inner_box:
            raise InputError("these bounds have no inner box on theta (general rows): clipping is not a projection")
        return np.clip(np.asarray(theta, dtype=float), self.theta_lower, self.theta_upper)


class TimeWarp:
    """Interface: ``num_parameters(N)``, ``matrices(tau) -> (B, D)``, ``identity(tau) -> theta``, ``theta_bounds``."""

    name = "time warp"
    #: ``v`` is one constant over the horizon (the linear warp (9)): eq. (7)'s system-time effort needs it
    constant_rate = False

    def check_parameters(self, theta: np.ndarray, tau: np.ndarray, v_min: float) -> None:
        """Refuse parameters this warp cannot take, with its own message (the transcription checks
        ``B theta >= v_min`` for every warp after this; the polynomial warp (26) names the knot)."""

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

    def parameter_metric(self, tau: np.ndarray) -> np.ndarray:
        """(nθ,) diagonal of the inner product in which a gradient in ``theta`` is measured.

        Finite-dimensional parameters (the default): Euclidean, ones.  A warp whose parameters
        are the values of ``v`` on the knots overrides it with the trapezoid weights, so that
        ``grad / weights`` is the L2 (function-space) gradient and its norm reads the same on
        every knot count (see :meth:`workbench.optim.costate.CostateSolver.metric`).
        """
        return np.ones(self.num_parameters(np.asarray(tau).size))

    def theta_bounds(self, tau: np.ndarray, v_min: float, v_max: float | None = None) -> WarpBounds:
        """``v_min <= B theta <= v_max`` on the knots ``tau``, and whether it is a box on ``theta``.

        Read from ``B`` alone, for every parametrisation alike.  If every row of ``B`` is
        nonnegative and sums to one, ``v`` at each knot is a convex combination of the
        parameters, so ``v_min <= theta_i <= v_max`` for all ``i`` implies the rows
        (``inner_box``).  If moreover each parameter has a knot whose row is its unit vector
        (``v(tau_k) = theta_i``), the rows imply the box too, and the two are equivalent
        (``box``): the nonparametric warp (``B = I``), the linear warp (one parameter, ``B`` a
        column of ones) and a b-spline (33) whose nodes ``(i-1) T/(K-1)`` are all knots.  A
        polynomial warp (26) is neither: its rows are general linear constraints.

        >>> import numpy as np
        >>> tau = np.linspace(0.0, 1.0, 5)
        >>> [(w.name, w.theta_bounds(tau, 0.1).box, w.theta_bounds(tau, 0.1).inner_box)
        ...  for w in (NonparametricWarp(), LinearWarp(), BSplineWarp(3), BSplineWarp(4), PolynomialWarp(2))]
        [('nonparametric', True, True), ('linear', True, True), ('b-spline', True, True), ('b-spline', False, True), ('polynomial', False, False)]
        """
        B, _ = self.matrices(tau)
        B = np.asarray(B, dtype=float)
        rows = np.flatnonzero(np.any(B != 0.0, axis=1))
        A = B[rows]
        upper_value = np.inf if v_max is None else float(v_max)
        lower = np.full(rows.size, float(v_min))
        upper = np.full(rows.size, upper_value)
        tol = 1e-12
        inner = bool(np.all(A >= -tol) and np.allclose(A.sum(axis=1), 1.0, rtol=0.0, atol=1e-12))
        unit = (np.abs(A - 1.0) <= tol) & (np.abs(A).sum(axis=1, keepdims=True) <= 1.0 + tol)
        box = inner and bool(np.all(unit.any(axis=0)))
        n_theta = B.shape[1]
        return WarpBounds(
            A=A,
            lower=lower,
            upper=upper,
            box=box,
            inner_box=inner,
            theta_lower=np.full(n_theta, float(v_min)) if inner else None,
            theta_upper=np.full(n_theta, upper_value) if inner else None,
        )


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

    def parameter_metric(self, tau):
        """The trapezoid weights on the knots: ``theta = v`` is a function sampled there (its L2 inner product)."""
        h = np.diff(_check_knots(tau))
        weights = np.zeros(h.size + 1)
        weights[:-1] += h / 2
        weights[1:] += h / 2
        return weights


@dataclass(frozen=True)
class LinearWarp(TimeWarp):
    """``w(tau) = xi tau`` (9): one parameter, ``v = xi`` everywhere."""

    name = "linear"
    constant_rate = True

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

    @property
    def polynomial_degree(self) -> int:
        """``N_v`` of (26): ``theta`` are the monomial coefficients ``xi_i`` of ``w``, ``i = 1..N_v``.

        What :func:`~workbench.optim.costate.polynomial_gradient_via_nu` (Theorem 2.2, whose
        ``nu`` costates (29) exist only for this parametrisation) asks a warp for.
        """
        return int(self.degree)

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
