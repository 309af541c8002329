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


@njit(cache=True)
def _rods(q, nu, a, T, d):
    """``(phi, om, al, E, JE)``: the absolute angles, rates and accelerations ``phi = T theta``, ``om``, ``al`` (9,)
    from ``q``, ``nu`` and ``a`` (11,), and the rotated rod vectors ``E`` (9, 2) with ``JE = dE/dphi`` (``E``
    turned by -90 degrees)."""
    nr = T.shape[0]
    phi = np.zeros(nr)
    om = np.zeros(nr)
    al = np.zeros(nr)
    E = np.empty((nr, 2))
    JE = np.empty((nr, 2))
    for r in range(nr):
        for s in range(nr):
            if T[r, s] != 0.0:
                phi[r] += q[2 + s]
                om[r] += nu[2 + s]
                al[r] += a[2 + s]
    for r in range(nr):
        c = np.cos(phi[r])
        s_ = np.sin(phi[r])
        E[r, 0] = c * d[r, 0] + s_ * d[r, 1]
        E[r, 1] = c * d[r, 1] - s_ * d[r, 0]
        JE[r, 0] = E[r, 1]
        JE[r, 1] = -E[r, 0]
    return phi, om, al, E, JE


@njit(cache=True, fastmath=False)
def _core(q, nu, p, a, A, T, W, m, d, g, mu, ks, js, k1, k2, l2, want_jac, R, R_x, M):
    """Fill ``R`` (11,), and if ``want_jac`` ``R_x`` (11, 30), and always ``M`` (11, 11)."""
    nr = 9
    npt = 10
    phi, om, al, E, JE = _rods(q, nu, a, T, d)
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
def _t3(c2, c3, D, a0, a1, b0, b1, c0, c1):
    """The string potential's third derivative ``V3(a, b, c)`` at ``D = rho_k - p_j`` (see
    :func:`residual_curvature_kernel`): ``c2 [(D.c)(a.b) + (D.a)(b.c) + (D.b)(a.c)] + c3 (D.a)(D.b)(D.c)``."""
    Da = D[0] * a0 + D[1] * a1
    Db = D[0] * b0 + D[1] * b1
    Dc = D[0] * c0 + D[1] * c1
    return c2 * (Dc * (a0 * b0 + a1 * b1) + Da * (b0 * c0 + b1 * c1) + Db * (a0 * c0 + a1 * c1)) + c3 * Da * Db * Dc


