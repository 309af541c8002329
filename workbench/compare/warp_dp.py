"""A global solver of the comparison problem (1)/(5): dynamic programming, then projected Newton.

The problem, for a reference ``a`` sampled at ``tau_0 = 0 < ... < tau_{K-1} = T`` [s] (shape
(K, p)) and a signal ``b`` sampled at ``t_0 = 0 < ... < t_{L-1} = T_b`` [s] (shape (L, p)), is
the time-warping problem (1) regularised as in (5) (the signal generator has no input, so the
effort term of (5) is absent)::

    D_w(a, b) = min_w  int_0^T ||b(w(tau)) - s(a(tau))||^2 + R_v (w'(tau) - 1)^2 dtau   [+ (37)]
                s.t.   w(0) = 0,  v_min <= w'(tau) <= v_max,  w(T) free,

with ``s = id`` or the affine output warp ``s(r) = M r + z`` (36) and its regulariser (37).

**The discrete problem, solved exactly as stated.**  ``w`` is continuous and piecewise linear
with one node ``w_j = w(tau_j)`` per reference sample, so ``w' = v_j = (w_{j+1} - w_j) / h_j`` on
``[tau_j, tau_{j+1}]`` (``h_j = tau_{j+1} - tau_j``) and the bounds are ``v_min h_j <= w_{j+1} - w_j
<= v_max h_j``.  ``b`` is the linear interpolant of its samples, held at its end value beyond
``T_b`` (as the transcription's signal generator holds it; ``w >= 0`` always).  The tracking
integral is the trapezoid rule on the reference's samples (the scale of
:mod:`workbench.compare.distances`), and the time-warp integral is exact for piecewise-constant
``w'``::

    J(w) = sum_j q_j ||b(w_j) - s(a_j)||^2 + R_v sum_j h_j (v_j - 1)^2,
    q_j = (h_{j-1} + h_j) / 2  (trapezoid weights, h_{-1} = h_{K-1} = 0).

The distance reported is ``J`` at the returned warp (plus (37) at the returned ``(M, z)``):
not a collocated state, the cost itself.

**Derivatives (exact).**  With ``e_j = b(w_j) - s(a_j)`` and ``b'`` the slope of the segment of
``b`` holding ``w_j`` (0 beyond ``T_b``)::

    dJ/dw_j      = 2 q_j e_j . b'(w_j) + 2 R_v (v_{j-1} - v_j)
    d2J/dw_j^2   = 2 q_j ||b'(w_j)||^2 + 2 R_v (1/h_{j-1} + 1/h_j)
    d2J/dw_j dw_{j+1} = -2 R_v / h_j

(``b'' = 0`` inside each segment of a piecewise-linear ``b``, so this Gauss-Newton Hessian is the
exact Hessian wherever it exists: ``J`` is piecewise quadratic, with kinks where a ``w_j``
crosses a sample time of ``b``.)  The Hessian in ``w`` is tridiagonal.

**Stage 1, dynamic programming (global).**  On ``M <= dp_nodes`` of the reference's samples (all
of them when ``K <= dp_nodes``; else every ``ceil(K / dp_nodes)``-th and the last) and a uniform
grid of ``N = ceil(dp_resolution * M)`` values of ``w`` on ``[0, T_b]``, the cost-to-arrive
``D[m, i]`` of ``J`` (trapezoid weights of the coarse nodes) obeys::

    D[m, i'] = Q_m ||b(W_i') - s(a(T_m))||^2 + min_i  D[m-1, i] + R_v H_m ((W_i' - W_i)/H_m - 1)^2,

over slopes ``(W_i' - W_i)/H_m`` on the grid's multiples covering ``[v_min, v_dp]`` (rounded
outward; ``v_dp = min(v_max, dp_v_max)``).  The top row ``W_{N-1} = T_b`` stands for every
``w >= T_b``, where ``b`` holds still: arriving there costs the best slope's ``R_v`` term.  This is
compiled (numba, cached on disk), ``O(M N (v_dp - v_min) N/T_b H)`` operations.

**Stage 2, projected Newton (local, exact).**  The DP path, interpolated onto every reference
sample and projected onto the bounds, starts a projected Newton method (Bertsekas 1982) in the
increments ``d_j = w_{j+1} - w_j`` (box constraints): increments at a bound whose gradient
``dJ/dd_j = sum_{l > j} dJ/dw_l`` points outward are held; held increments tie consecutive nodes
into blocks, and the Newton system in the blocks' offsets stays tridiagonal (solved in
``O(K)``); the step is projected onto the box and backtracked (Armijo).  Converged when the
projected gradient's largest entry is below ``tolerance * J_0 / T`` (``J_0`` the starting cost),
or when a step changes ``w`` by less than ``tolerance * T`` and ``J`` by less than
``tolerance * J`` (at a minimum on a kink the gradient does not vanish).

**Affine output warp** (``affine=True``): alternately the warp (stage 2) and ``(M, z)`` given
``w``: with ``alpha = 0`` (37) is quadratic and ``(M, z)`` solves a ridge least-squares problem
in closed form, ``[A^T Q A + diag(beta/p, ..., gamma)] [m_a; z_a] = A^T Q b_a + [beta/p e_a; 0]``
per output coordinate ``a`` (``A = [a_j^T, 1]``); with ``alpha > 0`` L-BFGS from that point
(gradient (40)-(41)).  The DP is re-run with the first fitted ``s`` (the better start is kept), and the
alternation runs from two starts, ``s = id`` and the ``s`` matching ``b``'s per-channel mean and
spread, keeping the lower cost (alternation is a local method: one start finds a shrunk copy where a
shifted one is better).  Converged when a round lowers the cost by at most ``alternation_tolerance``
relative, with its Newton solve converged.

>>> import numpy as np
>>> tau = np.linspace(0.0, 1.0, 101)
>>> a = np.sin(2 * np.pi * tau ** 2)           # b re-timed by w*(tau) = tau^2
>>> b = np.sin(2 * np.pi * tau)
>>> r = dp_warped_distance(a, b, tau, tau, R_v=1e-4)
>>> bool(r.converged), bool(np.max(np.abs(r.w - tau ** 2)[:-1]) < 5e-3), bool(r.value < 1e-4)
(True, True, True)
>>> dp_warped_distance(a, a, tau, tau, R_v=1e-2).value
0.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from workbench.errors import DimensionError, InputError
from workbench.optim.status import SolveStatus

try:  # numba is a dependency; the fallback keeps the module importable for documentation tools
    from numba import njit
except ImportError:  # pragma: no cover

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        def wrap(f):
            return f

        return wrap if not args or not callable(args[0]) else args[0]


__all__ = ["DPSettings", "DPResult", "dp_warped_distance", "warp_cost", "trapezoid_weights"]

_STATUS = {
    0: SolveStatus.CONVERGED,
    1: SolveStatus.MAX_ITERATIONS,
    2: SolveStatus.STALLED,
    3: SolveStatus.FAILED,
}


@dataclass(frozen=True)
class DPSettings:
    """Settings of :func:`dp_warped_distance`.

    Fields:
        R_v: weight of ``(w' - 1)^2`` in (5) [1/s * units^2 per unit rate^2].
        v_min, v_max: bounds on ``w'`` (``0 <= v_min < v_max``; ``v_max`` None: unbounded).
        dp_nodes: at most this many reference samples are DP nodes.
        dp_resolution: w-grid points per DP node (N = ceil(dp_resolution * M)).
        dp_v_max: the DP explores slopes up to ``min(v_max, dp_v_max)`` (stage 2 is bounded by ``v_max`` only).
        tolerance: stage 2's convergence tolerance (relative, module docstring).
        max_iterations: stage 2's Newton iterations (per alternation with ``affine``).
        affine, alpha, beta, gamma: the affine output warp (36) and the weights of (37).
        max_alternations: rounds of (warp, output warp) with ``affine``; alternation_tolerance: the
            alternation has converged when a round (whose Newton solve converged) lowers the cost by at
            most this fraction.
    """

    R_v: float = 1e-2
    v_min: float = 0.05
    v_max: float | None = None
    dp_nodes: int = 400
    dp_resolution: float = 2.0
    dp_v_max: float = 4.0
    tolerance: float = 1e-6
    max_iterations: int = 100
    affine: bool = False
    alpha: float = 0.0
    beta: float = 0.1
    gamma: float = 0.1
    max_alternations: int = 100
    alternation_tolerance: float = 1e-8

    def __post_init__(self):
        def real(name, low=None, above=None):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"{name} must be a finite number, got {value!r}")
            if low is not None and value < low:
                raise InputError(f"{name} must be >= {low}, got {value}")
            if above is not None and not value > above:
                raise InputError(f"{name} must be > {above}, got {value}")

        real("R_v", low=0.0)
        real("v_min", low=0.0)
        if self.v_max is not None:
            if isinstance(self.v_max, bool) or not isinstance(self.v_max, (int, float)) or math.isnan(self.v_max):
                raise InputError(f"v_max must be a number or None, got {self.v_max!r}")
            if not self.v_max > self.v_min:
                raise InputError(f"v_max = {self.v_max} must exceed v_min = {self.v_min}")
        real("dp_resolution", above=0.0)
        real("dp_v_max", above=0.0)
        real("tolerance", above=0.0)
        real("alternation_tolerance", above=0.0)
        real("alpha", low=0.0)
        real("beta", low=0.0)
        real("gamma", low=0.0)
        for name, low in (("dp_nodes", 2), ("max_iterations", 1), ("max_alternations", 1)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
                raise InputError(f"{name} must be an integer >= {low}, got {value!r}")


@dataclass
class DPResult:
    """The answer of :func:`dp_warped_distance`.

    Fields: ``value`` the cost ``J`` (+ (37)) at the returned warp [s * units^2]; ``tracking``,
    ``time_warp``, ``output_warp`` its parts; ``w`` (K,) the warp at the reference's samples [s];
    ``M`` (p, p), ``z`` (p,) the output warp (identity and 0 without ``affine``); ``converged``,
    ``status`` (:class:`SolveStatus`), ``message``, ``iterations`` (Newton iterations, all rounds);
    ``projected_gradient`` the final projected gradient's largest entry [units^2];
    ``max_bound_violation`` of ``v_min h <= d <= v_max h`` [s] (0 by construction);
    ``dp_cost`` stage 1's coarse optimum.
    """

    value: float
    tracking: float
    time_warp: float
    output_warp: float
    w: np.ndarray
    M: np.ndarray
    z: np.ndarray
    converged: bool
    status: SolveStatus
    message: str
    iterations: int
    projected_gradient: float
    max_bound_violation: float
    dp_cost: float

    @property
    def feasible(self) -> bool:
        return self.max_bound_violation <= 1e-12 * max(1.0, float(self.w[-1]))


def trapezoid_weights(tau: np.ndarray) -> np.ndarray:
    """(K,) trapezoid weights ``q_j = (h_{j-1} + h_j) / 2`` on the samples ``tau`` (K,) [s]."""
    h = np.diff(tau)
    q = np.zeros(tau.size)
    q[:-1] += h / 2
    q[1:] += h / 2
    return q


# ----------------------------------------------------------------------------- compiled kernels
@njit(cache=True)
def _interp(tb, b, x, out_value, out_slope):  # pragma: no cover - compiled
    """``b`` (L, p) linearly interpolated at ``x`` (held beyond ``tb[-1]``), and its segment's slope."""
    L = tb.size
    p = b.shape[1]
    if x >= tb[L - 1]:
        for c in range(p):
            out_value[c] = b[L - 1, c]
            out_slope[c] = 0.0
        return
    if x <= tb[0]:
        k = 0
    else:
        k = np.searchsorted(tb, x, side="right") - 1
        if k > L - 2:
            k = L - 2
    h = tb[k + 1] - tb[k]
    t = (x - tb[k]) / h
    for c in range(p):
        s = (b[k + 1, c] - b[k, c]) / h
        out_slope[c] = s
        out_value[c] = b[k, c] + t * (b[k + 1, c] - b[k, c])


@njit(cache=True)
def _cost(w, tau, target, q, tb, b, R_v):  # pragma: no cover - compiled
    """``(tracking, time_warp)`` of ``J`` at the nodes ``w`` (K,)."""
    K = w.size
    p = b.shape[1]
    value = np.empty(p)
    slope = np.empty(p)
    tracking = 0.0
    for j in range(K):
        _interp(tb, b, w[j], value, slope)
        e2 = 0.0
        for c in range(p):
            e = value[c] - target[j, c]
            e2 += e * e
        tracking += q[j] * e2
    warp = 0.0
    for j in range(K - 1):
        h = tau[j + 1] - tau[j]
        v = (w[j + 1] - w[j]) / h
        warp += R_v * h * (v - 1.0) ** 2
    return tracking, warp


@njit(cache=True)
def _derivatives(w, tau, target, q, tb, b, R_v, g, Hd, Ho):  # pragma: no cover - compiled
    """Gradient ``g`` (K,) and tridiagonal Hessian (``Hd`` (K,), ``Ho`` (K-1,)) of ``J`` in ``w``."""
    K = w.size
    p = b.shape[1]
    value = np.empty(p)
    slope = np.empty(p)
    for j in range(K):
        _interp(tb, b, w[j], value, slope)
        gj = 0.0
        hj = 0.0
        for c in range(p):
            gj += (value[c] - target[j, c]) * slope[c]
            hj += slope[c] * slope[c]
        g[j] = 2.0 * q[j] * gj
        Hd[j] = 2.0 * q[j] * hj
    for j in range(K - 1):
        h = tau[j + 1] - tau[j]
        v = (w[j + 1] - w[j]) / h
        # d/dw_j of R_v h (v - 1)^2 = -2 R_v (v - 1); d/dw_{j+1} = +2 R_v (v - 1)
        g[j] -= 2.0 * R_v * (v - 1.0)
        g[j + 1] += 2.0 * R_v * (v - 1.0)
        Hd[j] += 2.0 * R_v / h
        Hd[j + 1] += 2.0 * R_v / h
        Ho[j] = -2.0 * R_v / h


@njit(cache=True)
def _dp(tau_n, Qn, target_n, grid_b, T_b, R_v, v_lo, v_hi):  # pragma: no cover - compiled
    """Stage 1: the DP of the module docstring; returns (the path's w at the nodes (M,), its cost)."""
    M = tau_n.size
    N = grid_b.shape[0]
    p = grid_b.shape[1]
    dw = T_b / (N - 1)
    inf = np.inf
    D = np.full(N, inf)
    Dn = np.empty(N)
    pred = np.zeros((M, N), dtype=np.int32)
    C = np.empty(N)
    for i in range(N):
        s = 0.0
        for c in range(p):
            e = grid_b[i, c] - target_n[0, c]
            s += e * e
        C[i] = s
    D[0] = Qn[0] * C[0]
    v_one = min(max(1.0, v_lo), v_hi)
    for m in range(1, M):
        H = tau_n[m] - tau_n[m - 1]
        di_lo = int(math.floor(v_lo * H / dw))
        di_hi = int(math.ceil(v_hi * H / dw))
        if di_hi < di_lo + 1:
            di_hi = di_lo + 1
        for i in range(N):
            s = 0.0
            for c in range(p):
                e = grid_b[i, c] - target_n[m, c]
                s += e * e
            C[i] = s
        for i2 in range(N - 1):
            best = inf
            arg = 0
            lo = i2 - di_hi
            if lo < 0:
                lo = 0
            hi = i2 - di_lo
            for i in range(lo, hi + 1):
                if D[i] < inf:
                    v = (i2 - i) * dw / H
                    cost = D[i] + R_v * H * (v - 1.0) ** 2
                    if cost < best:
                        best = cost
                        arg = i
            Dn[i2] = best + Qn[m] * C[i2]
            pred[m, i2] = arg
        # the top row: every w >= T_b (b holds still); from i, the best admissible slope
        best = inf
        arg = N - 1
        lo = N - 1 - di_hi
        if lo < 0:
            lo = 0
        for i in range(lo, N):
            if D[i] < inf:
                v_need = (T_b - i * dw) / H if i < N - 1 else 0.0
                v = min(max(v_one, v_need, v_lo), v_hi)
                cost = D[i] + R_v * H * (v - 1.0) ** 2
                if cost < best:
                    best = cost
                    arg = i
        Dn[N - 1] = best + Qn[m] * C[N - 1]
        pred[m, N - 1] = arg
        for i in range(N):
            D[i] = Dn[i]
    end = 0
    for i in range(1, N):
        if D[i] < D[end]:
            end = i
    total = D[end]
    idx = np.empty(M, dtype=np.int32)
    idx[M - 1] = end
    for m in range(M - 1, 0, -1):
        idx[m - 1] = pred[m, idx[m]]
    w = np.empty(M)
    for m in range(M):
        w[m] = idx[m] * dw
    # nodes on the top row continue past T_b at the slope closest to 1
    for m in range(1, M):
        if idx[m] == N - 1 and idx[m - 1] == N - 1:
            w[m] = w[m - 1] + (tau_n[m] - tau_n[m - 1]) * v_one
    return w, total


@njit(cache=True)
def _project(w, h, lo, hi):  # pragma: no cover - compiled
    """The warp with increments clipped to ``[lo_j, hi_j]`` (w_0 = 0 kept)."""
    K = w.size
    out = np.empty(K)
    out[0] = 0.0
    for j in range(K - 1):
        d = w[j + 1] - w[j]
        if d < lo[j]:
            d = lo[j]
        if d > hi[j]:
            d = hi[j]
        out[j + 1] = out[j] + d
    return out


@njit(cache=True)
def _newton(w0, tau, target, q, tb, b, R_v, lo, hi, tolerance, max_iterations):  # pragma: no cover - compiled
    """Stage 2: projected Newton in the increments (module docstring).

    Returns ``(w, tracking, time_warp, iterations, code, projected_gradient)``; code 0 converged,
    1 iteration limit, 2 stalled (no decrease along the projected arc), 3 a non-finite cost.
    """
    K = w0.size
    T = tau[K - 1]
    w = w0.copy()
    d = np.empty(K - 1)
    for j in range(K - 1):
        d[j] = w[j + 1] - w[j]
    g = np.empty(K)
    Hd = np.empty(K)
    Ho = np.zeros(max(K - 1, 1))
    G = np.empty(K - 1)
    held = np.zeros(K - 1, dtype=np.bool_)
    block = np.empty(K, dtype=np.int64)
    tr, wp = _cost(w, tau, target, q, tb, b, R_v)
    J = tr + wp
    if not math.isfinite(J):
        return w, tr, wp, 0, 3, np.inf
    scale = max(J, 1e-300) / T
    # blocks' reduced system
    gb = np.empty(K)
    Hbd = np.empty(K)
    Hbo = np.empty(K)
    cp = np.empty(K)
    dp_ = np.empty(K)
    dz = np.empty(K)
    dwv = np.empty(K)
    d_new = np.empty(K - 1)
    w_new = np.empty(K)
    pg = np.inf
    mu = 0.0
    for it in range(max_iterations):
        _derivatives(w, tau, target, q, tb, b, R_v, g, Hd, Ho)
        acc = 0.0
        for j in range(K - 2, -1, -1):
            acc += g[j + 1]
            G[j] = acc
        # projected gradient and the held set
        pg = 0.0
        for j in range(K - 1):
            eps = 1e-12 * (abs(lo[j]) + abs(d[j]) + 1e-300)
            at_lo = d[j] <= lo[j] + eps
            at_hi = d[j] >= hi[j] - eps
            held[j] = (at_lo and G[j] > 0.0) or (at_hi and G[j] < 0.0)
            if not held[j]:
                pg = max(pg, abs(G[j]))
        if pg <= tolerance * scale:
            return w, tr, wp, it, 0, pg
        # blocks: node 0 is in block 0 (fixed); a held increment ties node j+1 to node j
        nb = 0
        block[0] = 0
        for j in range(K - 1):
            if not held[j]:
                nb += 1
            block[j + 1] = nb
        # reduced gradient and tridiagonal Hessian over blocks 1..nb
        for k in range(nb + 1):
            gb[k] = 0.0
            Hbd[k] = 0.0
            Hbo[k] = 0.0
        for j in range(K):
            gb[block[j]] += g[j]
            Hbd[block[j]] += Hd[j]
        for j in range(K - 1):
            if block[j] == block[j + 1]:
                Hbd[block[j]] += 2.0 * Ho[j]
            else:
                Hbo[block[j]] = Ho[j]  # coupling of block[j] and block[j] + 1
        # Thomas algorithm on blocks 1..nb (block 0's offset is fixed at 0), with damping mu if needed
        ok = False
        for _attempt in range(8):
            ok = True
            for k in range(1, nb + 1):
                diag = Hbd[k] + mu * (1.0 + Hbd[k])
                if k > 1:
                    diag -= Hbo[k - 1] * cp[k - 1]
                if not diag > 1e-300 * (1.0 + abs(Hbd[k])):
                    ok = False
                    break
                cp[k] = Hbo[k] / diag if k < nb else 0.0
                rhs = -gb[k] - (Hbo[k - 1] * dp_[k - 1] if k > 1 else 0.0)
                dp_[k] = rhs / diag
            if ok:
                break
            mu = 1e-10 if mu == 0.0 else mu * 100.0
        if not ok:
            return w, tr, wp, it, 2, pg
        mu = mu * 0.1 if mu > 1e-10 else 0.0
        dz[0] = 0.0
        if nb >= 1:
            dz[nb] = dp_[nb]
            for k in range(nb - 1, 0, -1):
                dz[k] = dp_[k] - cp[k] * dz[k + 1]
        for j in range(K):
            dwv[j] = dz[block[j]]
        # projected backtracking along d + alpha (dw_{j+1} - dw_j)
        alpha = 1.0
        accepted = False
        J_new = J
        tr_new = tr
        wp_new = wp
        for _ls in range(40):
            w_new[0] = 0.0
            decrease = 0.0
            for j in range(K - 1):
                dj = d[j] if held[j] else d[j] + alpha * (dwv[j + 1] - dwv[j])
                if dj < lo[j]:
                    dj = lo[j]
                if dj > hi[j]:
                    dj = hi[j]
                d_new[j] = dj
                w_new[j + 1] = w_new[j] + dj
                decrease += G[j] * (dj - d[j])
            tr_new, wp_new = _cost(w_new, tau, target, q, tb, b, R_v)
            J_new = tr_new + wp_new
            if math.isfinite(J_new) and J_new <= J + 1e-4 * decrease and decrease <= 0.0:
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            return w, tr, wp, it + 1, 2, pg
        step = 0.0
        for j in range(K):
            step = max(step, abs(w_new[j] - w[j]))
        change = J - J_new
        for j in range(K - 1):
            d[j] = d_new[j]
        for j in range(K):
            w[j] = w_new[j]
        tr = tr_new
        wp = wp_new
        J = J_new
        if step <= tolerance * T and change <= tolerance * max(J, 1e-300):
            # recompute the projected gradient at the final point for the report
            _derivatives(w, tau, target, q, tb, b, R_v, g, Hd, Ho)
            acc = 0.0
            pg = 0.0
            for j in range(K - 2, -1, -1):
                acc += g[j + 1]
                eps = 1e-12 * (abs(lo[j]) + abs(d[j]) + 1e-300)
                if not ((d[j] <= lo[j] + eps and acc > 0.0) or (d[j] >= hi[j] - eps and acc < 0.0)):
                    pg = max(pg, abs(acc))
            return w, tr, wp, it + 1, 0, pg
    return w, tr, wp, max_iterations, 1, pg


# ----------------------------------------------------------------------------- python level
def _samples(name: str, values, times) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(values, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 2:
        raise DimensionError(f"{name}: samples must be (K,) or (K, p) with K >= 2, got shape {np.shape(values)}")
    t = np.asarray(times, dtype=float)
    if t.shape != (x.shape[0],):
        raise DimensionError(f"{name}: times has shape {t.shape}, expected ({x.shape[0]},)")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(t))):
        raise InputError(f"{name}: samples and times must be finite")
    if np.any(np.diff(t) <= 0):
        raise InputError(f"{name}: times must be strictly increasing")
    return np.ascontiguousarray(t - t[0]), np.ascontiguousarray(x)


