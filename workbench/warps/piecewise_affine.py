"""Piecewise-affine output warping (paper section 3.2, eqs. 47-51).

The input complex ``S`` is a Kuhn triangulation of a box covering the reference
samples (:class:`~workbench.warps.triangulation.KuhnTriangulation`); the output complex
``R`` has the same simplices with free vertex positions ``V^R_i`` (p,).  The warp
is the induced simplicial map (47)::

    s(r_bar) = sum_(j=0..p) beta_j(r_bar) V^R_(i_j(r_bar))

with ``i_j`` the vertices of the input simplex containing ``r_bar`` and ``beta`` its
barycentric coordinates there.  Parameters ``c = (V^R_1, ..., V^R_V)`` flattened
vertex-major, ``nc = V p``; ``c = vertices of S`` is the identity.

Regulariser: the spring energy (48) with the metric ``K`` plus, optionally, the
conditioning term of (37) on each simplex (the paper's suggestion after (50)).

Erratum: the paper's (49) reads ``sum_j alpha_ij K (V_j - V_i)``, which is the
*negative* of the gradient of (48) (the spring force on ``V_i``); the gradient,
checked against finite differences in the tests, is
``sum_j alpha_ij K (V_i - V_j)`` with ``alpha_ij`` of (50).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse

from workbench.errors import DimensionError, InputError
from workbench.systems.base import check_finite
from workbench.warps.affine import COLLAPSE_RTOL, hadamard_ratio
from workbench.warps.output import BijectivityReport, OutputWarp, check_samples, check_weight_matrix
from workbench.warps.triangulation import KuhnTriangulation

__all__ = ["PiecewiseAffineWarp"]


@dataclass(frozen=True, eq=False)
class PiecewiseAffineWarp(OutputWarp):
    """The simplicial map (47) on a Kuhn triangulation, with regulariser (48) (+ (37) per simplex).

    Fields:
        triangulation: the input complex S (its box must cover every reference sample).
        K: (p, p) symmetric positive-definite metric of the spring lengths in (48),
            per (output unit)^2; None means the identity.
        spring_weight: weight of (48), dimensionless (the paper: 1).
        conditioning_weight: weight of ``sum_i tr(M_i^T M_i)^p / det(M_i^T M_i)``
            over the simplices' affine maps ``M_i = E_R^i (E_S^i)^-1`` (37); 0 = off.

    Parameters ``c`` (V p,) = output vertex positions, vertex-major.
    """

    triangulation: KuhnTriangulation
    K: np.ndarray | None = None
    spring_weight: float = 1.0
    conditioning_weight: float = 0.0

    def __post_init__(self):
        if not isinstance(self.triangulation, KuhnTriangulation):
            raise InputError(f"triangulation must be a KuhnTriangulation, got {type(self.triangulation).__name__}")
        p = self.triangulation.dimension
        K = np.eye(p) if self.K is None else check_weight_matrix("K (spring metric)", self.K, p)
        try:
            np.linalg.cholesky(K)
        except np.linalg.LinAlgError:
            raise InputError("K (spring metric) must be positive definite") from None
        object.__setattr__(self, "K", K)
        for name in ("spring_weight", "conditioning_weight"):
            value = float(getattr(self, name))
            if not np.isfinite(value) or value < 0:
                raise InputError(f"{name} must be finite and >= 0, got {value}")
            object.__setattr__(self, name, value)

    @classmethod
    def covering(
        cls,
        r_bar,
        cells_per_axis: int | Sequence[int],
        margin: float = 0.1,
        **fields,
    ) -> PiecewiseAffineWarp:
        """A warp whose box covers ``r_bar`` (N, p) with ``margin`` x extent to spare on each side.

        ``fields`` are the other dataclass fields (``K``, ``spring_weight``, ``conditioning_weight``).
        """
        return cls(KuhnTriangulation.covering(r_bar, cells_per_axis, margin), **fields)

    # --- sizes and parameters -------------------------------------------
    @property
    def num_parameters(self) -> int:
        return self.triangulation.num_vertices * self.triangulation.dimension

    @property
    def output_dimension(self) -> int:
        return self.triangulation.dimension

    def initial_parameters(self) -> np.ndarray:
        """The input vertices, flattened: the identity warp, shape (V p,)."""
        return self.triangulation.vertices.ravel().copy()

    def vertex_positions(self, c) -> np.ndarray:
        """The output vertices ``V^R`` (V, p) from ``c``."""
        c = self.check_parameters(c)
        return c.reshape(self.triangulation.num_vertices, self.output_dimension)

    def parameters_from_vertices(self, vertex_positions) -> np.ndarray:
        """``c`` from output vertex positions (V, p)."""
        X = check_finite("vertex_positions", vertex_positions)
        shape = (self.triangulation.num_vertices, self.output_dimension)
        if X.shape != shape:
            raise DimensionError(f"vertex_positions has shape {X.shape}, expected {shape}")
        return X.ravel().copy()

    def parameters_from_affine(self, M, z) -> np.ndarray:
        """``c`` whose vertices are the affine image ``M V^S + z`` of the grid (the warp then equals ``M r + z``)."""
        p = self.output_dimension
        M = check_finite("M", M)
        z = check_finite("z", z)
        if M.shape != (p, p) or z.shape != (p,):
            raise DimensionError(f"M, z have shapes {M.shape}, {z.shape}, expected ({p}, {p}), ({p},)")
        return (self.triangulation.vertices @ M.T + z).ravel()

    @cached_property
    def rest_lengths(self) -> np.ndarray:
        """``||V^S_i - V^S_j||_K`` for each edge (E,): the springs' rest lengths in (48)."""
        X = self.triangulation.vertices
        e = self.triangulation.edges
        d = X[e[:, 0]] - X[e[:, 1]]
        return np.sqrt(np.einsum("ea,ab,eb->e", d, np.asarray(self.K), d))  # K is set in __post_init__

    # --- the map ----------------------------------------------------------
    def apply(self, c, r_bar) -> np.ndarray:
        """(47) for each row of ``r_bar`` (N, p); returns (N, p)."""
        X = self.vertex_positions(c)
        r_bar = check_samples("r_bar", r_bar, self.output_dimension)
        _, vid, beta = self.triangulation.locate(r_bar)
        return np.einsum("kj,kja->ka", beta, X[vid])

    def linear_map(self, r_bar) -> tuple[np.ndarray, np.ndarray]:
        """``(A (N, p, nc), b = 0 (N, p))`` with ``s_c(r_bar_k) = A[k] @ c``: ``A[k]`` is ``Z(r_bar_k)^T`` of (51).

        ``A[k, a, p i + a] = beta_j(r_bar_k)`` for the ``p + 1`` vertices ``i`` of the
        simplex holding ``r_bar_k``, 0 elsewhere: only ``(p + 1) p`` of the ``p nc``
        entries of ``A[k]`` are non-zero, so prefer :meth:`linear_map_sparse` for
        large grids.
        """
        p = self.output_dimension
        r_bar = check_samples("r_bar", r_bar, p)
        _, vid, beta = self.triangulation.locate(r_bar)
        N = r_bar.shape[0]
        A = np.zeros((N, p, self.num_parameters))
        k = np.arange(N)[:, None]
        for a in range(p):
            A[k, a, vid * p + a] = beta
        return A, np.zeros((N, p))

    def linear_map_sparse(self, r_bar) -> tuple[scipy.sparse.csr_matrix, np.ndarray]:
        """:meth:`linear_map` stacked: ``(A (N p, nc) CSR, b = 0 (N p,))``, row ``k p + a`` = ``A[k, a]``."""
        p = self.output_dimension
        r_bar = check_samples("r_bar", r_bar, p)
        _, vid, beta = self.triangulation.locate(r_bar)
        N = r_bar.shape[0]
        a = np.arange(p)
        rows = (np.arange(N)[:, None, None] * p + a[None, None, :]) * np.ones_like(vid)[:, :, None]
        cols = vid[:, :, None] * p + a[None, None, :]
        vals = np.broadcast_to(beta[:, :, None], cols.shape)
        A = scipy.sparse.csr_matrix((vals.ravel(), (rows.ravel(), cols.ravel())), shape=(N * p, self.num_parameters))
        return A, np.zeros(N * p)

    # --- costs ------------------------------------------------------------
    def spring_energy(self, c) -> tuple[float, np.ndarray]:
        """(48) and its gradient (49)-(50) (sign corrected, see the module docstring)::

            J = 1/2 sum_edges (l_ij - l0_ij)^2,   l_ij = ||V_i - V_j||_K,  l0_ij = ||V^S_i - V^S_j||_K
            dJ/dV_i = sum_(j ~ i) alpha_ij K (V_i - V_j),   alpha_ij = (l_ij - l0_ij) / l_ij   (50)

        An edge of zero output length contributes 0 to the gradient (a Clarke
        subgradient: the energy has a cone-shaped kink there).
        """
        X = self.vertex_positions(c)
        e = self.triangulation.edges
        d = X[e[:, 0]] - X[e[:, 1]]
        Kd = d @ self.K
        length = np.sqrt(np.maximum(np.einsum("ea,ea->e", d, Kd), 0.0))
        stretch = length - self.rest_lengths
        value = 0.5 * float(stretch @ stretch)
        alpha = np.divide(stretch, length, out=np.zeros_like(length), where=length > 0)
        force = alpha[:, None] * Kd
        grad = np.zeros_like(X)
        np.add.at(grad, e[:, 0], force)
        np.add.at(grad, e[:, 1], -force)
        return value, grad.ravel()

    def simplex_maps(self, c) -> np.ndarray:
        """The affine part ``M_i = E_R^i (E_S^i)^-1`` of the warp on each simplex, (S, p, p)."""
        X = self.vertex_positions(c)
        E_R = self.triangulation.edge_matrices(X)
        return E_R @ self._input_edge_inverse

    @cached_property
    def _input_edge_inverse(self) -> np.ndarray:
        return np.linalg.inv(self.triangulation.input_edge_matrices)

    def conditioning_energy(self, c) -> tuple[float, np.ndarray]:
        """``sum_i T(M_i)`` with ``T`` the first term of (37), and its gradient w.r.t. ``c``.

        ``dT/dE_R = dT/dM (E_S)^-T`` (``M = E_R E_S^-1`` is linear in ``E_R``), then
        column ``k`` of ``dT/dE_R`` goes to vertex ``v_k`` and minus their sum to ``v_0``.
        Raises :class:`InputError` if a simplex has collapsed (``T`` infinite).
        """
        p = self.output_dimension
        M = self.simplex_maps(c)
        sigma = np.linalg.svd(M, compute_uv=False)  # (S, p), decreasing
        singular = sigma[:, -1] <= COLLAPSE_RTOL * sigma[:, 0]
        if np.any(singular):
            n = int(np.sum(singular))
            raise InputError(f"{n} output simplices have collapsed: the conditioning term of (37) is infinite")
        trace = np.sum(sigma**2, axis=1)
        T = np.exp(p * np.log(trace) - 2.0 * np.sum(np.log(sigma), axis=1))
        dT_dM = 2.0 * T[:, None, None] * (p * M / trace[:, None, None] - np.swapaxes(np.linalg.inv(M), 1, 2))
        G = dT_dM @ np.swapaxes(self._input_edge_inverse, 1, 2)  # dT/dE_R, (S, p, p)
        columns = np.swapaxes(G, 1, 2)  # (S, p, p): row k-1 = gradient w.r.t. v_k
        s = self.triangulation.simplices
        grad = np.zeros((self.triangulation.num_vertices, p))
        np.add.at(grad, s[:, 1:].ravel(), columns.reshape(-1, p))
        np.add.at(grad, s[:, 0], -columns.sum(axis=1))
        return float(T.sum()), grad.ravel()

    def regularizer(self, c) -> tuple[float, np.ndarray]:
        """``spring_weight * (48) + conditioning_weight * sum_i T(M_i)`` and its gradient (nc,)."""
        value, grad = 0.0, np.zeros(self.num_parameters)
        if self.spring_weight > 0:
            v, g = self.spring_energy(c)
            value, grad = value + self.spring_weight * v, grad + self.spring_weight * g
        if self.conditioning_weight > 0:
            v, g = self.conditioning_energy(c)
            value, grad = value + self.conditioning_weight * v, grad + self.conditioning_weight * g
        return value, grad

    def tracking_gradient(self, c, r_bar, y, Q, weights) -> np.ndarray:
        """(51) in quadrature form: ``-2 sum_k w_k Z(r_bar_k) Q (y_k - s_c(r_bar_k))``, shape (nc,).

        ``Z(r_bar_k)`` (nc, p) has ``beta_j I`` in the block rows of the simplex's
        vertices, so each sample adds ``beta_j g_k`` to its p + 1 vertices.
        """
        c, r_bar, y, Q, weights = self.check_tracking_arguments(c, r_bar, y, Q, weights)
        _, vid, beta = self.triangulation.locate(r_bar)
        X = self.vertex_positions(c)
        s = np.einsum("kj,kja->ka", beta, X[vid])
        g = -2.0 * weights[:, None] * ((y - s) @ Q)
        grad = np.zeros_like(X)
        np.add.at(grad, vid, beta[:, :, None] * g[:, None, :])
        return grad.ravel()

    # --- bijectivity --------------------------------------------------------
    def bijectivity(self, c) -> BijectivityReport:
        """Every output simplex keeps the orientation of its input simplex and none collapsed.

        Per simplex, the signed volume ratio ``det(E_R) / det(E_S)`` (= ``det M_i``);
        collapsed when ``|hadamard_ratio(E_R)| <= COLLAPSE_RTOL``; flipped when the
        ratio is negative and the simplex is not collapsed.

        This is necessary for the simplicial map to be an orientation-preserving
        homeomorphism and, for p = 1, sufficient.  For p >= 2 it is not sufficient
        by itself: a star of positively oriented triangles can wind twice round a
        vertex, or the boundary can overlap itself; in 2-D the test plus a simple
        (non-self-intersecting) image of the box boundary is sufficient (a degree
        argument).  A warp reflecting every simplex is a homeomorphism too but is
        reported as all-flipped, by design: the paper's warps start at the identity.
        """
        X = self.vertex_positions(c)
        E_R = self.triangulation.edge_matrices(X)
        det_S = np.linalg.det(self.triangulation.input_edge_matrices)
        ratio = np.linalg.det(E_R) / det_S
        collapsed = np.abs(hadamard_ratio(E_R)) <= COLLAPSE_RTOL
        flipped = (ratio < 0) & ~collapsed
        return BijectivityReport(
            bijective=bool(not np.any(collapsed) and not np.any(flipped)),
            min_volume_ratio=float(ratio.min()),
            num_flipped=int(flipped.sum()),
            num_collapsed=int(collapsed.sum()),
            num_simplices=int(ratio.size),
        )
