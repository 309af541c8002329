"""Compiled (numba) kernels of the marionette's inverse dynamics and its exact Jacobians.

The same formulas as the numpy reference in :mod:`workbench.marionette.system` (see its module
docstring), written as loops over the 10 points, 9 rods and 4 strings so that numba can
compile them: one knot costs a few microseconds instead of ~100 us of numpy call
overhead.  ``tests/test_marionette.py`` checks kernel against reference.

Coordinates: ``q = (base x, base z, theta (9,))``; internally the absolute rod angles
``phi = T theta``.  Shapes of the constant arrays: ``A`` (10, 9) 0/1 "rod r is on the path
to point k", ``T`` (9, 9), ``W`` (9, 9) mass below both rods, ``m`` (10,), ``d`` (9, 2) rod
vectors, ``ks``/``js`` (4,) string point / end indices, ``l2`` (4,) squared rest lengths.

:data:`AVAILABLE` is False when numba cannot be imported; callers then use the numpy path.
"""

from __future__ import annotations

import numpy as np

try:  # numba is optional: without it the numpy reference implementation is used
    from numba import njit

    AVAILABLE = True
except ImportError:  # pragma: no cover - exercised only where numba is absent
    AVAILABLE = False

    def njit(*args, **kwargs):  # type: ignore[no-redef]
        def wrap(fn):
            return fn

        return wrap


__all__ = ["AVAILABLE", "residual_kernel", "residual_batch_kernel", "explicit_kernel", "residual_curvature_kernel"]


