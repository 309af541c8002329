"""Affine output warping (paper section 3.1, eqs. 36-41).

``s(r) = M r + z`` (36) with ``M`` (d, d) invertible and ``z`` (d,), applied to each
of the ``n_points`` d-dimensional points of a point-major output vector
``(x_1, ..., x_n)`` of size ``p = n_points * d``.  With ``n_points = 1`` this is
exactly the paper's warp of ``R^p``; the puppet (section 3.3) warps its ten 2-D
points with one 2x2 ``M`` and one ``z``: six parameters.

Parameter vector ``c = (M row-major, z)``, ``nc = d^2 + d``.

In (37)-(40) the exponent ``p`` is the size of ``M``, here ``d``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import DimensionError, InputError
from workbench.systems.base import check_finite
from workbench.warps.output import BijectivityReport, OutputWarp, check_samples

__all__ = [
    "AffineWarp",
    "conditioning_term",
    "hadamard_ratio",
    "COLLAPSE_RTOL",
]

#: An edge matrix ``E`` counts as collapsed when ``|det E| <= COLLAPSE_RTOL * prod_i ||E[:, i]||``
#: (the Hadamard ratio, 1 for orthogonal edges, 0 for a flat simplex).  1e-10 is six
#: orders above the ~1e-16 relative rounding of a determinant, so round-off never
#: counts as collapse, and it still flags a simplex flattened to an angle of 1e-10 rad.
COLLAPSE_RTOL = 1e-10


def hadamard_ratio(E: np.ndarray) -> np.ndarray:
    """``det(E) / prod_i ||E[..., :, i]||`` for edge matrices ``E`` (..., d, d); 0 where a column is 0.

    Signed, scale-invariant, in [-1, 1] (Hadamard's inequality).
    """
    det = np.linalg.det(E)
    norms = np.prod(np.linalg.norm(E, axis=-2), axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(norms > 0, det / np.where(norms > 0, norms, 1.0), 0.0)


def conditioning_term(M) -> tuple[float, np.ndarray]:
    """The first term of (37) and its gradient (40).

    ``T(M) = tr(M^T M)^d / det(M^T M)`` for ``M`` (d, d), and::

        dT/dM = 2 / det(M^T M) * (d tr(M^T M)^(d-1) M - tr(M^T M)^d M^-T)      (40)
              = 2 T (d M / tr(M^T M) - M^-T)

    (the second form avoids forming ``tr^d`` and ``det`` separately).  ``T`` is
    constant on lines through the origin and ``d^d <= T <= d^d cond_2(M)^(2d)``
    (38, with AM-GM for the lower end).  Raises :class:`InputError` for a singular
    ``M`` (``sigma_min <= COLLAPSE_RTOL sigma_max``), where ``T`` is infinite or
    at least ``1e20``-times its identity value and dominated by rounding.
    """
    M = np.asarray(M, dtype=float)
    d = M.shape[0]
    sigma = np.linalg.svd(M, compute_uv=False)
    if not np.all(np.isfinite(sigma)) or sigma[-1] <= COLLAPSE_RTOL * sigma[0]:
        raise InputError(f"M is singular (singular values {sigma.tolist()}): the conditioning term of (37) is infinite")
    trace = float(np.sum(sigma**2))
    # Computed from the singular values so that it stays accurate when det(M^T M) is tiny.
    T = float(np.exp(d * np.log(trace) - 2.0 * np.sum(np.log(sigma))))
    gradient = 2.0 * T * (d * M / trace - np.linalg.inv(M).T)
    return T, gradient


def _check_coefficient(name: str, value) -> float:
    value = float(value)
    if not np.isfinite(value) or value < 0:
        raise InputError(f"{name} must be finite and >= 0, got {value}")
    return value


def _check_positive_int(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class AffineWarp(OutputWarp):
    """``s(r) = M r + z`` (36) applied point by point, with the regulariser (37).

    Fields:
        dimension: d, the dimension of each point (``M`` is d x d).
        num_points: n_points, the points in one output vector; p = n_points * d.
        alpha: weight of ``tr(M^T M)^d / det(M^T M)`` (37), dimensionless.
        beta: weight of ``(1/d) ||M - I||_F^2`` (37), dimensionless.
        gamma: weight of ``z^T z`` (37), per (output unit)^2.

    Parameters ``c = (M.ravel() row-major, z)``, shape (d^2 + d,).
    """

    dimension: int
    num_points: int = 1
    alpha: float = 0.0
    beta: float = 0.0
    gamma: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "dimension", _check_positive_int("dimension", self.dimension))
        object.__setattr__(self, "num_points", _check_positive_int("num_points", self.num_points))
        for name in ("alpha", "beta", "gamma"):
            object.__setattr__(self, name, _check_coefficient(name, getattr(self, name)))

    # --- sizes and parameters -------------------------------------------
    @property
    def num_parameters(self) -> int:
        return self.dimension * (self.dimension + 1)

    @property
    def output_dimension(self) -> int:
        return self.num_points * self.dimension

    def initial_parameters(self) -> np.ndarray:
        """``(I, 0)``, the identity warp, shape (d^2 + d,)."""
        return self.parameters(np.eye(self.dimension))

    def parameters(self, M, z=None) -> np.ndarray:
        """``c`` from ``M`` (d, d) and ``z`` (d,) (default 0); rejects a non-finite or singular ``M``.

        This is the way to build an initial guess other than the identity.
        """
        d = self.dimension
        M = check_finite("M (affine output warp)", M)
        if M.shape != (d, d):
            raise DimensionError(f"M (affine output warp) has shape {M.shape}, expected ({d}, {d})")
        if abs(float(hadamard_ratio(M))) <= COLLAPSE_RTOL:
            raise InputError(
                f"M (affine output warp) is singular (det = {np.linalg.det(M):.3g}); "
                "an output warp must be invertible (36)"
            )
        z = np.zeros(d) if z is None else check_finite("z (affine output warp)", z)
        if z.shape != (d,):
            raise DimensionError(f"z (affine output warp) has shape {z.shape}, expected ({d},)")
        return np.concatenate([M.ravel(), z])

    def split(self, c) -> tuple[np.ndarray, np.ndarray]:
        """``(M (d, d), z (d,))`` from ``c``."""
        c = self.check_parameters(c)
        d = self.dimension
        return c[: d * d].reshape(d, d), c[d * d :]

    def _points(self, r_bar) -> np.ndarray:
        """``r_bar`` (N, p) as (N, n_points, d)."""
        r_bar = check_samples("r_bar", r_bar, self.output_dimension)
        return r_bar.reshape(r_bar.shape[0], self.num_points, self.dimension)

    # --- the map ----------------------------------------------------------
    def apply(self, c, r_bar) -> np.ndarray:
        """``M r_i + z`` for every point ``r_i`` of every row of ``r_bar`` (N, p); returns (N, p)."""
        M, z = self.split(c)
        points = self._points(r_bar)
        warped = np.einsum("ab,knb->kna", M, points) + z
        return warped.reshape(points.shape[0], self.output_dimension)

    def linear_map(self, r_bar) -> tuple[np.ndarray, np.ndarray]:
        """``(A (N, p, nc), b = 0 (N, p))`` with ``s_c(r_bar_k) = A[k] @ c``.

        Row ``i d + a`` (point i, coordinate a) of ``A[k]`` holds ``r_bar_{k,i}`` in
        the columns of ``M[a, :]`` and 1 in the column of ``z[a]``; all else 0.
        """
        d, n = self.dimension, self.num_points
        points = self._points(r_bar)
        N = points.shape[0]
        A = np.zeros((N, n, d, self.num_parameters))
        for a in range(d):
            A[:, :, a, a * d : (a + 1) * d] = points
            A[:, :, a, d * d + a] = 1.0
        return A.reshape(N, n * d, self.num_parameters), np.zeros((N, n * d))

    # --- costs ------------------------------------------------------------
    def regularizer(self, c) -> tuple[float, np.ndarray]:
        """(37) and its gradient, the regulariser parts of (40)-(41)::

            J = alpha tr(M^T M)^d / det(M^T M) + (beta / d) ||M - I||_F^2 + gamma z^T z
            dJ/dM = alpha dT/dM (see conditioning_term) + (2 beta / d) (M - I)
            dJ/dz = 2 gamma z

        Raises :class:`InputError` if ``alpha > 0`` and ``M`` is singular.
        """
        M, z = self.split(c)
        d = self.dimension
        value = 0.0
        grad_M = np.zeros((d, d))
        if self.alpha > 0:
            T, dT = conditioning_term(M)
            value += self.alpha * T
            grad_M += self.alpha * dT
        D = M - np.eye(d)
        value += self.beta / d * float(np.sum(D * D)) + self.gamma * float(z @ z)
        grad_M += 2.0 * self.beta / d * D
        return value, np.concatenate([grad_M.ravel(), 2.0 * self.gamma * z])

    def tracking_gradient(self, c, r_bar, y, Q, weights) -> np.ndarray:
        """The tracking parts of (40)-(41) in quadrature form, summed over the points::

            dJ/dM = sum_k w_k sum_i g_{k,i} r_bar_{k,i}^T,   dJ/dz = sum_k w_k sum_i g_{k,i}

        with ``g_k = 2 Q (s_c(r_bar_k) - y_k)`` (p,) split into its n_points blocks
        ``g_{k,i}`` (d,).  For n_points = 1 this is (40)-(41) verbatim.
        """
        c, r_bar, y, Q, weights = self.check_tracking_arguments(c, r_bar, y, Q, weights)
        d, n = self.dimension, self.num_points
        g = 2.0 * (self.apply(c, r_bar) - y) @ Q
        g = g.reshape(-1, n, d)
        points = r_bar.reshape(-1, n, d)
        grad_M = np.einsum("k,kia,kib->ab", weights, g, points)
        grad_z = np.einsum("k,kia->a", weights, g)
        return np.concatenate([grad_M.ravel(), grad_z])

    # --- bijectivity --------------------------------------------------------
    def bijectivity(self, c) -> BijectivityReport:
        """``s`` is a homeomorphism iff ``det(M) != 0``; a reflection (det < 0) is one too.

        So ``bijective`` = not collapsed (``|hadamard_ratio(M)| > COLLAPSE_RTOL``);
        ``num_flipped`` = 1 when ``det(M) < 0`` only reports the reflection.
        ``min_volume_ratio`` = ``det(M)``.
        """
        M, _ = self.split(c)
        ratio = float(hadamard_ratio(M))
        collapsed = abs(ratio) <= COLLAPSE_RTOL
        det = float(np.linalg.det(M))
        return BijectivityReport(
            bijective=not collapsed,
            min_volume_ratio=det,
            num_flipped=int(det < 0 and not collapsed),
            num_collapsed=int(collapsed),
            num_simplices=1,
        )