@njit(cache=True)
def _curvature_point(x, a, lam, A, T, W, m, d, g, ks, js, k1, k2, l2, H, out):
    """``out`` (41, 41) = the Hessian of ``lam^T R(x, a)`` over ``(x (30), a (11))`` (:func:`residual_curvature_kernel`
    derives it); ``H`` (41, 41) is scratch, overwritten."""
    nr = 9
    npt = 10
    q = x[:11]
    nu = x[11:22]
    p = x[22:]
    phi, om, al, E, JE = _rods(q, nu, a, T, d)
    lr = np.zeros(nr)  # lambda_phi = T lambda_theta
    for r in range(nr):
        for s in range(nr):
            if T[r, s] != 0.0:
                lr[r] += lam[2 + s]
    rho = np.zeros((npt, 2))
    acc = np.zeros((npt, 2))  # acc_k - g
    psi = np.zeros((npt, 2))  # psi_k = J_k lambda_phi
    for k in range(npt):
        rho[k, 0] = q[0]
        rho[k, 1] = q[1]
        acc[k, 0] = a[0] - g[0]
        acc[k, 1] = a[1] - g[1]
        psi[k, 0] = lam[0]
        psi[k, 1] = lam[1]
        for r in range(nr):
            if A[k, r] != 0.0:
                rho[k, 0] += E[r, 0]
                rho[k, 1] += E[r, 1]
                acc[k, 0] += JE[r, 0] * al[r] - E[r, 0] * om[r] * om[r]
                acc[k, 1] += JE[r, 1] * al[r] - E[r, 1] * om[r] * om[r]
                psi[k, 0] += lr[r] * JE[r, 0]
                psi[k, 1] += lr[r] * JE[r, 1]
    Mpsi = np.zeros((nr, 2))  # sums over the points below rod r of m_k psi_k and of m_k (acc_k - g)
    Macc = np.zeros((nr, 2))
    for r in range(nr):
        for k in range(npt):
            if A[k, r] != 0.0:
                Mpsi[r, 0] += m[k] * psi[k, 0]
                Mpsi[r, 1] += m[k] * psi[k, 1]
                Macc[r, 0] += m[k] * acc[k, 0]
                Macc[r, 1] += m[k] * acc[k, 1]
    V = np.empty((nr, 2))  # d acc_k / d phi_r
    U = np.empty((nr, 2))  # d^2 acc_k / d phi_r^2
    for r in range(nr):
        o2 = om[r] * om[r]
        V[r, 0] = -E[r, 0] * al[r] - JE[r, 0] * o2
        V[r, 1] = -E[r, 1] * al[r] - JE[r, 1] * o2
        U[r, 0] = -JE[r, 0] * al[r] + E[r, 0] * o2
        U[r, 1] = -JE[r, 1] * al[r] + E[r, 1] * o2
    # In phi coordinates, the upper triangle: y = (base, phi) 0-10, omega 11-21, handles 22-29, alpha 30-40.
    for i in range(41):
        for j in range(41):
            H[i, j] = 0.0
    for r in range(nr):  # the masses' term sum_k m_k (acc_k - g) . psi_k
        for t in range(nr):
            if W[r, t] != 0.0:
                H[2 + r, 2 + t] -= W[r, t] * (
                    lr[t] * (V[r, 0] * E[t, 0] + V[r, 1] * E[t, 1]) + lr[r] * (V[t, 0] * E[r, 0] + V[t, 1] * E[r, 1])
                )
                H[2 + r, 13 + t] += 2.0 * W[r, t] * lr[r] * om[t] * (E[t, 0] * E[r, 0] + E[t, 1] * E[r, 1])
                H[2 + r, 32 + t] -= W[r, t] * lr[r] * (JE[t, 0] * E[r, 0] + JE[t, 1] * E[r, 1])
        H[2 + r, 2 + r] += (
            Mpsi[r, 0] * U[r, 0] + Mpsi[r, 1] * U[r, 1] - lr[r] * (JE[r, 0] * Macc[r, 0] + JE[r, 1] * Macc[r, 1])
        )
        H[2 + r, 13 + r] -= 2.0 * om[r] * (Mpsi[r, 0] * JE[r, 0] + Mpsi[r, 1] * JE[r, 1])
        H[13 + r, 13 + r] -= 2.0 * (Mpsi[r, 0] * E[r, 0] + Mpsi[r, 1] * E[r, 1])
        H[2 + r, 32 + r] -= Mpsi[r, 0] * E[r, 0] + Mpsi[r, 1] * E[r, 1]
        H[2 + r, 30] -= W[r, r] * lr[r] * E[r, 0]
        H[2 + r, 31] -= W[r, r] * lr[r] * E[r, 1]
    G = np.zeros((11, 2))  # d rho_k / d y_u
    dpsi = np.zeros((11, 2))  # d psi_k / d y_u
    D = np.empty(2)
    for i in range(ks.shape[0]):  # the strings' term f_i(rho_k - p_j) . psi_k
        k = ks[i]
        j = js[i]
        D[0] = rho[k, 0] - p[2 * j]
        D[1] = rho[k, 1] - p[2 * j + 1]
        s = 2.0 * k2 * k1 * np.exp(k2 * (D[0] * D[0] + D[1] * D[1] - l2[i]))
        c2 = 2.0 * k2 * s
        c3 = 2.0 * k2 * c2
        f0 = s * D[0]
        f1 = s * D[1]
        h00 = s + c2 * D[0] * D[0]
        h01 = c2 * D[0] * D[1]
        h11 = s + c2 * D[1] * D[1]
        ps0 = psi[k, 0]
        ps1 = psi[k, 1]
        for u in range(11):
            G[u, 0] = 0.0
            G[u, 1] = 0.0
            dpsi[u, 0] = 0.0
            dpsi[u, 1] = 0.0
        G[0, 0] = 1.0
        G[1, 1] = 1.0
        for r in range(nr):
            if A[k, r] != 0.0:
                G[2 + r, 0] = JE[r, 0]
                G[2 + r, 1] = JE[r, 1]
                dpsi[2 + r, 0] = -lr[r] * E[r, 0]
                dpsi[2 + r, 1] = -lr[r] * E[r, 1]
        for u in range(11):
            if u >= 2 and A[k, u - 2] == 0.0:  # a rod off k's path moves neither rho_k nor psi_k
                continue
            HG0 = h00 * G[u, 0] + h01 * G[u, 1]
            HG1 = h01 * G[u, 0] + h11 * G[u, 1]
            for w in range(u, 11):
                if w >= 2 and A[k, w - 2] == 0.0:
                    continue
                HGw0 = h00 * G[w, 0] + h01 * G[w, 1]
                HGw1 = h01 * G[w, 0] + h11 * G[w, 1]
                H[u, w] += (
                    _t3(c2, c3, D, G[u, 0], G[u, 1], G[w, 0], G[w, 1], ps0, ps1)
                    + HG0 * dpsi[w, 0]
                    + HG1 * dpsi[w, 1]
                    + HGw0 * dpsi[u, 0]
                    + HGw1 * dpsi[u, 1]
                )
            if u >= 2:  # rho_k's and psi_k's own second derivatives along phi_r: -E_r and -lambda_r JE_r
                r = u - 2
                H[u, u] -= (h00 * E[r, 0] + h01 * E[r, 1]) * ps0 + (h01 * E[r, 0] + h11 * E[r, 1]) * ps1
                H[u, u] -= lr[r] * (f0 * JE[r, 0] + f1 * JE[r, 1])
            for b in range(2):
                e0 = 1.0 - b
                e1 = float(b)
                H[u, 22 + 2 * j + b] -= _t3(c2, c3, D, G[u, 0], G[u, 1], e0, e1, ps0, ps1) + (
                    (h00 * e0 + h01 * e1) * dpsi[u, 0] + (h01 * e0 + h11 * e1) * dpsi[u, 1]
                )
        for a_ in range(2):
            for b in range(a_, 2):
                H[22 + 2 * j + a_, 22 + 2 * j + b] += _t3(c2, c3, D, 1.0 - a_, float(a_), 1.0 - b, float(b), ps0, ps1)
    for i in range(41):
        for j in range(i + 1, 41):
            H[j, i] = H[i, j]
    # Back to theta coordinates: out = B^T H B with B = blockdiag(Tb, Tb, I8, Tb), Tb = blockdiag(I2, T), T 0/1.
    for i in range(41):  # out = H B
        for j in range(41):
            out[i, j] = H[i, j]
        for o in (0, 11, 30):
            for s in range(nr):
                total = 0.0
                for r in range(nr):
                    if T[r, s] != 0.0:
                        total += H[i, o + 2 + r]
                out[i, o + 2 + s] = total
    for i in range(41):
        for j in range(41):
            H[i, j] = out[i, j]
    for j in range(41):  # out = B^T (H B)
        for o in (0, 11, 30):
            for s in range(nr):
                total = 0.0
                for r in range(nr):
                    if T[r, s] != 0.0:
                        total += H[o + 2 + r, j]
                out[o + 2 + s, j] = total