@njit(cache=True, fastmath=False)
def _core(q, nu, p, a, A, T, W, m, d, g, mu, ks, js, k1, k2, l2, want_jac, R, R_x, M):
    """Fill ``R`` (11,), and if ``want_jac`` ``R_x`` (11, 30), and always ``M`` (11, 11)."""
    nr = 9
    npt = 10
    phi = np.zeros(nr)
    om = np.zeros(nr)
    al = np.zeros(nr)
    for r in range(nr):
        for s in range(nr):
            if T[r, s] != 0.0:
                phi[r] += q[2 + s]
                om[r] += nu[2 + s]
                al[r] += a[2 + s]
    E = np.empty((nr, 2))
    JE = np.empty((nr, 2))
    for r in range(nr):
        c = np.cos(phi[r])
        s_ = np.sin(phi[r])
        dx = d[r, 0]
        dz = d[r, 1]
        E[r, 0] = c * dx + s_ * dz
        E[r, 1] = c * dz - s_ * dx
        JE[r, 0] = E[r, 1]
        JE[r, 1] = -E[r, 0]
    # point accelerations, positions, and forces w_k = m_k (acc_k - g) + string gradient
    w = np.zeros((npt, 2))
    rho = np.zeros((npt, 2))
    for k in range(npt):
        ax = a[0]
        az = a[1]
        px = q[0]
        pz = q[1]
        for r in range(nr):
            if A[k, r] != 0.0:
                ax += JE[r, 0] * al[r] - E[r, 0] * om[r] * om[r]
                az += JE[r, 1] * al[r] - E[r, 1] * om[r] * om[r]
                px += E[r, 0]
                pz += E[r, 1]
        w[k, 0] = m[k] * (ax - g[0])
        w[k, 1] = m[k] * (az - g[1])
        rho[k, 0] = px
        rho[k, 1] = pz
    ns = ks.shape[0]
    H = np.zeros((ns, 2, 2))
    for i in range(ns):
        k = ks[i]
        j = js[i]
        dx = rho[k, 0] - p[2 * j]
        dz = rho[k, 1] - p[2 * j + 1]
        s = 2.0 * k2 * k1 * np.exp(k2 * (dx * dx + dz * dz - l2[i]))
        w[k, 0] += s * dx
        w[k, 1] += s * dz
        c2 = 2.0 * k2 * s
        H[i, 0, 0] = s + c2 * dx * dx
        H[i, 0, 1] = c2 * dx * dz
        H[i, 1, 0] = c2 * dx * dz
        H[i, 1, 1] = s + c2 * dz * dz
    Wsum = np.zeros((nr, 2))
    for r in range(nr):
        for k in range(npt):
            if A[k, r] != 0.0:
                Wsum[r, 0] += w[k, 0]
                Wsum[r, 1] += w[k, 1]
    Rphi = np.zeros(11)
    for k in range(npt):
        Rphi[0] += w[k, 0]
        Rphi[1] += w[k, 1]
    for r in range(nr):
        Rphi[2 + r] = JE[r, 0] * Wsum[r, 0] + JE[r, 1] * Wsum[r, 1]
    # R = Tb^T Rphi + mu nu
    R[0] = Rphi[0] + mu * nu[0]
    R[1] = Rphi[1] + mu * nu[1]
    for s in range(nr):
        acc = 0.0
        for r in range(nr):
            if T[r, s] != 0.0:
                acc += Rphi[2 + r]
        R[2 + s] = acc + mu * nu[2 + s]
    # mass matrix in phi coordinates, then M = Tb^T Mphi Tb
    Mphi = np.zeros((11, 11))
    mtot = 0.0
    for k in range(npt):
        mtot += m[k]
    Mphi[0, 0] = mtot
    Mphi[1, 1] = mtot
    for r in range(nr):
        Mphi[0, 2 + r] = W[r, r] * JE[r, 0]
        Mphi[1, 2 + r] = W[r, r] * JE[r, 1]
        Mphi[2 + r, 0] = Mphi[0, 2 + r]
        Mphi[2 + r, 1] = Mphi[1, 2 + r]
        for t in range(nr):
            Mphi[2 + r, 2 + t] = W[r, t] * (E[r, 0] * E[t, 0] + E[r, 1] * E[t, 1])
    _congruence(Mphi, T, M)
    if not want_jac:
        return
    # stiffness d Rphi / d(base, phi)
    V = np.empty((nr, 2))
    for t in range(nr):
        V[t, 0] = -E[t, 0] * al[t] - JE[t, 0] * om[t] * om[t]
        V[t, 1] = -E[t, 1] * al[t] - JE[t, 1] * om[t] * om[t]
    G = np.zeros((ns, nr, 2))  # (J e_t)^T H_i
    for i in range(ns):
        for t in range(nr):
            G[i, t, 0] = JE[t, 0] * H[i, 0, 0] + JE[t, 1] * H[i, 1, 0]
            G[i, t, 1] = JE[t, 0] * H[i, 0, 1] + JE[t, 1] * H[i, 1, 1]
    Kq = np.zeros((11, 11))
    for i in range(ns):
        for x_ in range(2):
            for y_ in range(2):
                Kq[x_, y_] += H[i, x_, y_]
    for t in range(nr):
        sgx = 0.0
        sgz = 0.0
        for i in range(ns):
            if A[ks[i], t] != 0.0:
                sgx += G[i, t, 0]
                sgz += G[i, t, 1]
        Kq[0, 2 + t] = W[t, t] * V[t, 0] + sgx
        Kq[1, 2 + t] = W[t, t] * V[t, 1] + sgz
        Kq[2 + t, 0] = sgx
        Kq[2 + t, 1] = sgz
    for r in range(nr):
        for t in range(nr):
            val = W[r, t] * (JE[r, 0] * V[t, 0] + JE[r, 1] * V[t, 1])
            for i in range(ns):
                if A[ks[i], r] != 0.0 and A[ks[i], t] != 0.0:
                    val += G[i, t, 0] * JE[r, 0] + G[i, t, 1] * JE[r, 1]
            Kq[2 + r, 2 + t] = val
        Kq[2 + r, 2 + r] -= E[r, 0] * Wsum[r, 0] + E[r, 1] * Wsum[r, 1]
    # d Rphi / d(base velocity, omega): centripetal terms only
    Kv = np.zeros((11, 11))
    for t in range(nr):
        Kv[0, 2 + t] = -2.0 * W[t, t] * om[t] * E[t, 0]
        Kv[1, 2 + t] = -2.0 * W[t, t] * om[t] * E[t, 1]
        for r in range(nr):
            Kv[2 + r, 2 + t] = -2.0 * om[t] * W[r, t] * (JE[r, 0] * E[t, 0] + JE[r, 1] * E[t, 1])
    Cq = np.empty((11, 11))
    Cv = np.empty((11, 11))
    _congruence(Kq, T, Cq)
    _congruence(Kv, T, Cv)
    for i in range(11):
        for j in range(11):
            R_x[i, j] = Cq[i, j]
            R_x[i, 11 + j] = Cv[i, j]
        R_x[i, 11 + i] += mu
        for j in range(8):
            R_x[i, 22 + j] = 0.0
    # d Rphi / dp_j = -(H_i on the base, a_i[r] G_i[r] on rod r), then rows through Tb^T
    for i in range(ns):
        j = js[i]
        Kp = np.zeros((11, 2))
        for y_ in range(2):
            Kp[0, y_] = -H[i, 0, y_]
            Kp[1, y_] = -H[i, 1, y_]
            for r in range(nr):
                if A[ks[i], r] != 0.0:
                    Kp[2 + r, y_] = -G[i, r, y_]
        for y_ in range(2):
            R_x[0, 22 + 2 * j + y_] += Kp[0, y_]
            R_x[1, 22 + 2 * j + y_] += Kp[1, y_]
            for s in range(nr):
                acc = 0.0
                for r in range(nr):
                    if T[r, s] != 0.0:
                        acc += Kp[2 + r, y_]
                R_x[2 + s, 22 + 2 * j + y_] += acc


