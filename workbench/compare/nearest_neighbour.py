"""1-nearest-neighbour classification with a pluggable distance, exact lower-bound pruning, leave-one-out choices.

A *metric* is a small frozen dataclass, called ``metric(query, candidate, cutoff) -> (value, converged)``
with ``query`` ``(K_q, p)`` and ``candidate`` ``(K_c, p)`` (samples x channels); ``value`` is a
non-negative float (``inf`` allowed when it exceeds ``cutoff``: early abandoning), ``converged`` False
when the distance is not certified (an iteration limit, an infeasible solve) but still usable as an
upper bound.  A metric may also give ``envelopes(train)`` and ``lower_bound(query, envelope)``: a
number never above ``metric(query, candidate)``; :func:`one_nearest_neighbour` then visits candidates in
increasing bound and stops when the next bound exceeds the best distance so far (Keogh & Ratanamahatana,
"Exact indexing of dynamic time warping", KAIS 7, 2005; Rakthanmanon et al., "Searching and mining
trillions of time series subsequences under DTW", KDD 2012).  Pruning is exact: a candidate is skipped
only when its bound is *strictly* above the best distance, early abandoning only when the partial cost
is strictly above it, and ties go to the lowest training index, so the answer is bit-for-bit the
unpruned one (the tests compare them).

Metrics here, all on the UCR archive's scale where it has one:

* :class:`Euclidean`: ``sum_k ||q_k - c_k||^2`` (the archive's ED without its square root; 1-NN
  is unchanged by a monotone map).  Equal lengths.
* :class:`DTW`: dependent DTW, ``min_path sum_(i,j) ||q_i - c_j||^2`` over paths inside the band
  ``|i - j| <= window`` (Sakoe-Chiba; ``window=None`` full), the archive's DTW (its ``sqrt``
  dropped); a numba kernel with early abandoning, checked against dtaidistance in the tests.
  Lower bound LB_Keogh: ``sum_i dist(q_i, [L_i, U_i])^2`` with ``L_i, U_i`` the channel-wise
  min/max of ``c`` over ``j in [i - w, i + w]``.  Valid because every path visits every row ``i``
  at least once, at a column ``j`` inside the band, where ``||q_i - c_j||^2 >= dist(q_i, [L_i, U_i])^2``
  channel by channel, and all other terms are >= 0.
* :class:`GDTW`: Deriso & Boyd's general DTW (Optimization and Engineering 2022; ``pip install gdtw``):
  GDTW's warp ``phi`` re-times the candidate, ``c(phi(t)) ~ q(t)``, then the misfit
  ``int_0^1 ||c(phi(t)) - q(t)||^2 dt`` in the original units (trapezoid on the query's samples,
  ``c`` linearly interpolated), since GDTW rescales every signal to ``[-1, 1]`` internally and its
  own objective carries its regularisers.  No lower bound.
* :class:`Warped`: the workbench's warped distance (any callable ``distance(a, b, **options)`` with
  a ``.value`` and ``.converged``/``.success``), see ``workbench.compare.distances``.

:func:`leave_one_out` scores settings on the training set alone (each training series classified by
the others), which is how the archive learns DTW's window (Dau et al., "The UCR time series
archive", 2019, section "Setting the baseline accuracy"): the smallest window with the lowest
leave-one-out error.  Variable-length sets are resampled (:func:`resample`) to one length before any
metric sees them (see ``studies/compare_ucr.py``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np

from workbench.errors import DimensionError, InputError

__all__ = [
    "Euclidean",
    "DTW",
    "GDTW",
    "Warped",
    "NeighbourResult",
    "one_nearest_neighbour",
    "leave_one_out",
    "merge_results",
    "dtw_cost",
    "lb_keogh",
    "keogh_envelope",
    "resample",
    "window_samples",
    "warped_lower_bound",
    "learn_window",
]


def resample(series: np.ndarray, length: int) -> np.ndarray:
    """``series`` ``(K, p)`` linearly interpolated to ``(length, p)``, both grids uniform on ``[0, 1]``."""
    series = np.asarray(series, float)
    if series.ndim != 2:
        raise DimensionError(f"a series must be (K, p), got shape {series.shape}")
    if series.shape[0] == length:
        return series
    old = np.linspace(0.0, 1.0, series.shape[0])
    new = np.linspace(0.0, 1.0, int(length))
    return np.stack([np.interp(new, old, series[:, k]) for k in range(series.shape[1])], axis=1)


def window_samples(percent: float, length: int) -> int:
    """The band half-width in samples of a window of ``percent`` % of ``length``: ``floor(percent/100 * length)``."""
    return int(math.floor(float(percent) / 100.0 * int(length) + 1e-9))


# ------------------------------------------------------------------ kernels
@numba.njit(cache=True, nogil=True)
def _dtw_cost(a, b, window, cutoff):  # pragma: no cover - compiled
    n, m = a.shape[0], b.shape[0]
    p = a.shape[1]
    w = max(n, m) if window < 0 else window
    inf = np.inf
    previous = np.full(m + 1, inf)
    current = np.full(m + 1, inf)
    previous[0] = 0.0
    for i in range(1, n + 1):
        current[:] = inf
        low = max(1, i - w)
        high = min(m, i + w)
        row_min = inf
        for j in range(low, high + 1):
            d = 0.0
            for k in range(p):
                e = a[i - 1, k] - b[j - 1, k]
                d += e * e
            best = previous[j - 1]
            if previous[j] < best:
                best = previous[j]
            if current[j - 1] < best:
                best = current[j - 1]
            value = d + best
            current[j] = value
            if value < row_min:
                row_min = value
        if row_min > cutoff:
            return inf
        previous, current = current, previous
    return previous[m]


@numba.njit(cache=True, nogil=True)
def _envelope(c, window):  # pragma: no cover - compiled
    n, p = c.shape
    lower = np.empty((n, p))
    upper = np.empty((n, p))
    for i in range(n):
        low = max(0, i - window)
        high = min(n - 1, i + window)
        for k in range(p):
            lo = c[low, k]
            hi = c[low, k]
            for j in range(low + 1, high + 1):
                v = c[j, k]
                if v < lo:
                    lo = v
                if v > hi:
                    hi = v
            lower[i, k] = lo
            upper[i, k] = hi
    return lower, upper


@numba.njit(cache=True, nogil=True)
def _lb_keogh(q, lower, upper):  # pragma: no cover - compiled
    total = 0.0
    for i in range(q.shape[0]):
        for k in range(q.shape[1]):
            v = q[i, k]
            if v > upper[i, k]:
                e = v - upper[i, k]
                total += e * e
            elif v < lower[i, k]:
                e = lower[i, k] - v
                total += e * e
    return total


def dtw_cost(a: np.ndarray, b: np.ndarray, window: int | None = None, cutoff: float = math.inf) -> float:
    """Dependent DTW ``min_path sum ||a_i - b_j||^2`` of ``a`` ``(n, p)`` and ``b`` ``(m, p)`` in the band
    ``|i - j| <= window`` (None: full); ``inf`` once every cell of a row exceeds ``cutoff`` (exact early
    abandoning: path costs only grow), or when the band cannot reach ``(n, m)``."""
    a = np.ascontiguousarray(a, dtype=float)
    b = np.ascontiguousarray(b, dtype=float)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise DimensionError(f"dtw_cost needs (n, p) and (m, p) arrays, got {a.shape} and {b.shape}")
    return float(_dtw_cost(a, b, -1 if window is None else int(window), float(cutoff)))


def keogh_envelope(c: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """``(L, U)``, each ``(n, p)``: the channel-wise min and max of ``c`` ``(n, p)`` over ``[i - window, i + window]``."""
    return _envelope(np.ascontiguousarray(c, dtype=float), int(window))


def lb_keogh(q: np.ndarray, envelope: tuple[np.ndarray, np.ndarray]) -> float:
    """LB_Keogh ``sum_i dist(q_i, [L_i, U_i])^2`` of ``q`` ``(n, p)`` against an envelope of the same shape."""
    lower, upper = envelope
    q = np.ascontiguousarray(q, dtype=float)
    if q.shape != lower.shape:
        raise DimensionError(f"LB_Keogh needs a query of the envelope's shape {lower.shape}, got {q.shape}")
    return float(_lb_keogh(q, lower, upper))


# ------------------------------------------------------------------ metrics
@dataclass(frozen=True)
class Euclidean:
    """``sum_k ||q_k - c_k||^2`` over equal-length series ``(K, p)``; its own lower bound (prunes nothing)."""

    name: str = "euclidean"

    def __call__(self, query: np.ndarray, candidate: np.ndarray, cutoff: float = math.inf) -> tuple[float, bool]:
        if query.shape != candidate.shape:
            raise DimensionError(f"Euclidean distance needs equal shapes, got {query.shape} and {candidate.shape}")
        return float(np.sum((query - candidate) ** 2)), True

    def settings(self) -> dict:
        return {}


@dataclass(frozen=True)
class DTW:
    """Dependent DTW with a Sakoe-Chiba band of ``window`` samples (``None``: full window); LB_Keogh pruning.

    For the full window the envelope is the candidate's global channel-wise range (still a valid bound).
    """

    window: int | None = None
    name: str = "dtw"

    def __call__(self, query: np.ndarray, candidate: np.ndarray, cutoff: float = math.inf) -> tuple[float, bool]:
        return float(_dtw_cost(query, candidate, -1 if self.window is None else self.window, cutoff)), True

    def envelopes(self, train: Sequence[np.ndarray]) -> list | None:
        if len({c.shape for c in train}) != 1:
            return None  # LB_Keogh is for equal lengths
        width = train[0].shape[0] if self.window is None else self.window
        return [_envelope(np.ascontiguousarray(c, dtype=float), width) for c in train]

    def order_key(self, query: np.ndarray, envelope: tuple[np.ndarray, np.ndarray]) -> float:
        return self.lower_bound(query, envelope)

    def lower_bound(
        self, query: np.ndarray, envelope: tuple[np.ndarray, np.ndarray], cutoff: float = math.inf
    ) -> float:
        if query.shape != envelope[0].shape:
            return 0.0
        return float(_lb_keogh(query, envelope[0], envelope[1]))

    def settings(self) -> dict:
        return {"window": self.window}


@dataclass(frozen=True)
class GDTW:
    """Deriso & Boyd's GDTW warp (``gdtw.warp``), then the misfit ``int_0^1 ||c(phi(t)) - q(t)||^2 dt``.

    ``lambda_cum``, ``lambda_inst``: GDTW's regularisation weights (its (cumulative) warp and warp-rate
    terms; defaults 1 and 0.1 in gdtw 1.2.1).  ``max_samples``: GDTW's grid ``N`` is the query's length,
    capped at this (longer series are resampled for the warp only; the misfit is always evaluated at
    every original sample, ``phi`` interpolated linearly).  ``max_iters``: GDTW's refinement passes
    (its default stopping rule ends after 2).
    """

    lambda_cum: float = 1.0
    lambda_inst: float = 0.1
    max_samples: int = 150
    max_iters: int = 10
    name: str = "gdtw"

    def __call__(self, query: np.ndarray, candidate: np.ndarray, cutoff: float = math.inf) -> tuple[float, bool]:
        import gdtw  # noqa: PLC0415 - a peer method, imported where used

        n = min(query.shape[0], int(self.max_samples))
        q = resample(query, n)
        c = resample(candidate, n)
        squeeze = query.shape[1] == 1
        params = {"lambda_cum": float(self.lambda_cum), "lambda_inst": float(self.lambda_inst)}
        params["max_iters"] = int(self.max_iters)
        _, _, _, solver = gdtw.warp(x=c[:, 0] if squeeze else c, y=q[:, 0] if squeeze else q, params=params)
        t_query = np.linspace(0.0, 1.0, query.shape[0])
        phi = np.clip(np.interp(t_query, solver.t, solver.tau), 0.0, 1.0)
        t_candidate = np.linspace(0.0, 1.0, candidate.shape[0])
        warped = np.stack([np.interp(phi, t_candidate, candidate[:, k]) for k in range(candidate.shape[1])], axis=1)
        residual = np.sum((warped - query) ** 2, axis=1)
        value = float(np.trapezoid(residual, t_query)) if query.shape[0] > 1 else float(residual[0])
        return value, bool(np.isfinite(solver.f_tau))

    def settings(self) -> dict:
        return {"lambda_cum": self.lambda_cum, "lambda_inst": self.lambda_inst, "max_samples": self.max_samples}


@numba.njit(cache=True, nogil=True)
def _warped_bound(a, b, R_v, v_min, v_max, cutoff):  # pragma: no cover - compiled
    K, p = a.shape
    L = b.shape[0]
    dt = 1.0 / (L - 1)
    total = 0.0
    for j in range(K):
        tau = j / (K - 1)
        q = 0.5 / (K - 1) if (j == 0 or j == K - 1) else 1.0 / (K - 1)
        lo = v_min * tau
        hi = v_max * tau if v_max > 0 else np.inf
        if R_v > 0 and cutoff < np.inf:
            rho = np.sqrt(tau * cutoff / R_v)
            lo = max(lo, tau - rho)
            hi = min(hi, tau + rho)
        lo = max(lo, 0.0)
        if lo >= 1.0:
            lo = 1.0
        hi = min(max(hi, lo), 1.0)
        i0 = int(np.floor(lo / dt))
        i0 = min(i0, L - 2)
        f0 = lo / dt - i0
        i1 = int(np.floor(hi / dt))
        i1 = min(i1, L - 2)
        f1 = hi / dt - i1
        for k in range(p):
            x0 = b[i0, k] + f0 * (b[i0 + 1, k] - b[i0, k])
            x1 = b[i1, k] + f1 * (b[i1 + 1, k] - b[i1, k])
            low = min(x0, x1)
            high = max(x0, x1)
            for i in range(i0 + 1, i1 + 1):
                v = b[i, k]
                if v < low:
                    low = v
                if v > high:
                    high = v
            v = a[j, k]
            if v > high:
                total += q * (v - high) ** 2
            elif v < low:
                total += q * (low - v) ** 2
        if total > cutoff:
            return total
    return total


def warped_lower_bound(
    reference: np.ndarray,
    signal: np.ndarray,
    R_v: float,
    v_min: float = 0.05,
    v_max: float | None = None,
    cutoff: float = math.inf,
) -> float:
    """A number ``L`` with ``L > cutoff  =>  D_w(reference, signal) > cutoff`` (affine output warp off).

    ``reference`` ``(K, p)``, ``signal`` ``(L, p)``, both uniform on ``[0, 1]``; ``D_w`` is the discrete
    problem of :mod:`workbench.compare.warp_dp`: ``J(w) = sum_j q_j ||b(w_j) - a_j||^2 + R_v sum_j h_j
    (v_j - 1)^2`` with ``q`` the trapezoid weights, ``b`` the linear interpolant held at its end value,
    ``w_0 = 0``, ``v_min <= v_j <= v_max``.  Why it is valid:

    1. the rate bounds confine ``w_j`` to ``[v_min tau_j, v_max tau_j]``;
    2. for any warp with ``J(w) <= cutoff``, ``w_j - tau_j = sum_{l<j} h_l (v_l - 1)``, so by
       Cauchy-Schwarz ``(w_j - tau_j)^2 <= tau_j sum_{l<j} h_l (v_l - 1)^2 <= tau_j cutoff / R_v``:
       ``w_j`` lies within ``rho_j = sqrt(tau_j cutoff / R_v)`` of ``tau_j``;
    3. on that band ``[lo_j, hi_j]`` (clipped to ``[0, T_b]``; beyond ``T_b`` b is its end value, which the
       clipped band's end already holds) each channel of the linear interpolant ``b`` takes values in
       ``[min, max]`` of its samples inside and its values at the ends, so
       ``||b(w_j) - a_j||^2 >= sum_k dist(a_jk, [min_k, max_k])^2``; the ``R_v`` term is >= 0.

    So every warp with ``J <= cutoff`` has ``J >= L``: ``L > cutoff`` leaves none, and since the
    solver's returned value is ``J`` at a feasible warp, it is above ``cutoff`` too.  The sum stops
    early once above ``cutoff``.  Not valid with the affine output warp (which rescales ``a``).
    """
    a = np.ascontiguousarray(reference, dtype=float)
    b = np.ascontiguousarray(signal, dtype=float)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1] or a.shape[0] < 2 or b.shape[0] < 2:
        raise DimensionError(f"warped_lower_bound needs (K, p) and (L, p) arrays, got {a.shape} and {b.shape}")
    return float(_warped_bound(a, b, float(R_v), float(v_min), -1.0 if v_max is None else float(v_max), float(cutoff)))


def _trapezoid_misfit(a: np.ndarray, b: np.ndarray) -> float:
    """``sum_j q_j ||b(tau_j) - a_j||^2``: the cost of the identity warp, an upper bound of ``D_w`` (ordering key)."""
    if a.shape != b.shape:
        b = resample(b, a.shape[0])
    squared = np.sum((a - b) ** 2, axis=1)
    return float(np.sum(squared[1:-1]) + 0.5 * (squared[0] + squared[-1])) / (a.shape[0] - 1)


@dataclass(frozen=True)
class Warped:
    """The workbench's warped distance ``D_w(reference = query, signal = candidate)``.

    ``function(a, b, **options)`` returns a result with ``.value`` (the distance) and ``.converged`` (or
    ``.success``), e.g. ``workbench.compare.warp_dp.dp_warped_distance``; it gets ``R_v``, ``affine``,
    ``v_min``, ``v_max`` and ``options`` (a tuple of ``(name, value)`` pairs, so that the metric stays
    hashable and picklable).  Without the affine warp and with ``bound``, candidates are visited by the
    identity warp's cost and pruned by :func:`warped_lower_bound` at the best distance so far.
    """

    function: Callable[..., Any]
    R_v: float = 1e-2
    affine: bool = False
    v_min: float = 0.05
    v_max: float | None = None
    options: tuple[tuple[str, Any], ...] = ()
    bound: bool = True
    name: str = "warped"

    def __call__(self, query: np.ndarray, candidate: np.ndarray, cutoff: float = math.inf) -> tuple[float, bool]:
        a = query[:, 0] if query.shape[1] == 1 else query
        b = candidate[:, 0] if candidate.shape[1] == 1 else candidate
        result = self.function(
            a, b, R_v=self.R_v, affine=self.affine, v_min=self.v_min, v_max=self.v_max, **dict(self.options)
        )
        converged = getattr(result, "converged", None)
        if converged is None:
            converged = getattr(result, "success", True)
        value = float(result.value)
        if not np.isfinite(value):
            return math.inf, False
        return value, bool(converged)

    def envelopes(self, train: Sequence[np.ndarray]) -> list | None:
        return None if (self.affine or not self.bound) else [np.ascontiguousarray(c, dtype=float) for c in train]

    def order_key(self, query: np.ndarray, candidate: np.ndarray) -> float:
        return _trapezoid_misfit(query, candidate)

    def lower_bound(self, query: np.ndarray, candidate: np.ndarray, cutoff: float = math.inf) -> float:
        return float(
            _warped_bound(query, candidate, self.R_v, self.v_min, -1.0 if self.v_max is None else self.v_max, cutoff)
        )

    def settings(self) -> dict:
        return {"R_v": self.R_v, "affine": self.affine, "v_min": self.v_min, "v_max": self.v_max, **dict(self.options)}


# ------------------------------------------------------------------ search
@dataclass(frozen=True)
class NeighbourResult:
    """1-NN of ``n`` queries: ``nearest`` ``(n,)`` training index (-1: none finite), ``distance`` ``(n,)``,
    ``evaluated`` and ``pruned`` ``(n,)`` candidates computed and skipped by the lower bound (early-abandoned
    ones count as evaluated), ``unconverged`` ``(n,)`` evaluated distances not certified, ``seconds``."""

    nearest: np.ndarray
    distance: np.ndarray
    evaluated: np.ndarray
    pruned: np.ndarray
    unconverged: np.ndarray
    seconds: float

    def accuracy(self, train_labels: np.ndarray, labels: np.ndarray) -> float:
        """Fraction of queries whose nearest training series has their label (no neighbour: wrong)."""
        found = self.nearest >= 0
        predicted = np.where(found, np.asarray(train_labels)[np.maximum(self.nearest, 0)], None)
        return float(np.mean((predicted == np.asarray(labels)) & found))


def merge_results(parts: Sequence[NeighbourResult]) -> NeighbourResult:
    """The results of consecutive query chunks as one (seconds summed: CPU time)."""
    return NeighbourResult(
        np.concatenate([p.nearest for p in parts]),
        np.concatenate([p.distance for p in parts]),
        np.concatenate([p.evaluated for p in parts]),
        np.concatenate([p.pruned for p in parts]),
        np.concatenate([p.unconverged for p in parts]),
        float(sum(p.seconds for p in parts)),
    )


def one_nearest_neighbour(
    train: Sequence[np.ndarray],
    queries: Sequence[np.ndarray],
    metric: Callable[..., tuple[float, bool]],
    *,
    exclude: Sequence[int] | None = None,
    prune: bool = True,
    envelopes: list | None = None,
) -> NeighbourResult:
    """For each query ``(K, p)`` the training series ``(K_i, p)`` at the smallest ``metric(query, train_i)``.

    ``exclude[q]``: a training index query ``q`` may not pick (leave-one-out; -1 none).  With ``prune``
    and a metric that has ``lower_bound``, candidates are visited in increasing bound, skipped when the
    bound is strictly above the best distance so far, and computed with that best as the early-abandoning
    cutoff; ties go to the lowest index either way, so the answer equals the unpruned one.
    ``envelopes``: the metric's precomputed ``envelopes(train)`` (computed here if omitted).
    """
    start = time.perf_counter()
    n = len(queries)
    if not train:
        raise InputError("nearest_neighbour: the training set is empty")
    if exclude is not None and len(exclude) != n:
        raise DimensionError(f"exclude has {len(exclude)} entries for {n} queries")
    use_bound = prune and hasattr(metric, "lower_bound") and hasattr(metric, "envelopes")
    if use_bound and envelopes is None:
        envelopes = metric.envelopes(train)  # type: ignore[attr-defined]
    use_bound = use_bound and envelopes is not None
    nearest = np.full(n, -1)
    best_distance = np.full(n, np.inf)
    evaluated = np.zeros(n, dtype=int)
    pruned = np.zeros(n, dtype=int)
    unconverged = np.zeros(n, dtype=int)
    for q, query in enumerate(queries):
        query = np.ascontiguousarray(query, dtype=float)
        skip = -1 if exclude is None else int(exclude[q])
        candidates = [i for i in range(len(train)) if i != skip]
        if use_bound:
            assert envelopes is not None
            keys = np.array([metric.order_key(query, envelopes[i]) for i in candidates])  # type: ignore[attr-defined]
            order = np.argsort(keys, kind="stable")
        else:
            order = np.arange(len(candidates))
        best, best_index = math.inf, -1
        for o in order:
            i = candidates[o]
            if use_bound and best < math.inf:
                bound = metric.lower_bound(query, envelopes[i], best)  # type: ignore[attr-defined,index]
                if bound > best:
                    pruned[q] += 1
                    continue
            value, converged = metric(
                query, np.ascontiguousarray(train[i], dtype=float), best if use_bound else math.inf
            )
            evaluated[q] += 1
            unconverged[q] += not converged
            if value < best or (value == best and value < math.inf and i < best_index):
                best, best_index = value, i
        nearest[q] = best_index
        best_distance[q] = best
    return NeighbourResult(nearest, best_distance, evaluated, pruned, unconverged, time.perf_counter() - start)


def leave_one_out(
    train: Sequence[np.ndarray],
    labels: np.ndarray,
    metric: Callable[..., tuple[float, bool]],
    queries: Sequence[int] | None = None,
    prune: bool = True,
) -> tuple[float, NeighbourResult]:
    """Leave-one-out 1-NN accuracy on the training set: training series ``queries`` (default all), each
    classified by all the others; returns ``(accuracy, result)``."""
    index = np.arange(len(train)) if queries is None else np.asarray(queries, dtype=int)
    result = one_nearest_neighbour(train, [train[i] for i in index], metric, exclude=list(index), prune=prune)
    return result.accuracy(labels, np.asarray(labels)[index]), result


def learn_window(
    train: Sequence[np.ndarray], labels: np.ndarray, percents: Sequence[float] = tuple(range(101))
) -> tuple[float, int, dict[float, float], dict]:
    """DTW's window learned as the UCR archive learns it: the smallest window (``percents`` of the length)
    with the highest leave-one-out 1-NN accuracy on the training set (equal lengths ``(K, p)``).

    Returns ``(percent, window in samples, {percent: accuracy}, counts)``.  Exact and fast: the full-window
    DTW matrix ``F`` is computed once; for any band ``DTW_r >= F`` (fewer paths) and ``DTW_r`` does not grow
    with ``r``, so ``max(F, LB_Keogh_r)`` bounds every candidate and, once ``DTW_r(q, c) = F(q, c)``, every
    wider window gives ``F(q, c)`` too (cached, not recomputed).  When every pair is cached the remaining
    windows' accuracies equal this one's.
    """
    series = [np.ascontiguousarray(s, dtype=float) for s in train]
    labels = np.asarray(labels)
    n, K = len(series), series[0].shape[0]
    if len({s.shape for s in series}) != 1:
        raise DimensionError("learn_window needs equal-length series (resample them first)")
    F = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            F[i, j] = F[j, i] = _dtw_cost(series[i], series[j], -1, math.inf)
    exact = np.eye(n, dtype=bool)
    orders = [np.array([c for c in np.argsort(F[q], kind="stable") if c != q]) for q in range(n)]
    accuracies: dict[float, float] = {}
    computed = pruned = 0
    previous = None
    windows = sorted({window_samples(p, K): p for p in sorted(percents, reverse=True)}.items())
    for r, percent in windows:
        if previous is not None and exact.all():
            accuracies[percent] = accuracies[previous]
            continue
        envelopes = [_envelope(s, r) for s in series]
        correct = 0
        for q in range(n):
            best, best_index = math.inf, -1
            for position, c in enumerate(orders[q]):
                if F[q, c] > best:
                    pruned += len(orders[q]) - position  # the rest are bounded below by F, in increasing order
                    break
                if exact[q, c]:
                    value = F[q, c]
                else:
                    if _lb_keogh(series[q], envelopes[c][0], envelopes[c][1]) > best:
                        pruned += 1
                        continue
                    value = _dtw_cost(series[q], series[c], r, best)
                    computed += 1
                    if value == F[q, c]:
                        exact[q, c] = True
                if value < best or (value == best and value < math.inf and c < best_index):
                    best, best_index = value, int(c)
            correct += bool(best_index >= 0 and labels[best_index] == labels[q])
        accuracies[percent] = correct / n
        previous = percent
    best_percent = min(accuracies, key=lambda p: (-accuracies[p], p))
    counts = {"full_window_pairs": n * (n - 1) // 2, "banded_computed": computed, "banded_pruned": pruned}
    return float(best_percent), window_samples(best_percent, K), accuracies, counts