def warp_cost(w, reference, signal, tau, t_b, R_v: float, M=None, z=None) -> tuple[float, float]:
    """``(tracking, time_warp)`` of ``J`` (module docstring) at the nodes ``w`` (K,) [s]; the output
    warp ``s(r) = M r + z`` if given (its (37) is not included)."""
    tau, a = _samples("reference", reference, tau)
    t_b, b = _samples("signal", signal, t_b)
    target = a if M is None else a @ np.asarray(M, float).T + (0.0 if z is None else np.asarray(z, float))
    tr, wp = _cost(np.asarray(w, float), tau, np.ascontiguousarray(target), trapezoid_weights(tau), t_b, b, R_v)
    return float(tr), float(wp)


def _fit_affine(Bw, a, q, settings: DPSettings) -> tuple[np.ndarray, np.ndarray]:
    """``(M, z)`` minimising ``sum_j q_j ||b(w_j) - M a_j - z||^2 + (37)`` given ``b(w_j)`` = Bw (K, p)."""
    K, p = a.shape
    A = np.hstack([a, np.ones((K, 1))])
    reg = np.diag(np.r_[np.full(p, settings.beta / p), settings.gamma])
    N = A.T @ (q[:, None] * A) + reg
    rhs = A.T @ (q[:, None] * Bw)  # (p+1, p): column c for output coordinate c
    rhs[:p, :] += (settings.beta / p) * np.eye(p)
    sol = np.linalg.lstsq(N, rhs, rcond=None)[0]
    M, z = sol[:p, :].T.copy(), sol[p, :].copy()
    if settings.alpha > 0:
        from scipy.optimize import minimize

        from workbench.warps.affine import AffineWarp

        warp = AffineWarp(dimension=p, alpha=settings.alpha, beta=settings.beta, gamma=settings.gamma)

        def f(c):
            Mc, zc = c[: p * p].reshape(p, p), c[p * p :]
            e = a @ Mc.T + zc - Bw
            value = float(np.sum(q * np.sum(e * e, axis=1)))
            grad_M = 2.0 * (q[:, None] * e).T @ a
            grad_z = 2.0 * (q @ e)
            try:
                r, gr = warp.regularizer(c)
            except InputError:
                return np.inf, np.zeros_like(c)
            return value + r, np.concatenate([grad_M.ravel(), grad_z]) + gr

        if abs(np.linalg.det(M)) < 1e-8:
            M = np.eye(p)
        res = minimize(f, np.concatenate([M.ravel(), z]), jac=True, method="L-BFGS-B")
        M, z = res.x[: p * p].reshape(p, p), res.x[p * p :]
    return M, z