@njit(cache=True)
def _congruence(K, T, out):
    """``out = Tb^T K Tb`` with ``Tb = blockdiag(I2, T)`` (T is 0/1)."""
    nr = T.shape[0]
    tmp = np.empty((11, 11))
    for i in range(11):  # tmp = K Tb
        tmp[i, 0] = K[i, 0]
        tmp[i, 1] = K[i, 1]
        for s in range(nr):
            acc = 0.0
            for r in range(nr):
                if T[r, s] != 0.0:
                    acc += K[i, 2 + r]
            tmp[i, 2 + s] = acc
    for j in range(11):  # out = Tb^T tmp
        out[0, j] = tmp[0, j]
        out[1, j] = tmp[1, j]
        for s in range(nr):
            acc = 0.0
            for r in range(nr):
                if T[r, s] != 0.0:
                    acc += tmp[2 + r, j]
            out[2 + s, j] = acc


@njit(cache=True)
def residual_kernel(x, a, A, T, W, m, d, g, mu, ks, js, k1, k2, l2):
    """``(R (11,), R_x (11, 30), M (11, 11))`` at state ``x`` (30,) and accelerations ``a`` (11,)."""
    R = np.empty(11)
    R_x = np.empty((11, 30))
    M = np.empty((11, 11))
    _core(x[:11], x[11:22], x[22:], a, A, T, W, m, d, g, mu, ks, js, k1, k2, l2, True, R, R_x, M)
    return R, R_x, M


@njit(cache=True)
def residual_batch_kernel(X, Fs, want_jac, A, T, W, m, d, g, mu, ks, js, k1, k2, l2):
    """``(R (N, 11), blocks (N, 11, 41))``: :func:`residual_kernel` at every point in one compiled loop, each
    block ``[R_x | M]`` (the Jacobian over ``(x (30), F (11))``; ``R`` is affine in ``F`` with ``R_F = M``),
    or ``blocks`` of shape (0, 11, 41) when not ``want_jac`` (``R_x`` not formed)."""
    N = X.shape[0]
    R_all = np.empty((N, 11))
    blocks = np.empty((N if want_jac else 0, 11, 41))
    R = np.empty(11)
    R_x = np.empty((11, 30))
    M = np.empty((11, 11))
    for p in range(N):
        x = X[p]
        _core(x[:11], x[11:22], x[22:], Fs[p], A, T, W, m, d, g, mu, ks, js, k1, k2, l2, want_jac, R, R_x, M)
        R_all[p] = R
        if want_jac:
            blocks[p, :, :30] = R_x
            blocks[p, :, 30:] = M
    return R_all, blocks


