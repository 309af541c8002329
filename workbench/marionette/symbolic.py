"""The marionette's residual and output as CasADi expressions, for exact first and second derivatives.

A symbolic port of the marionette's implicit residual
``R(x, u, t, F) = M(q) a + C(q, nu) nu - tau_g(q) + dU_spring/dq(q, p) + mu nu`` (eq. 53, ``F = a``),
written from the model's parameters and body plan exactly as the numba kernel
(:func:`workbench.marionette.kernel.residual_kernel`) computes it, so that CasADi's algorithmic
differentiation gives the exact ``R_x``, ``R_F = M`` and every second derivative the Lagrangian's Hessian
needs (:mod:`workbench.optim.casadi_ipopt` asks the system for them: :meth:`Marionette.casadi_residual`).
``tests/test_casadi_program.py`` checks value and Jacobians against the kernel to 1e-12.
casadi is imported by this module only, and only when a CasADi solve asks for it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from workbench.marionette.body_plan import NUM_POINTS, RODS, STRINGS

if TYPE_CHECKING:
    from workbench.marionette.system import Marionette

__all__ = ["marionette_residual_symbolic", "marionette_output_symbolic"]

NUM_Q = 2 + len(RODS)  # the generalized coordinates: the root's two translations and the rods' joint angles


def _tree():
    """``A`` (10, 9): rod r lies on the path root -> point k; ``T`` (9, 9): ``phi = T theta`` (from :data:`RODS`)."""
    A = np.zeros((NUM_POINTS, len(RODS)))
    for r, (parent, child) in enumerate(RODS):
        A[child] = A[parent]
        A[child, r] = 1.0
    T = A[[child for _, child in RODS]].copy()
    return A, T


def _kinematics(system: Marionette, q):
    """Symbolic ``(phi rows of T, E (9 x [x, z]), JE)``: the rod vectors ``R(phi_r) d_r`` and their quarter turns."""
    A, T = _tree()
    d = np.asarray(system.parameters.rods, float)
    E, JE = [], []
    for r in range(len(RODS)):
        phi = sum(q[2 + s] for s in np.flatnonzero(T[r]).tolist())
        c, s_ = ca.cos(phi), ca.sin(phi)
        ex = c * d[r, 0] + s_ * d[r, 1]
        ez = c * d[r, 1] - s_ * d[r, 0]
        E.append((ex, ez))
        JE.append((ez, -ex))
    return A, T, E, JE


def marionette_residual_symbolic(system: Marionette) -> ca.Function:
    """``R(x (30,), u (8,), t (1,), F (11,)) -> (11,)``: the marionette's residual (eq. 53) as a CasADi SX function.

    The arguments are those of the transcription form's ``residual(x_sub, u, t, F)`` (``x_sub = x``,
    all 30 states; ``u`` and ``t`` do not enter: ``uses_input = uses_time = False``); ``F = a`` are the
    generalized accelerations [m/s^2, rad/s^2], ``R`` the generalized force imbalance [N, N m].
    The formulas are the numba kernel's, term by term (absolute rod angles ``phi = T theta``, point
    accelerations and positions along the tree, point forces ``w_k = m_k (acc_k - g) + s_i delta_i``
    with the string factor ``s_i = 2 k1 k2 exp(k2 (|delta_i|^2 - l_i^2))``, rod forces ``(J e_r) . sum
    of w below r``, ``R = Tb^T Rphi + mu nu``), built from ``system.parameters`` and the body plan, not
    from the kernel's arrays.
    """
    par = system.parameters
    x = ca.SX.sym("x", system.num_states)
    u = ca.SX.sym("u", system.num_inputs)
    t = ca.SX.sym("t", 1)
    a = ca.SX.sym("F", NUM_Q)
    q, nu, p = x[:NUM_Q], x[NUM_Q : 2 * NUM_Q], x[2 * NUM_Q :]
    A, T, E, JE = _kinematics(system, q)
    nr = len(RODS)
    om = [sum(nu[2 + s] for s in np.flatnonzero(T[r]).tolist()) for r in range(nr)]
    al = [sum(a[2 + s] for s in np.flatnonzero(T[r]).tolist()) for r in range(nr)]
    masses = np.asarray(par.masses, float)
    g = (0.0, -float(par.gravity))
    w, rho = [], []
    for k in range(NUM_POINTS):
        ax, az, px, pz = a[0], a[1], q[0], q[1]
        for r in np.flatnonzero(A[k]).tolist():
            ax = ax + JE[r][0] * al[r] - E[r][0] * om[r] * om[r]
            az = az + JE[r][1] * al[r] - E[r][1] * om[r] * om[r]
            px = px + E[r][0]
            pz = pz + E[r][1]
        w.append([masses[k] * (ax - g[0]), masses[k] * (az - g[1])])
        rho.append((px, pz))
    k1, k2 = float(par.k1), float(par.k2)
    rest2 = np.asarray(par.rest_lengths, float) ** 2
    for i, (k, j) in enumerate(STRINGS):
        dx = rho[k][0] - p[2 * j]
        dz = rho[k][1] - p[2 * j + 1]
        s = 2.0 * k2 * k1 * ca.exp(k2 * (dx * dx + dz * dz - rest2[i]))
        w[k][0] = w[k][0] + s * dx
        w[k][1] = w[k][1] + s * dz
    rod_force = []
    for r in range(nr):
        below = np.flatnonzero(A[:, r]).tolist()
        sx = sum(w[k][0] for k in below)
        sz = sum(w[k][1] for k in below)
        rod_force.append(JE[r][0] * sx + JE[r][1] * sz)
    mu = float(par.mu)
    R = [sum(w[k][0] for k in range(NUM_POINTS)) + mu * nu[0], sum(w[k][1] for k in range(NUM_POINTS)) + mu * nu[1]]
    for s in range(nr):
        R.append(sum(rod_force[r] for r in np.flatnonzero(T[:, s]).tolist()) + mu * nu[2 + s])
    return ca.Function("marionette_residual", [x, u, t, a], [ca.vertcat(*R)], ["x", "u", "t", "F"], ["R"])


def marionette_output_symbolic(system: Marionette) -> ca.Function:
    """``h(x (30,)) -> y (20,)``: the ten point positions ``(rho_1x, rho_1z, ..., rho_10z)`` [m] as an SX function."""
    x = ca.SX.sym("x", system.num_states)
    q = x[:NUM_Q]
    A, _, E, _ = _kinematics(system, q)
    y = []
    for k in range(NUM_POINTS):
        rods = np.flatnonzero(A[k]).tolist()
        y.append(q[0] + sum(E[r][0] for r in rods))
        y.append(q[1] + sum(E[r][1] for r in rods))
    return ca.Function("marionette_output", [x], [ca.vertcat(*y)], ["x"], ["y"])
