"""The marionette as a control system (paper section 3.3, eqs. 52-54), with closed-form derivatives.

State ``x = (q, nu, p)`` (30,): ``q`` (11,) the pelvis position and the nine relative rod
angles (:mod:`workbench.marionette.model`), ``nu = dq/dt`` (11,), ``p`` (8,) the string ends
``p1..p4`` as ``(p1x, p1z, ..., p4x, p4z)``.  Input ``u = dp/dt`` (8,).  Output ``y`` (20,)
the ten point positions ``rho_1(q)..rho_10(q)``, point-major as in :mod:`workbench.marionette.body_plan`.

Dynamics, in the implicit form the transcription uses (``F = a``, the generalized
accelerations, so ``M`` is never inverted inside the optimiser)::

    dq/dt = nu,   dnu/dt = a,   dp/dt = u                                   (52), (54)
    R(x, a) = M(q) a + C(q, nu) nu - tau_g(q) + dU_spring/dq(q, p) + mu nu = 0  (53)

Why it is fast: every body is a point mass on a planar tree, so with the absolute rod
angles ``phi = T theta`` the point accelerations are ``a_base + sum_r A_kr (J e_r alpha_r -
e_r omega_r^2)`` (``e_r = R(phi_r) d_r``, ``J`` the quarter turn) and the generalized force
on rod ``r`` is ``(J e_r) . (sum of the point forces below r)``.  That is a handful of
(10, 9) matrix products for ``R`` and its exact Jacobians, instead of AutoDiff through a
``MultibodyPlant``; ``tests/test_marionette.py`` checks ``M``, ``C nu``, ``tau_g`` and the point
Jacobians against Drake's plant from the same SDF.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import DimensionError
from workbench.marionette import kernel as marionette_kernel
from workbench.marionette.body_plan import NUM_POINTS, RODS, STRINGS
from workbench.marionette.model import DEFAULT_MARIONETTE_SDF, MarionetteParameters, load_marionette_parameters
from workbench.systems.base import ControlSystem, ImplicitForm, check_finite

__all__ = ["StringForces", "Marionette", "NUM_Q", "NUM_P"]

NUM_Q = 11
NUM_P = 8
_NUM_RODS = len(RODS)
_NUM_STRINGS = len(STRINGS)


@dataclass(frozen=True)
class StringForces:
    """The exponentially stiffening strings (paper section 3.3, the ``U_spring`` under eq. 53).

    ``U = sum_{(i,j) in I_spring} k1 exp(k2 (|rho_i - p_j|^2 - l_ij^2))``.  With
    ``delta = rho_i - p_j`` the gradient on the mass is ``s delta`` with
    ``s = 2 k1 k2 exp(...)``, so the force on ``m_i`` is ``-s delta``: always along the string
    towards ``p_j``, and its magnitude ``s |delta|`` grows faster than exponentially with the
    stretch.  The Hessian in ``rho_i`` is ``H = s (I + 2 k2 delta delta^T)``.

    Fields: ``k1`` J, ``k2`` 1/m^2, ``rest_lengths`` (4,) m in :data:`STRINGS` order.
    """

    k1: float
    k2: float
    rest_lengths: np.ndarray

    def evaluate(self, delta: np.ndarray):
        """``delta`` (4, 2) = ``rho_i - p_j`` per string -> ``(U (4,) J, grad (4, 2) N, s (4,) N/m)``."""
        d2 = (delta * delta).sum(axis=1)
        energy = self.k1 * np.exp(self.k2 * (d2 - self.rest_lengths**2))
        s = (2.0 * self.k2) * energy
        return energy, s[:, None] * delta, s

    def hessians(self, delta: np.ndarray, s: np.ndarray) -> np.ndarray:
        """``H`` (4, 2, 2) N/m, the second derivative of each string's ``U`` in ``rho_i``."""
        sd = (2.0 * self.k2) * (s[:, None] * delta)
        H = sd[:, :, None] * delta[:, None, :]
        H[:, 0, 0] += s
        H[:, 1, 1] += s
        return H

    def potential(self, delta: np.ndarray) -> float:
        return float(np.sum(self.evaluate(delta)[0]))

    def force_on_mass(self, delta: np.ndarray) -> np.ndarray:
        """(4, 2) N: the force each string exerts on its mass, ``-s delta``."""
        return -self.evaluate(delta)[1]