@njit(cache=True)
def explicit_kernel(x, A, T, W, m, d, g, mu, ks, js, k1, k2, l2, want_jac):
    """``(a (11,), F_x (11, 30))``: accelerations ``a = -M^{-1} R(x, 0)`` and ``da/dx = -M^{-1} R_x(x, a)``."""
    R = np.empty(11)
    R_x = np.empty((11, 30))
    M = np.empty((11, 11))
    zero = np.zeros(11)
    _core(x[:11], x[11:22], x[22:], zero, A, T, W, m, d, g, mu, ks, js, k1, k2, l2, False, R, R_x, M)
    acc = -np.linalg.solve(M, R)
    if not want_jac:
        return acc, R_x
    _core(x[:11], x[11:22], x[22:], acc, A, T, W, m, d, g, mu, ks, js, k1, k2, l2, True, R, R_x, M)
    return acc, -np.linalg.solve(M, R_x)


@njit(cache=True)
def _contract(lam, K, out):
    """``out = lam^T K`` for ``K`` (11, w)."""
    for c in range(K.shape[1]):
        acc = 0.0
        for i in range(11):
            acc += lam[i] * K[i, c]
        out[c] = acc


@njit(cache=True)
def residual_curvature_kernel(X, Fs, Lam, A, T, W, m, d, g, mu, ks, js, k1, k2, l2):
    """``(N, 41, 41)``: per point ``p`` the Hessian of ``Lam[p]^T R(x, F)`` over ``(x (30), F (11))``.

    ``R`` is affine in ``F`` with ``R_F = M(q)``, so the ``F``-``F`` block is zero and the ``x``-``F``
    block is ``d(Lam^T M)/dx``; the ``x``-``x`` block is ``d(Lam^T R_x)/dx``.  Both come from forward
    differences of the exact Jacobians ``R_x`` and ``M``, 31 evaluations of the inverse dynamics per point
    (central ones took 60: the kernel was a third of an iteration of the puppet's exact-curvature solve,
    0.36 s against 0.19 s per 640 points, measured).  Steps ``1e-5 (1 + |x_j|)`` in ``nu`` and
    ``3e-7 (1 + |x_j|)`` in ``q`` and the handles, chosen by a scan against CasADi's exact Hessian (the
    truncation ``O(step)`` against the roundoff ``eps |R_x| / step``; 1e-7 and 1e-6 in ``q`` were worse):
    at most 7.2e-5 of a row's largest entry (central: 2.7e-6; ``tests/test_casadi_program.py``).
    The ``x``-``x`` block is symmetrised.  ``X`` (N, 30), ``Fs`` (N, 11) and ``Lam`` (N, 11); points with
    ``Lam[p] = 0`` are left zero.
    """
    N = X.shape[0]
    out = np.zeros((N, 41, 41))
    R = np.empty(11)
    R_x = np.empty((11, 30))
    M = np.empty((11, 11))
    base_x = np.empty(30)
    base_F = np.empty(11)
    now_x = np.empty(30)
    now_F = np.empty(11)
    for p in range(N):
        nonzero = False
        for i in range(11):
            if Lam[p, i] != 0.0:
                nonzero = True
        if not nonzero:
            continue
        xp = X[p].copy()
        _core(xp[:11], xp[11:22], xp[22:], Fs[p], A, T, W, m, d, g, mu, ks, js, k1, k2, l2, True, R, R_x, M)
        _contract(Lam[p], R_x, base_x)
        _contract(Lam[p], M, base_F)
        for j in range(30):
            step = (1e-5 if 11 <= j < 22 else 3e-7) * (1.0 + abs(X[p, j]))
            xp[j] = X[p, j] + step
            step = xp[j] - X[p, j]  # the step as represented, so the quotient has no representation error
            _core(xp[:11], xp[11:22], xp[22:], Fs[p], A, T, W, m, d, g, mu, ks, js, k1, k2, l2, True, R, R_x, M)
            _contract(Lam[p], R_x, now_x)
            _contract(Lam[p], M, now_F)
            out[p, :30, j] = (now_x - base_x) / step
            out[p, 30:, j] = (now_F - base_F) / step
            xp[j] = X[p, j]
        for a_ in range(30):
            for b_ in range(a_ + 1, 30):
                value = 0.5 * (out[p, a_, b_] + out[p, b_, a_])
                out[p, a_, b_] = value
                out[p, b_, a_] = value
            for c in range(11):
                out[p, a_, 30 + c] = out[p, 30 + c, a_]
    return out