@njit(cache=True)
def residual_curvature_kernel(X, Fs, Lam, A, T, W, m, d, g, mu, ks, js, k1, k2, l2):
    """``(N, 41, 41)``: per point ``p`` the Hessian of ``Lam[p]^T R(x, F)`` over ``(x (30), F (11))``, in closed form.

    In the absolute angles (``phi = T theta``, ``omega = T nu_theta``, ``alpha = T F_theta``; the base's entries as
    they are) the residual is the generalized force of the points' forces ``w_k``: ``R_phi = sum_k J_k^T w_k``, with
    ``J_k = d rho_k / d(base, phi)`` (2, 11), ``rho_k = base + sum_{r on k's path} E_r(phi_r)``, ``E_r`` rod ``r``'s
    vector rotated by ``phi_r``, ``dE_r/dphi_r = JE_r`` and ``dJE_r/dphi_r = -E_r``.  ``w_k = m_k (acc_k - g) + f_k``
    with ``acc_k = a_base + sum_r (JE_r alpha_r - E_r omega_r^2)`` and ``f_k`` the sum over the strings at point ``k``
    of ``s_i D_i`` (``D_i = rho_k - p_j``, ``s_i = 2 k1 k2 exp(k2 (|D_i|^2 - l_i^2))``: ``f = grad V`` of ``V = k1
    exp(k2 (|D|^2 - l^2))``).  With ``lambda_phi = Tb lambda`` (``R = Tb^T R_phi + mu nu``, ``Tb = blockdiag(I2, T)``)
    the contracted residual is the virtual work of the forces along ``psi_k = J_k lambda_phi``::

        lambda^T R = sum_k (m_k (acc_k - g) + f_k) . psi_k + mu lambda . nu,
        psi_k = lambda_base + sum_{r on k's path} lambda_phi,r JE_r.

    ``psi_k`` reads ``phi`` only, rod by rod (``d psi_k / d phi_r = -lambda_r E_r``, ``d^2 psi_k / d phi_r^2 =
    -lambda_r JE_r``), and the mu term is linear.  With ``W_rt`` the mass below both rods, ``MPsi_r`` the sum over the
    points below rod ``r`` of ``m_k psi_k``, and ``MAcc_r`` likewise of ``m_k (acc_k - g)``, the second derivatives:

    * the masses' term: ``phi_r phi_t``: ``-W_rt (lambda_t V_r . E_t + lambda_r V_t . E_r)``, plus on the diagonal
      ``MPsi_r . U_r - lambda_r JE_r . MAcc_r``, with ``V_r = d acc / d phi_r = -E_r alpha_r - JE_r omega_r^2`` and
      ``U_r = dV_r / d phi_r = -JE_r alpha_r + E_r omega_r^2``; ``phi_r omega_t``: ``2 W_rt lambda_r omega_t E_t .
      E_r``, plus ``-2 omega_r MPsi_r . JE_r`` when ``r = t``; ``omega_r omega_r``: ``-2 MPsi_r . E_r``;
      ``phi_r alpha_t``: ``-W_rt lambda_r JE_t . E_r``, plus ``-MPsi_r . E_r`` when ``r = t``; ``phi_r a_base``:
      ``-W_rr lambda_r E_r``.  ``acc`` is linear in ``alpha`` and ``psi`` does not read it: no ``alpha alpha`` block.
    * each string ``i`` at point ``k`` on handle ``j``, over ``y = (base, phi)`` with ``G_u = d rho_k / d y_u`` (``e_c``
      for the base, ``JE_r`` for a rod on the path) and ``H_i = grad^2 V = s I + c2 D D^T``: ``y_u y_w``: ``V3(G_u,
      G_w, psi_k) + (H_i G_u) . dpsi_w + (H_i G_w) . dpsi_u``, plus on a rod's diagonal ``-(H_i E_r) . psi_k -
      lambda_r f_i . JE_r``; ``y_u p_j``: ``-V3(G_u, e, psi_k) - (H_i e) . dpsi_u``; ``p_j p_j``: ``V3(e, e', psi_k)``.
      ``V3(a, b, c) = c2 [(D.c)(a.b) + (D.a)(b.c) + (D.b)(a.c)] + c3 (D.a)(D.b)(D.c)`` is ``V``'s third derivative
      (``c2 = 2 k2 s``, ``c3 = 2 k2 c2``; :func:`_t3`).

    The Hessian is then carried to ``theta`` by the congruence ``B^T H B``, ``B = blockdiag(Tb, Tb, I8, Tb)`` (the
    map is linear).  ``R`` is affine in ``F`` (``R_F = M(q)``), so the ``F``-``F`` block is zero.  Against CasADi's
    exact Hessian of the symbolic port (:mod:`workbench.marionette.symbolic`) it agrees to roundoff, within 2e-15 of
    each row's largest entry (``tests/test_casadi_program.py``).  The forward differences of the exact Jacobians it
    replaced (31 evaluations of the inverse dynamics a point) were 7.2e-5 off and took 9.0 s of a 62 s default-mesh
    stage of the puppet.  ``X`` (N, 30), ``Fs`` (N, 11) and ``Lam`` (N, 11); points with ``Lam[p] = 0`` are left
    zero.  ``mu`` is unused (the damping is linear in ``nu``), kept for the kernels' common signature.
    """
    N = X.shape[0]
    out = np.zeros((N, 41, 41))
    scratch = np.empty((41, 41))
    for p in range(N):
        nonzero = False
        for i in range(11):
            if Lam[p, i] != 0.0:
                nonzero = True
        if nonzero:
            _curvature_point(X[p], Fs[p], Lam[p], A, T, W, m, d, g, ks, js, k1, k2, l2, scratch, out[p])
    return out