def _output_warp_cost(M, z, settings: DPSettings) -> float:
    p = M.shape[0]
    value = settings.beta / p * float(np.sum((M - np.eye(p)) ** 2)) + settings.gamma * float(z @ z)
    if settings.alpha > 0:
        from workbench.warps.affine import conditioning_term

        value += settings.alpha * conditioning_term(M)[0]
    return value


def _dp_stage(tau, target, t_b, b, settings: DPSettings, v_hi_dp: float) -> tuple[np.ndarray, float]:
    K = tau.size
    stride = max(1, math.ceil(K / settings.dp_nodes))
    nodes = np.arange(0, K, stride)
    if nodes[-1] != K - 1:
        nodes = np.append(nodes, K - 1)
    tau_n = tau[nodes]
    N = max(3, math.ceil(settings.dp_resolution * nodes.size))
    T_b = float(t_b[-1])
    grid = np.linspace(0.0, T_b, N)
    grid_b = np.stack([np.interp(grid, t_b, b[:, c]) for c in range(b.shape[1])], axis=1)
    w_n, cost = _dp(
        tau_n,
        trapezoid_weights(tau_n),
        np.ascontiguousarray(target[nodes]),
        grid_b,
        T_b,
        settings.R_v,
        settings.v_min,
        v_hi_dp,
    )
    return np.interp(tau, tau_n, w_n), float(cost)