def _tree_matrices():
    """``A`` (10, 9): rod r lies on the path root -> point k; ``T`` (9, 9): phi = T theta."""
    A = np.zeros((NUM_POINTS, _NUM_RODS))
    for r, (p, c) in enumerate(RODS):
        A[c] = A[p]
        A[c, r] = 1.0
    child = [c for _, c in RODS]
    T = A[child].copy()
    return A, T


class Marionette(ControlSystem):
    """The marionette ``dx/dt = f(x, u)``, ``y = h(x)`` (paper eqs. 52-54) with analytic Jacobians.

    ``Marionette()`` reads ``sdf/marionette.sdf``; ``Marionette(path)`` another SDF;
    ``Marionette(parameters=...)`` takes :class:`MarionetteParameters` directly (e.g. with
    ``mu = 0``).  ``compiled=True`` (default) evaluates ``R``, ``f`` and their Jacobians with
    the numba kernels of :mod:`workbench.marionette.kernel` when numba is installed, else
    with the numpy reference here (same formulas; ``compiled=False`` forces it).
    Shapes: x (30,), u (8,), y (20,).
    """

    num_states = 2 * NUM_Q + NUM_P
    num_inputs = NUM_P
    num_outputs = 2 * NUM_POINTS
    time_varying = False
    name = "marionette"

    def __init__(
        self, path=DEFAULT_MARIONETTE_SDF, parameters: MarionetteParameters | None = None, compiled: bool = True
    ):
        self.parameters = parameters if parameters is not None else load_marionette_parameters(path)
        par = self.parameters
        self.strings = StringForces(par.k1, par.k2, np.asarray(par.rest_lengths, float))
        A, T = _tree_matrices()
        m = np.asarray(par.masses, float)
        self._A, self._AT, self._T, self._TT = A, A.T.copy(), T, T.T.copy()
        self._m = m
        self._W = A.T @ (m[:, None] * A)  # (9, 9): mass below both rods
        self._Wsub = np.diag(self._W).copy()
        self._mtot = float(m.sum())
        self._d = np.asarray(par.rods, float)
        self._Jd = np.stack([self._d[:, 1], -self._d[:, 0]], axis=1)
        self._g = np.array([0.0, -par.gravity])
        self._mu = float(par.mu)
        self._ks = np.array([k for k, _ in STRINGS])
        self._js = np.array([j for _, j in STRINGS])
        self._a_str = A[self._ks]  # (4, 9): rods above each string's mass
        self._mask = self._a_str[:, :, None] * self._a_str[:, None, :]
        Tb = np.eye(NUM_Q)
        Tb[2:, 2:] = T
        self._Tb, self._TbT = Tb, Tb.T.copy()
        # string i uses end js[i]: columns 2i, 2i+1 of the per-string block are those of p_{js[i]}
        self._p_perm = np.argsort(np.array([[2 * j, 2 * j + 1] for j in self._js]).ravel())
        self._diag_rods = (2 + np.arange(_NUM_RODS), 2 + np.arange(_NUM_RODS))
        self._Kv_template = np.zeros((NUM_Q, NUM_Q))
        self._mu_eye = self._mu * np.eye(NUM_Q)
        self._zeros_u = np.zeros((NUM_Q, NUM_P))
        self._zeros_t = np.zeros(NUM_Q)
        self._form: ImplicitForm | None = None
        self.compiled = bool(compiled and marionette_kernel.AVAILABLE)
        self._kernel_constants = (
            np.ascontiguousarray(A),
            np.ascontiguousarray(T),
            np.ascontiguousarray(self._W),
            m.copy(),
            np.ascontiguousarray(self._d),
            self._g.copy(),
            self._mu,
            self._ks.astype(np.int64),
            self._js.astype(np.int64),
            float(par.k1),
            float(par.k2),
            np.asarray(par.rest_lengths, float) ** 2,
        )
        self.check_dimensions()

    # --- kinematics -------------------------------------------------------
    def _rod_vectors(self, theta):
        """``E`` (9, 2) the rod vectors ``R(phi_r) d_r`` and ``JE`` (9, 2) their quarter turns ``dE/dphi``."""
        phi = self._T @ theta
        c = np.cos(phi)[:, None]
        s = np.sin(phi)[:, None]
        return c * self._d + s * self._Jd, c * self._Jd - s * self._d

    def _rod_vectors_batch(self, theta):
        """:meth:`_rod_vectors` at ``N`` configurations: ``theta`` (N, 9) -> ``E``, ``JE`` (N, 9, 2)."""
        phi = theta @ self._TT
        c = np.cos(phi)[:, :, None]
        s = np.sin(phi)[:, :, None]
        return c * self._d + s * self._Jd, c * self._Jd - s * self._d

    def points(self, q) -> np.ndarray:
        """``rho_1..rho_10`` (10, 2) m for configuration ``q`` (11,)."""
        q = self._check("q", q, NUM_Q)
        E, _ = self._rod_vectors(q[2:])
        return q[:2] + self._A @ E

    def point_jacobians(self, q) -> np.ndarray:
        """``d rho_k / d q`` (10, 2, 11)."""
        q = self._check("q", q, NUM_Q)
        _, JE = self._rod_vectors(q[2:])
        J = np.zeros((NUM_POINTS, 2, NUM_Q))
        J[:, 0, 0] = 1.0
        J[:, 1, 1] = 1.0
        J[:, :, 2:] = np.einsum("kr,rx->kxr", self._A, JE) @ self._T
        return J

    # --- mechanics --------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """``M(q)`` (11, 11) kg / kg m / kg m^2."""
        q = self._check("q", q, NUM_Q)
        E, JE = self._rod_vectors(q[2:])
        return self._mass_matrix(E, JE)

    def _mass_matrix(self, E, JE):
        Mphi = np.empty((NUM_Q, NUM_Q))
        Mphi[:2, :2] = self._mtot * np.eye(2)
        Mphi[:2, 2:] = (self._Wsub[:, None] * JE).T
        Mphi[2:, :2] = Mphi[:2, 2:].T
        Mphi[2:, 2:] = self._W * (E @ E.T)
        return self._TbT @ Mphi @ self._Tb

    def inverse_dynamics(self, q, nu, p, a, gravity=True, strings=True, damping=True):
        """``R = M a + C nu - tau_g + dU/dq + mu nu`` (11,), with switchable terms (for checks against Drake)."""
        q, nu, a = (self._check(n, v, NUM_Q) for n, v in (("q", q), ("nu", nu), ("a", a)))
        p = self._check("p", p, NUM_P)
        return self._inverse_dynamics(q, nu, p, a, gravity, strings, damping)[0]

    def _inverse_dynamics(self, q, nu, p, a, gravity=True, strings=True, damping=True):
        """``(R, E, JE)`` without input checks."""
        E, JE = self._rod_vectors(q[2:])
        omega = self._T @ nu[2:]
        alpha = self._T @ a[2:]
        acc = a[:2] + self._A @ (JE * alpha[:, None] - E * (omega**2)[:, None])
        w = self._m[:, None] * (acc - self._g if gravity else acc)
        if strings:
            rho = q[:2] + self._A @ E
            delta = rho[self._ks] - p.reshape(_NUM_STRINGS, 2)[self._js]
            w[self._ks] += self.strings.evaluate(delta)[1]
        Wsum = self._AT @ w
        Rphi = np.empty(NUM_Q)
        Rphi[:2] = w.sum(axis=0)
        Rphi[2:] = (JE * Wsum).sum(axis=1)
        R = self._TbT @ Rphi
        return (R + self._mu * nu if damping else R), E, JE

    def potential_energy(self, q, p) -> float:
        """Gravity plus strings, J."""
        rho = self.points(q)
        p = self._check("p", p, NUM_P).reshape(_NUM_STRINGS, 2)
        delta = rho[self._ks] - p[self._js]
        return float(self.parameters.gravity * self._m @ rho[:, 1] + self.strings.potential(delta))

    def energy(self, x) -> float:
        """Total mechanical energy ``1/2 nu^T M nu + U_grav + U_spring`` of state ``x`` (30,), J."""
        x = self._check("x", x, self.num_states)
        q, nu = x[:NUM_Q], x[NUM_Q : 2 * NUM_Q]
        return float(0.5 * nu @ self.mass_matrix(q) @ nu + self.potential_energy(q, x[2 * NUM_Q :]))

    def _residual_jacobians(self, x, a):
        """``(R, R_x (11, 30), M)`` at state ``x`` (30,) and accelerations ``a`` (11,)."""
        q, nu, p = x[:NUM_Q], x[NUM_Q : 2 * NUM_Q], x[2 * NUM_Q :]
        E, JE = self._rod_vectors(q[2:])
        W, Wsub = self._W, self._Wsub
        omega = self._T @ nu[2:]
        alpha = self._T @ a[2:]
        om2 = omega**2
        acc = a[:2] + self._A @ (JE * alpha[:, None] - E * om2[:, None])
        w = self._m[:, None] * (acc - self._g)
        rho = q[:2] + self._A @ E
        ks = self._ks
        delta = rho[ks] - p.reshape(_NUM_STRINGS, 2)[self._js]
        _, grad, s = self.strings.evaluate(delta)
        w[ks] += grad
        Wsum = self._AT @ w
        Rphi = np.empty(NUM_Q)
        Rphi[:2] = w.sum(axis=0)
        Rphi[2:] = (JE * Wsum).sum(axis=1)

        H = self.strings.hessians(delta, s)  # (4, 2, 2)
        G = JE @ H  # (4, 9, 2): (J e_t)^T H_i
        Sg = (self._a_str[:, :, None] * G).sum(axis=0)  # (9, 2)
        V = -E * alpha[:, None] - JE * om2[:, None]  # d(acc)/dphi_t per unit A_kt, without the strings
        # d Rphi / d (base, phi)
        Kq = np.empty((NUM_Q, NUM_Q))
        Kq[:2, :2] = H.sum(axis=0)
        Kq[:2, 2:] = (Wsub[:, None] * V + Sg).T
        Kq[2:, :2] = Sg
        Kq[2:, 2:] = W * (JE @ V.T) + (self._mask * (G @ JE.T)).sum(axis=0)
        Kq[self._diag_rods] -= (E * Wsum).sum(axis=1)
        # d Rphi / d (base velocity, omega): only the centripetal terms
        Kv = self._Kv_template.copy()
        Kv[:2, 2:] = (-2.0 * (Wsub * omega)[:, None] * E).T
        Kv[2:, 2:] = (-2.0 * omega) * (W * (JE @ E.T))

        R_x = np.empty((NUM_Q, self.num_states))
        R_x[:, :NUM_Q] = self._TbT @ Kq @ self._Tb
        R_x[:, NUM_Q : 2 * NUM_Q] = self._TbT @ Kv @ self._Tb + self._mu_eye
        Kp = np.empty((NUM_Q, _NUM_STRINGS, 2))
        Kp[:2] = -H.transpose(1, 0, 2)
        Kp[2:] = -self._a_str.T[:, :, None] * G.transpose(1, 0, 2)
        R_x[:, 2 * NUM_Q :] = (self._TbT @ Kp.reshape(NUM_Q, 2 * _NUM_STRINGS))[:, self._p_perm]
        R = self._TbT @ Rphi + self._mu * nu
        return R, R_x, self._mass_matrix(E, JE)

    # --- ControlSystem ------------------------------------------------------
    def implicit_form(self) -> ImplicitForm:
        """``F = a``: ``dx/dt = (nu, a, u)``, ``R = M a + C nu - tau_g + dU/dq + mu nu`` (eq. 53)."""
        if self._form is None:
            n = self.num_states
            A_x = np.zeros((n, n))
            A_x[np.arange(NUM_Q), NUM_Q + np.arange(NUM_Q)] = 1.0
            A_F = np.zeros((n, NUM_Q))
            A_F[NUM_Q + np.arange(NUM_Q), np.arange(NUM_Q)] = 1.0
            A_u = np.zeros((n, NUM_P))
            A_u[2 * NUM_Q + np.arange(NUM_P), np.arange(NUM_P)] = 1.0
            self._form = ImplicitForm(
                A_x=A_x,
                A_u=A_u,
                A_F=A_F,
                residual=self.residual,
                state_indices=np.arange(n),
                uses_input=False,
                uses_time=False,
                residual_curvature=self.residual_curvature if self.compiled else None,
                residual_batch=self.residual_batch if self.compiled else None,
            )
        return self._form

    def residual_curvature(self, X, U, t, F, lam) -> np.ndarray:
        """``(N, 41, 41)``: per point the Hessian of ``lam[p]^T R`` over ``(x (30), F (11))``
        (:func:`~workbench.marionette.kernel.residual_curvature_kernel`: the closed form of the virtual work's second
        derivatives, in one compiled loop); ``X`` (N, 30), ``F`` and ``lam`` (N, 11); ``U``, ``t`` unused
        (``R`` reads neither)."""
        X = np.ascontiguousarray(X, dtype=float)
        F = np.ascontiguousarray(F, dtype=float)
        lam = np.ascontiguousarray(lam, dtype=float)
        N = X.shape[0]
        for name, value, width in (("X", X, self.num_states), ("F", F, NUM_Q), ("lam", lam, NUM_Q)):
            if value.shape != (N, width):
                raise DimensionError(
                    f"{self.name}: residual_curvature {name} must have shape ({N}, {width}), got {value.shape}"
                )
            if not np.all(np.isfinite(value)):
                check_finite(f"{self.name} residual_curvature {name}", value)
        return marionette_kernel.residual_curvature_kernel(X, F, lam, *self._kernel_constants)

    def residual_batch(self, X, U, t, F, jacobian: bool):
        """``(R (N, 11), blocks (N, 11, 41) or None)``: :meth:`residual` at ``N`` points in one compiled loop
        (:func:`~workbench.marionette.kernel.residual_batch_kernel`), each block the Jacobian ``[R_x | M]``
        over ``(x (30), F (11))`` when ``jacobian``; ``X`` (N, 30), ``F`` (N, 11); ``U``, ``t`` unused."""
        X = np.ascontiguousarray(X, dtype=float)
        F = np.ascontiguousarray(F, dtype=float)
        N = X.shape[0]
        for name, value, width in (("X", X, self.num_states), ("F", F, NUM_Q)):
            if value.shape != (N, width):
                raise DimensionError(
                    f"{self.name}: residual_batch {name} must have shape ({N}, {width}), got {value.shape}"
                )
            if not np.all(np.isfinite(value)):
                check_finite(f"{self.name} residual_batch {name}", value)
        R, blocks = marionette_kernel.residual_batch_kernel(X, F, bool(jacobian), *self._kernel_constants)
        return R, (blocks if jacobian else None)

    def residual(self, x, u, t, F):
        """``(R (11,), R_x (11, 30), R_u (11, 8) zeros, R_t (11,) zeros, R_F = M (11, 11))``."""
        x = self._check_state(x)
        F = self._check("F", F, NUM_Q)
        if self.compiled:
            R, R_x, M = marionette_kernel.residual_kernel(x, F, *self._kernel_constants)
        else:
            R, R_x, M = self._residual_jacobians(x, F)
        return R, R_x, self._zeros_u, self._zeros_t, M

    def accelerations(self, x) -> np.ndarray:
        """``a = M^{-1} (tau_g - C nu - dU/dq - mu nu)`` (11,) (eq. 53)."""
        x = self._check_state(x)
        if self.compiled:
            return marionette_kernel.explicit_kernel(x, *self._kernel_constants, False)[0]
        R0, E, JE = self._inverse_dynamics(x[:NUM_Q], x[NUM_Q : 2 * NUM_Q], x[2 * NUM_Q :], self._zeros_t)
        return -np.linalg.solve(self._mass_matrix(E, JE), R0)

    def f(self, x, u, t=0.0):
        x = self._check_state(x)
        u = self._check("u", u, NUM_P)
        return np.concatenate([x[NUM_Q : 2 * NUM_Q], self.accelerations(x), u])

    def f_jacobians(self, x, u, t=0.0):
        """As :meth:`ControlSystem.f_jacobians` (implicit function theorem), with one Jacobian evaluation."""
        x = self._check_state(x)
        u = self._check("u", u, NUM_P)
        n = self.num_states
        f_x = np.zeros((n, n))
        f_x[np.arange(NUM_Q), NUM_Q + np.arange(NUM_Q)] = 1.0
        if self.compiled:
            a, f_x[NUM_Q : 2 * NUM_Q] = marionette_kernel.explicit_kernel(x, *self._kernel_constants, True)
        else:
            a = self.accelerations(x)
            _, R_x, M = self._residual_jacobians(x, a)
            f_x[NUM_Q : 2 * NUM_Q] = -np.linalg.solve(M, R_x)
        f = np.concatenate([x[NUM_Q : 2 * NUM_Q], a, u])
        f_u = self.implicit_form().A_u
        return f, f_x, f_u.copy(), np.zeros(n)

    @property
    def output_state_indices(self) -> np.ndarray:
        return np.arange(NUM_Q)

    def casadi_residual(self):
        """The residual (eq. 53) as a CasADi function ``R(x, u, t, F)`` (:func:`~workbench.marionette.symbolic.
        marionette_residual_symbolic`): what a CasADi solve differentiates for exact Hessians."""
        from workbench.marionette.symbolic import marionette_residual_symbolic

        return marionette_residual_symbolic(self)

    def casadi_output(self):
        """The ten points' positions as a CasADi function ``h(x) -> y (20,)``
        (:func:`~workbench.marionette.symbolic.marionette_output_symbolic`)."""
        from workbench.marionette.symbolic import marionette_output_symbolic

        return marionette_output_symbolic(self)

    def h_jacobian(self, x):
        """``y = (rho_1, ..., rho_10)`` (20,) and ``h_x`` (20, 30) (zero outside the ``q`` columns)."""
        x = self._check_state(x)
        q = x[:NUM_Q]
        E, JE = self._rod_vectors(q[2:])
        y = (q[:2] + self._A @ E).ravel()
        h_x = np.zeros((self.num_outputs, self.num_states))
        h_x[0::2, 0] = 1.0
        h_x[1::2, 1] = 1.0
        h_x[:, 2:NUM_Q] = np.einsum("kr,rx->kxr", self._A, JE).reshape(self.num_outputs, _NUM_RODS) @ self._T
        return y, h_x

    def outputs(self, X, jacobian: bool = False):
        """The ten points' positions at ``N`` states, vectorised over them: ``Y`` (N, 20), or with
        ``jacobian`` ``(Y, H)`` with ``H`` (N, 20, 30) (zero outside the ``q`` columns), as :meth:`h_jacobian`
        at each state (``y_k = q_base + sum_r A[k, r] E_r(phi_r)``, ``phi = T theta``)."""
        X = np.asarray(X, float)
        N = X.shape[0]
        if X.ndim != 2 or X.shape[1] != self.num_states:
            raise DimensionError(f"{self.name}: outputs takes X (N, {self.num_states}), got {X.shape}")
        if not np.isfinite(X.sum()):
            check_finite(f"{self.name} outputs X", X)
        E, JE = self._rod_vectors_batch(X[:, 2:NUM_Q])  # (N, 9, 2) each
        Y = (X[:, None, :2] + np.einsum("kr,nrj->nkj", self._A, E)).reshape(N, self.num_outputs)
        if not jacobian:
            return Y
        H = np.zeros((N, self.num_outputs, self.num_states))
        H[:, 0::2, 0] = 1.0
        H[:, 1::2, 1] = 1.0
        H[:, :, 2:NUM_Q] = np.einsum("kr,nrx->nkxr", self._A, JE).reshape(N, self.num_outputs, _NUM_RODS) @ self._T
        return Y, H

    def output_curvature(self, X, G) -> np.ndarray:
        """``(N, 11, 11)``: the Hessian of ``G[p]^T y`` over ``q`` at each ``X[p]``, in closed form.

        ``y_k = q_base + sum_r A[k, r] E_r(phi_r)`` with ``phi = T theta`` and ``E_r`` the rod vector
        turned by ``phi_r``, so ``d^2 E_r / d phi_r^2 = -E_r`` and nothing else is curved: with
        ``G_k`` (2,) the weights on point ``k``, the ``theta``-``theta`` block is
        ``T^T diag_r(-sum_k A[k, r] G_k . E_r) T`` and the base rows are zero.  ``X`` (N, 30), ``G`` (N, 20).
        """
        X = np.asarray(X, float)
        G = np.asarray(G, float)
        N = X.shape[0]
        if X.shape != (N, self.num_states) or G.shape != (N, self.num_outputs):
            raise DimensionError(
                f"{self.name}: output_curvature takes X ({N}, {self.num_states}) and G ({N}, {self.num_outputs}), "
                f"got {X.shape} and {G.shape}"
            )
        E, _ = self._rod_vectors_batch(X[:, 2:NUM_Q])  # (N, 9, 2)
        weights = np.einsum("kr,nkj,nrj->nr", self._A, G.reshape(N, NUM_POINTS, 2), E)  # sum_k A[k,r] G_k.E_r
        out = np.zeros((N, NUM_Q, NUM_Q))
        out[:, 2:, 2:] = -np.einsum("rs,nr,rt->nst", self._T, weights, self._T)
        return out

    # --- helpers ------------------------------------------------------------
    def state(self, q, nu=None, p=None) -> np.ndarray:
        """Assemble ``x = (q, nu, p)`` (30,); ``nu`` defaults to 0, ``p`` may be (8,) or (4, 2)."""
        q = self._check("q", q, NUM_Q)
        nu = np.zeros(NUM_Q) if nu is None else self._check("nu", nu, NUM_Q)
        p = self._check("p", np.ravel(p), NUM_P)
        return np.concatenate([q, nu, p])

    def _check_state(self, x):
        x = np.asarray(x, dtype=float)
        if x.shape != (self.num_states,):
            raise DimensionError(f"{self.name}: state x must have shape ({self.num_states},), got {x.shape}")
        if not np.isfinite(x.sum()):
            check_finite(f"{self.name} state x", x)
        return x

    def _check(self, name, value, size):
        value = np.asarray(value, dtype=float)
        if value.shape != (size,):
            raise DimensionError(f"{self.name}: {name} must have shape ({size},), got {value.shape}")
        if not np.isfinite(value.sum()):
            check_finite(f"{self.name} {name}", value)
        return value
