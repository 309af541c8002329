"""The Coxeter-Kuhn-Freudenthal triangulation of a regular grid of boxes (paper Fig. 1).

The box ``[lower, upper]`` of ``R^p`` is cut into ``n_1 x ... x n_p`` equal cells
of size ``h = (upper - lower) / n``; each cell is cut into ``p!`` simplices, one
per permutation ``pi`` of the axes.  In local cell coordinates ``u in [0, 1]^p``
the simplex of ``pi`` is ``{u_pi(1) >= u_pi(2) >= ... >= u_pi(p)}``, with vertices
the cell corners::

    v_0 = j,   v_k = v_(k-1) + e_pi(k)     (k = 1..p, j the cell's lowest corner)

and barycentric coordinates (``u_(1) >= ... >= u_(p)`` the sorted local coords)::

    beta_0 = 1 - u_(1),   beta_k = u_(k) - u_(k+1),   beta_p = u_(p).

Neighbouring cells induce the same triangulation on their shared faces, so the
simplicial map (47) is continuous.  Its 1-skeleton joins ``v`` to ``v + sum_(i in I) e_i``
for each non-empty axis set ``I``: in 2-D, the cell sides and one diagonal each.

Indexing: vertices in C order of their grid multi-index; simplex ``cell * p! + rank(pi)``
with cells in C order and ``rank`` the lexicographic rank (``itertools.permutations``).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from workbench.errors import DimensionError, InputError
from workbench.systems.base import check_finite

__all__ = ["KuhnTriangulation", "MAX_SIMPLICES"]

#: The most simplices a triangulation may have (cells * p!): beyond this the dense
#: vertex and simplex tables alone take hundreds of MB.
MAX_SIMPLICES = 2_000_000


@dataclass(frozen=True)
class KuhnTriangulation:
    """Kuhn triangulation of the box ``[lower, upper]`` (units of the output) into ``cells`` per axis.

    Fields:
        lower, upper: box corners, tuples of p floats, ``lower < upper`` per axis.
        cells: cells per axis, tuple of p ints >= 1 (an int is broadcast when p is
            known from ``lower``).

    Derived (cached): ``vertices`` (V, p), ``simplices`` (S, p+1) vertex indices,
    ``edges`` (E, 2), ``edge_matrices`` (S, p, p) with columns ``v_k - v_0``.
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]
    cells: tuple[int, ...]

    def __post_init__(self):
        lower = np.atleast_1d(check_finite("triangulation lower corner", self.lower))
        upper = np.atleast_1d(check_finite("triangulation upper corner", self.upper))
        if lower.ndim != 1 or lower.size == 0:
            raise DimensionError(f"triangulation lower corner must be a non-empty vector, got shape {lower.shape}")
        if upper.shape != lower.shape:
            raise DimensionError(f"triangulation corners disagree: lower has {lower.size} entries, upper {upper.size}")
        bad = np.flatnonzero(~(upper > lower))
        if bad.size:
            a = int(bad[0])
            raise InputError(f"triangulation box is degenerate on axis {a}: lower {lower[a]} >= upper {upper[a]}")
        p = lower.size
        cells = np.atleast_1d(np.asarray(self.cells))
        if cells.size == 1 and p > 1:
            cells = np.full(p, cells.item())
        if cells.shape != (p,):
            raise DimensionError(f"triangulation cells has {cells.size} entries, expected {p} (one per axis)")
        if not np.issubdtype(cells.dtype, np.integer) or np.any(cells < 1):
            raise InputError(f"triangulation cells must be integers >= 1, got {self.cells!r}")
        num = int(np.prod(cells)) * math.factorial(p)
        if num > MAX_SIMPLICES:
            raise InputError(
                f"triangulation would have {num} simplices ({int(np.prod(cells))} cells x {p}!), "
                f"more than MAX_SIMPLICES = {MAX_SIMPLICES}; use fewer cells"
            )
        object.__setattr__(self, "lower", tuple(float(v) for v in lower))
        object.__setattr__(self, "upper", tuple(float(v) for v in upper))
        object.__setattr__(self, "cells", tuple(int(v) for v in cells))

    @classmethod
    def covering(cls, r_bar, cells: int | Sequence[int], margin: float = 0.1) -> KuhnTriangulation:
        """The box of the samples ``r_bar`` (N, p) grown by ``margin`` times their extent on each side.

        An axis along which the samples do not vary gets the largest extent of the
        other axes (1 if all are flat) so that the box is never degenerate.
        """
        r_bar = check_finite("r_bar", r_bar)
        if r_bar.ndim != 2 or r_bar.shape[0] == 0 or r_bar.shape[1] == 0:
            raise DimensionError(f"r_bar has shape {r_bar.shape}, expected (N, p) with N, p >= 1")
        margin = float(margin)
        if not np.isfinite(margin) or margin < 0:
            raise InputError(f"margin must be finite and >= 0, got {margin}")
        lo, hi = r_bar.min(axis=0), r_bar.max(axis=0)
        extent = hi - lo
        flat = extent <= 0
        if np.any(flat):
            extent = np.where(flat, extent.max() if extent.max() > 0 else 1.0, extent)
            centre = 0.5 * (lo + hi)
            lo = np.where(flat, centre - 0.5 * extent, lo)
            hi = np.where(flat, centre + 0.5 * extent, hi)
        return cls(tuple(lo - margin * extent), tuple(hi + margin * extent), cells)  # type: ignore[arg-type]  # __post_init__ broadcasts an int

    # --- sizes ----------------------------------------------------------------
    @property
    def dimension(self) -> int:
        return len(self.lower)

    @property
    def spacing(self) -> np.ndarray:
        """Cell size h (p,)."""
        return (np.asarray(self.upper) - np.asarray(self.lower)) / np.asarray(self.cells)

    @property
    def vertex_shape(self) -> tuple[int, ...]:
        return tuple(n + 1 for n in self.cells)

    @property
    def num_vertices(self) -> int:
        return int(np.prod(self.vertex_shape))

    @property
    def num_simplices(self) -> int:
        return int(np.prod(self.cells)) * math.factorial(self.dimension)

    # --- tables -------------------------------------------------------------------
    @cached_property
    def permutations(self) -> np.ndarray:
        """All permutations of the axes in lexicographic order, (p!, p)."""
        return np.array(list(itertools.permutations(range(self.dimension))), dtype=np.int64)

    @cached_property
    def vertices(self) -> np.ndarray:
        """Grid vertex positions (V, p), C order of the multi-index."""
        index = np.indices(self.vertex_shape).reshape(self.dimension, -1).T
        return np.asarray(self.lower) + index * self.spacing

    @cached_property
    def simplices(self) -> np.ndarray:
        """Vertex indices of each simplex (S, p+1), ``v_0`` first, in the chain order above."""
        p = self.dimension
        corners = np.indices(self.cells).reshape(p, -1).T  # (C, p)
        perms = self.permutations
        offsets = np.zeros((perms.shape[0], p + 1, p), dtype=np.int64)
        steps = np.eye(p, dtype=np.int64)[perms]  # (P, p, p): step k is e_pi(k)
        offsets[:, 1:, :] = np.cumsum(steps, axis=1)
        multi = corners[:, None, None, :] + offsets[None]  # (C, P, p+1, p)
        flat = np.ravel_multi_index(tuple(np.moveaxis(multi, -1, 0)), self.vertex_shape)
        return flat.reshape(-1, p + 1)

    @cached_property
    def edges(self) -> np.ndarray:
        """The 1-skeleton: unique vertex pairs ``(i, j)``, ``i < j``, (E, 2)."""
        s = self.simplices
        pairs = [np.sort(s[:, [a, b]], axis=1) for a, b in itertools.combinations(range(s.shape[1]), 2)]
        return np.unique(np.concatenate(pairs), axis=0)

    def edge_matrices(self, vertex_positions) -> np.ndarray:
        """Edge matrices (S, p, p), column k-1 = ``X[v_k] - X[v_0]``, for positions ``X`` (V, p)."""
        X = np.asarray(vertex_positions, dtype=float)
        s = self.simplices
        return np.swapaxes(X[s[:, 1:]] - X[s[:, :1]], 1, 2)

    @cached_property
    def input_edge_matrices(self) -> np.ndarray:
        """``edge_matrices(vertices)``, the input simplices' edge matrices (S, p, p)."""
        return self.edge_matrices(self.vertices)

    # --- point location ----------------------------------------------------------
    def locate(self, r_bar) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For samples (N, p): ``(simplex (N,), vertex ids (N, p+1), barycentric (N, p+1))``.

        Points on shared faces get one of the simplices containing them (the
        barycentric interpolation agrees on the face).  Raises :class:`InputError`
        naming the first sample outside the box; rounding of 1e-12 of the box
        extent is tolerated (and clipped) so that samples on the box boundary
        computed in another order still count as inside.
        """
        p = self.dimension
        r_bar = check_finite("r_bar", r_bar)
        if r_bar.ndim != 2 or r_bar.shape[1] != p:
            raise DimensionError(f"r_bar has shape {r_bar.shape}, expected (N, {p})")
        lower, upper = np.asarray(self.lower), np.asarray(self.upper)
        tol = 1e-12 * (upper - lower)
        outside = np.any((r_bar < lower - tol) | (r_bar > upper + tol), axis=1)
        if np.any(outside):
            k = int(np.flatnonzero(outside)[0])
            raise InputError(
                f"{int(outside.sum())} reference sample(s) lie outside the triangulated box "
                f"[{list(self.lower)}, {list(self.upper)}]; the first is r_bar[{k}] = {r_bar[k].tolist()}. "
                "Grow the box (e.g. PiecewiseAffineWarp.covering(r_bar, cells, margin))."
            )
        cells = np.asarray(self.cells)
        t = (r_bar - lower) / self.spacing
        j = np.clip(np.floor(t).astype(np.int64), 0, cells - 1)
        u = np.clip(t - j, 0.0, 1.0)
        order = np.argsort(-u, axis=1, kind="stable")  # pi: axes by decreasing u
        us = np.take_along_axis(u, order, axis=1)
        N = r_bar.shape[0]
        beta = np.empty((N, p + 1))
        beta[:, 0] = 1.0 - us[:, 0]
        beta[:, 1:p] = us[:, :-1] - us[:, 1:]
        beta[:, p] = us[:, -1]
        # Lexicographic rank of pi (Lehmer code), to index the simplex table.
        rank = np.zeros(N, dtype=np.int64)
        for i in range(p):
            smaller_later = np.sum(order[:, i + 1 :] < order[:, i : i + 1], axis=1)
            rank += smaller_later * math.factorial(p - 1 - i)
        cell = np.ravel_multi_index(tuple(j.T), self.cells)
        simplex = cell * math.factorial(p) + rank
        return simplex, self.simplices[simplex], beta