def _alternate(w0, M, z, tau, a, q, t_b, b, h, lo, hi, s: DPSettings, v_hi_dp):
    """The affine alternation from ``(w0, M, z)``: returns ``(tracking, time_warp, (37), w, M, z,
    iterations, code, projected_gradient, converged)``, the cost's parts at the returned point."""
    p = a.shape[1]
    target = np.ascontiguousarray(a @ M.T + z)
    w = w0
    if not (np.allclose(M, np.eye(p)) and not np.any(z)):
        w_dp, _ = _dp_stage(tau, target, t_b, b, s, v_hi_dp)
        w = _project(w_dp, h, lo, hi)
    iterations, code, pg = 0, 3, np.inf
    J_prev = np.inf
    for round_ in range(s.max_alternations):
        w, tr, wp, its, code, pg = _newton(w, tau, target, q, t_b, b, s.R_v, lo, hi, s.tolerance, s.max_iterations)
        iterations += int(its)
        ow = _output_warp_cost(M, z, s)
        J_now = tr + wp + ow
        if code == 0 and J_prev - J_now <= s.alternation_tolerance * max(J_now, 1e-300):
            return tr, wp, ow, w, M, z, iterations, code, pg, True
        J_prev = J_now
        Bw = np.stack([np.interp(w, t_b, b[:, c]) for c in range(p)], axis=1)
        M, z = _fit_affine(Bw, a, q, s)
        target = np.ascontiguousarray(a @ M.T + z)
        if round_ < 1:  # the fitted s may move the global basin: DP again, keep the better start
            w_dp = _project(_dp_stage(tau, target, t_b, b, s, v_hi_dp)[0], h, lo, hi)
            if sum(_cost(w_dp, tau, target, q, t_b, b, s.R_v)) < sum(_cost(w, tau, target, q, t_b, b, s.R_v)):
                w = w_dp
    tr, wp = _cost(w, tau, target, q, t_b, b, s.R_v)
    return tr, wp, _output_warp_cost(M, z, s), w, M, z, iterations, code, pg, False


def dp_warped_distance(
    reference, signal, tau=None, t_b=None, settings: DPSettings | None = None, **options
) -> DPResult:
    """``D_w(reference, signal)`` of (1)/(5) by DP + projected Newton (module docstring).

    ``reference`` (K,) or (K, p) at ``tau`` (K,) [s], ``signal`` (L,) or (L, p) at ``t_b`` (L,) [s]
    (None: uniform on [0, 1]); ``options`` override :class:`DPSettings`.  Low overhead: for 1-NN loops.
    """
    base = settings or DPSettings()
    if options:
        unknown = set(options) - set(DPSettings.__dataclass_fields__)
        if unknown:
            raise InputError(f"dp_warped_distance: unknown option(s) {sorted(unknown)}")
        base = DPSettings(**{**base.__dict__, **options})
    s = base
    ref = np.asarray(reference, dtype=float)
    sig = np.asarray(signal, dtype=float)
    tau, a = _samples("reference", ref, np.linspace(0.0, 1.0, ref.shape[0]) if tau is None else tau)
    t_b, b = _samples("signal", sig, np.linspace(0.0, 1.0, sig.shape[0]) if t_b is None else t_b)
    if a.shape[1] != b.shape[1]:
        raise DimensionError(f"reference has dimension {a.shape[1]} but signal has {b.shape[1]}")
    K, p = a.shape
    q = trapezoid_weights(tau)
    h = np.diff(tau)
    v_hi = np.inf if s.v_max is None else float(s.v_max)
    lo, hi = s.v_min * h, v_hi * h
    v_hi_dp = min(v_hi, max(s.dp_v_max, s.v_min * 1.5 + 1e-12))
    w0, dp_cost = _dp_stage(tau, a, t_b, b, s, v_hi_dp)
    w0 = _project(w0, h, lo, hi)
    args = (tau, a, q, t_b, b, h, lo, hi, s, v_hi_dp)
    if not s.affine:
        w, tr, wp, iterations, code, pg = _newton(w0, tau, a, q, t_b, b, s.R_v, lo, hi, s.tolerance, s.max_iterations)
        M, z, alternation_converged = np.eye(p), np.zeros(p), True
    else:
        # two starts of the alternation: the identity s, and s matching b's per-channel mean and spread
        spread = np.where(a.std(axis=0) > 0, b.std(axis=0) / np.where(a.std(axis=0) > 0, a.std(axis=0), 1.0), 1.0)
        matched = (np.diag(spread), b.mean(axis=0) - spread * a.mean(axis=0))
        best = None
        for M0, z0 in ((np.eye(p), np.zeros(p)), matched):
            answer = _alternate(w0, M0, z0, *args)
            if best is None or answer[0] + answer[1] + answer[2] < best[0] + best[1] + best[2]:
                best = answer
        assert best is not None
        tr, wp, _, w, M, z, iterations, code, pg, alternation_converged = best
    ow = _output_warp_cost(M, z, s) if s.affine else 0.0
    status = _STATUS[int(code)]
    if status is SolveStatus.CONVERGED and not alternation_converged:
        status = SolveStatus.MAX_ITERATIONS
    d = np.diff(w)
    violation = float(max(np.max(lo - d, initial=0.0), np.max(d - hi, initial=0.0)))
    messages = {
        SolveStatus.CONVERGED: "converged",
        SolveStatus.MAX_ITERATIONS: f"iteration limit ({s.max_iterations} Newton iterations"
        + (f", {s.max_alternations} alternations)" if s.affine else ")"),
        SolveStatus.STALLED: "no decrease along the projected Newton arc",
        SolveStatus.FAILED: "the cost is not finite",
    }
    message = f"{messages[status]}: projected gradient {pg:.2e}, {iterations} iterations"
    if violation > 1e-12 * max(1.0, float(w[-1])):
        status, message = SolveStatus.INFEASIBLE, f"the warp violates its rate bounds by {violation:.2e} s"
    return DPResult(
        value=float(tr + wp + ow),
        tracking=float(tr),
        time_warp=float(wp),
        output_warp=float(ow),
        w=w,
        M=M,
        z=z,
        converged=status is SolveStatus.CONVERGED,
        status=status,
        message=message,
        iterations=iterations,
        projected_gradient=float(pg),
        max_bound_violation=violation,
        dp_cost=dp_cost,
    )
