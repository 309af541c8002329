"""The paper's indirect method: forward pass, backward costates, gradients (Theorems 2.1, 2.2, 3.1).

Discretisation (chosen so that the gradient is *exact* for the discretised cost,
the one :class:`~workbench.optim.transcription.Transcription` minimises):

* ``u`` (N, m) and ``v = B theta`` (N,) are knot values, ``t_{k+1} - t_k = D_k theta``
  (``B``, ``D`` from the time warp; for the nonparametric warp ``D`` is the
  trapezoid rule of a piecewise-linear ``v``), ``t_0 = 0``;
* the forward pass solves the collocation scheme's defects of (3) / (27) step by step
  (:attr:`CostateSolver.scheme`, :data:`~workbench.optim.schemes.TRAPEZOID` unless the problem
  names another; Newton on the implicit stage by its ``solve_stage``, with its tolerances,
  started from explicit Euler)::

      c_k = x_{k+1} - x_k - a_k v_k f_k - b_k v_{k+1} f_{k+1} = 0,   f_k = f(x_k, u_k, t_k),

  ``(a, b) = scheme.weights(tau)``, ``a_k = b_k = h_k / 2`` for the trapezoid;

* the cost (5) / (34) / (7) is the trapezoid quadrature ``sum_k w_k L_k`` on the knots
  (``w`` = :attr:`TrackingProblem.quadrature_weights`).

The backward pass is the discrete adjoint of that scheme.  With ``p_k`` (n,) the
multiplier of the defect ``c_k`` (sign chosen as the paper's: ``H = L + lambda^T v f``),
``p_{N-1} = 0`` and, for ``j = N-1, ..., 1``::

    (I - b_{j-1} v_j f_x,j)^T p_{j-1} = w_j L_x,j + (I + a_j v_j f_x,j)^T p_j

(``dc_{j-1}/dx_j = I - b_{j-1} v_j f_x,j``, ``dc_j/dx_j = -(I + a_j v_j f_x,j)``, the same
weights as the forward pass), the discrete form of (16) with ``lambda(T) = 0``.  ``p_k`` lives
on the interval ``[tau_k, tau_{k+1}]`` (second-order close to ``lambda`` at its midpoint); the
*knot costate* ``lambda_j = (b_{j-1} p_{j-1} + a_j p_j) / w_j`` (trapezoid:
``(h_{j-1} p_{j-1} + h_j p_j) / (2 w_j)``) is the quadrature-weighted average of the two
intervals at knot ``j``.  The time costate
(17) on interval ``k`` is ``mu_k = sum_{j > k} w_j v_j f_t,j^T lambda_j`` (``mu = 0``
for time-invariant systems), its knot value the same weighted average.  Then,
exactly,

    dJ/du_j = w_j [2 v_j R_u u_j + v_j f_u,j^T lambda_j]                   (18), first row
    dJ/dv_j = w_j [||u_j||_R^2 + 2 R_v (v_j - 1) + lambda_j^T f_j]  (explicit part of (18))
    dJ/dtheta = B^T dJ/dv + D^T mu                                       (chain rule, sec. 2.2.2)

so ``dJ/du_j / w_j`` is the paper's ``dH/du`` at knot ``j`` with the knot costates:
the L2 (function-space) gradient of Theorem 2.1 sampled on the knots.  For the
nonparametric warp ``B^T dJ/dv + D^T mu = w_j dH/dv`` (13) with the knot ``mu``.
For a polynomial warp this chain rule is Theorem 2.2; :func:`polynomial_gradient_via_nu`
evaluates (28)/(30) through the costate ``nu`` of (29) instead (equal for
time-invariant systems, O(h^2) apart otherwise).  The output-warp gradient is
(35): the warp's own ``tracking_gradient`` ((40)-(41) affine, (51) piecewise affine)
plus its ``regularizer`` gradient ((37), (48)-(50) with the sign of (49) corrected).

As ``h -> 0`` these are the paper's continuous costates and gradients; at any
finite ``h`` they are the gradient of the discrete cost to rounding, which the
tests check against central finite differences.

Bounds on ``theta`` are the warp's answer, ``time_warp.theta_bounds(tau, v_min, v_max)``
(:class:`~workbench.warps.time.WarpBounds`), the same rows the transcription imposes.  The
projected descent clips ``theta`` onto their ``inner_box`` when the warp has one: that box
equals the feasible set ``v_min <= B theta <= v_max`` when ``.box`` (nonparametric, linear, a
b-spline whose nodes are knots) and is a subset of it otherwise (a b-spline with a node between
knots); a warp without one (polynomial) is not projected (see :meth:`CostateSolver.active_mask`).
No code here tests a warp's class: the metric on ``theta`` is the warp's
``parameter_metric``, Theorem 2.2's ``nu`` route asks for ``polynomial_degree``.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np

from workbench.errors import DimensionError, InputError, SolverError
from workbench.optim.problem import TrackingProblem
from workbench.optim.schemes import TRAPEZOID, StageNotConverged, TrapezoidScheme
from workbench.optim.solution import InitialGuess
from workbench.systems.base import format_vector

__all__ = [
    "Trajectory",
    "CostateGradient",
    "CostateSolver",
    "Point",
    "initial_point",
    "fonc_residual",
    "gradient_norm",
    "polynomial_gradient_via_nu",
]


@dataclass
class Point:
    """The free variables of the indirect method: ``u`` (N, m), ``theta`` (nθ,), ``c`` (nc,) or None."""

    u: np.ndarray
    theta: np.ndarray
    c: np.ndarray | None = None

    def copy(self) -> Point:
        return Point(self.u.copy(), self.theta.copy(), None if self.c is None else self.c.copy())


@dataclass
class Trajectory:
    """The forward pass at one point.

    Fields: ``x`` (N, n) states, ``t`` (N,) system time ``w(tau_k)`` [s], ``v`` (N,),
    ``f`` (N, n), ``f_x`` (N, n, n), ``f_u`` (N, n, m), ``f_t`` (N, n) at the knots,
    ``y`` (N, p) outputs, ``h_x`` (N, p, n), ``target`` (N, p) = ``s_c(r_bar_k)``,
    ``cost`` and ``cost_terms`` (``tracking``, ``effort``, ``time_warp``, ``output_warp``).
    """

    x: np.ndarray
    t: np.ndarray
    v: np.ndarray
    f: np.ndarray
    f_x: np.ndarray
    f_u: np.ndarray
    f_t: np.ndarray
    y: np.ndarray
    h_x: np.ndarray
    target: np.ndarray
    cost: float
    cost_terms: dict


@dataclass
class CostateGradient:
    """Costates and gradients at one point (see the module docstring for the formulas).

    Fields:
        trajectory: the forward pass.
        p: (N-1, n) interval costates (multipliers of the trapezoid defects).
        lam: (N, n) knot costates ``lambda_j`` (16).
        mu_interval: (N-1,) time costate per interval; mu: (N,) knot values (17).
        H_u: (N, m) ``dH/du`` at the knots (18) = the L2 gradient in ``u``.
        H_v: (N,) ``dH/dv`` at the knots (13), with the knot ``mu``.
        grad_u: (N, m) ``dJ/du_k`` of the discrete cost (= ``w_k H_u``).
        grad_theta: (nθ,) ``dJ/dtheta``.
        grad_c: (nc,) ``dJ/dc`` (35), or None without an output warp.
    """

    trajectory: Trajectory
    p: np.ndarray
    lam: np.ndarray
    mu_interval: np.ndarray
    mu: np.ndarray
    H_u: np.ndarray
    H_v: np.ndarray
    grad_u: np.ndarray
    grad_theta: np.ndarray
    grad_c: np.ndarray | None

    @property
    def cost(self) -> float:
        return self.trajectory.cost


class CostateSolver:
    """Forward pass, costates and gradients for one :class:`TrackingProblem`; cheap to build.

    Attributes read by the descent: ``scheme`` (the collocation scheme of the forward pass and
    the adjoint: ``scheme`` if given, else the problem's ``scheme`` if it names one, else
    :data:`~workbench.optim.schemes.TRAPEZOID`), ``theta_bounds`` (the warp's
    :class:`~workbench.warps.time.WarpBounds` for ``v_min``, ``v_max``) and ``projects_theta``
    (whether ``theta`` is clipped onto ``theta_bounds``' inner box, see :meth:`active_mask`).
    """

    def __init__(self, problem: TrackingProblem, scheme: TrapezoidScheme | None = None):
        self.problem = problem
        pb = problem
        self.scheme = scheme or getattr(pb, "scheme", None) or TRAPEZOID
        if not isinstance(self.scheme, TrapezoidScheme):
            # The recursion below is the trapezoid's discrete adjoint of (27); another scheme's costates are
            # the multipliers of its own defects (GaussNewtonSQP.first_order_residual computes those).
            raise InputError(
                f"the costate solver is the trapezoid scheme's discrete adjoint; this problem uses "
                f"{self.scheme.name}: use GaussNewtonSQP(Transcription(problem)).first_order_residual(z)"
            )
        self.system = pb.system
        self.tau = pb.tau
        self.h = np.diff(self.tau)
        #: ``(a, b)`` (N-1,) each: the scheme's defect weights, ``d_k = x_{k+1} - x_k - a_k v_k f_k - b_k v_{k+1} f_{k+1}``
        self.defect_weights = self.scheme.weights(self.tau)
        self.weights = pb.quadrature_weights
        self.B, self.D = pb.time_warp.matrices(self.tau)
        self.r_bar = pb.reference_on_knots()
        self.tracking_scale = pb.tracking_scale
        self.theta_bounds = pb.time_warp.theta_bounds(self.tau, pb.v_min, pb.v_max)
        self.projects_theta = self.theta_bounds.inner_box
        self.theta_metric = np.asarray(pb.time_warp.parameter_metric(self.tau), dtype=float)
        n, m = self.system.num_states, self.system.num_inputs
        self.shape_u = (pb.num_points, m)
        self.num_theta = self.B.shape[1]
        self.eye = np.eye(n)

    # ---------------------------------------------------------------- checks
    def check_point(self, point: Point) -> Point:
        pb = self.problem
        u = np.asarray(point.u, float)
        if u.size != self.shape_u[0] * self.shape_u[1]:
            raise DimensionError(f"u has shape {u.shape}, expected {self.shape_u} (knots x inputs)")
        theta = np.asarray(point.theta, float).reshape(-1)
        if theta.size != self.num_theta:
            raise DimensionError(f"theta has {theta.size} entries, the {pb.time_warp.name} warp has {self.num_theta}")
        c = point.c
        if pb.output_warp is None:
            if c is not None:
                raise InputError("c (output-warp parameters) given but the problem has no output warp")
        else:
            if c is None:
                raise InputError("the problem has an output warp: give c (output-warp parameters)")
            c = pb.output_warp.check_parameters(c)
        return Point(u.reshape(self.shape_u), theta, c)

    # ----------------------------------------------------------- forward pass
    def simulate(self, point: Point) -> Trajectory:
        """The scheme's forward pass of (3) and the discrete cost; raises :class:`SolverError` if a stage fails.

        Knot ``k+1`` solves the defect ``d_k = 0`` of :attr:`scheme` (the trapezoid:
        ``x_{k+1} - x_k - a_k v_k f_k - b_k v_{k+1} f_{k+1}``) for ``x_{k+1}`` by
        :meth:`~workbench.optim.schemes.TrapezoidScheme.solve_stage`, from explicit Euler; the
        residual closure keeps the ``f, f_x, f_u, f_t`` of its last evaluation, which is the
        returned state's, so each stage evaluates the Jacobians once per Newton iterate and no more.
        A stage that fails raises :class:`~workbench.optim.schemes.StageNotConverged` (a
        :class:`SolverError`) naming the knot.
        """
        point = self.check_point(point)
        pb, system, scheme = self.problem, self.system, self.scheme
        u, theta, c = point.u, point.theta, point.c
        N, n, m = pb.num_points, system.num_states, system.num_inputs
        v = self.B @ theta
        t = np.concatenate([[0.0], np.cumsum(self.D @ theta)])
        x = np.empty((N, n))
        f = np.empty((N, n))
        f_x = np.empty((N, n, n))
        f_u = np.empty((N, n, m))
        f_t = np.empty((N, n))
        x[0] = pb.x0
        f[0], f_x[0], f_u[0], f_t[0] = _jacobians(system, x[0], u[0], t[0], n, m)
        a_w, b_w = self.defect_weights
        eye = self.eye
        for k in range(N - 1):
            known = x[k] + a_w[k] * v[k] * f[k]
            a = b_w[k] * v[k + 1]
            last: list = [None, None]  # [z, (f, f_x, f_u, f_t)] of the last evaluation

            def residual(z, k=k, known=known, a=a, last=last):
                values = _jacobians(system, z, u[k + 1], t[k + 1], n, m)
                last[0], last[1] = z, values
                return z - known - a * values[0], eye - a * values[1]

            start = x[k] + self.h[k] * v[k] * f[k]  # explicit Euler
            try:
                z, _ = scheme.solve_stage(residual, start)
            except StageNotConverged as failure:
                raise _at_knot(failure, system.name, scheme.name, k + 1) from failure
            if last[0] is not z:  # solve_stage returns the iterate it evaluated last; this is a safety net
                residual(z)
            x[k + 1] = z
            f[k + 1], f_x[k + 1], f_u[k + 1], f_t[k + 1] = last[1]
        y, h_x = self._outputs(x)
        target = self.r_bar.copy() if c is None else self._output_warp().apply(c, self.r_bar)
        terms = self._cost_terms(y, target, u, v, c)
        return Trajectory(
            x=x,
            t=t,
            v=v,
            f=f,
            f_x=f_x,
            f_u=f_u,
            f_t=f_t,
            y=y,
            h_x=h_x,
            target=target,
            cost=float(sum(terms.values())),
            cost_terms=terms,
        )

    def _outputs(self, x):
        system = self.system
        C = system.output_matrix
        if C is not None:
            return x @ C.T, np.broadcast_to(C, (x.shape[0],) + C.shape)
        pairs = [system.h_jacobian(xk) for xk in x]
        return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])

    def _output_warp(self):
        """The problem's output warp; only asked for where ``check_point`` has seen ``c`` with one."""
        warp = self.problem.output_warp
        if warp is None:
            raise InputError("c (output-warp parameters) given but the problem has no output warp")
        return warp

    def _cost_terms(self, y, target, u, v, c) -> dict:
        """The problem's quadrature (:meth:`TrackingProblem.quadrature_cost_terms`) plus the regulariser."""
        pb = self.problem
        output_warp = 0.0 if c is None else float(self._output_warp().regularizer(c)[0])
        return {**pb.quadrature_cost_terms(y - target, u, v), "output_warp": output_warp}

    def cost(self, point: Point) -> float:
        return self.simulate(point).cost

    # ---------------------------------------------------------- backward pass
    def gradient(self, point: Point, trajectory: Trajectory | None = None) -> CostateGradient:
        """Costates (16), (17) backward from ``(lambda, mu)(T) = 0`` and the gradients (18), (35)."""
        point = self.check_point(point)
        pb = self.problem
        traj = self.simulate(point) if trajectory is None else trajectory
        u, c = point.u, point.c
        N, n = traj.x.shape
        h, w, v = self.h, self.weights, traj.v
        a, b = self.defect_weights
        scale = self.tracking_scale
        e = traj.y - traj.target
        L_x = 2.0 * scale * np.einsum("kpn,kp->kn", traj.h_x, e @ pb.Q)  # (N, n); Q symmetric
        p = np.zeros((N, n))  # p[N-1] = 0 is the terminal condition; rows 0..N-2 are the intervals
        for j in range(N - 1, 0, -1):
            Aj = traj.f_x[j]
            rhs = w[j] * L_x[j]
            if j < N - 1:
                rhs = rhs + p[j] + a[j] * v[j] * (Aj.T @ p[j])
            p[j - 1] = np.linalg.solve(self.eye - b[j - 1] * v[j] * Aj.T, rhs)
        p_int = p[:-1]
        # Knot averages: lambda_j = (b_{j-1} p_{j-1} + a_j p_j) / w_j, the defects' weights on x_j's rate.
        left = np.zeros((N, n))
        right = np.zeros((N, n))
        left[1:] = b[:, None] * p_int
        right[:-1] = a[:, None] * p_int
        lam = (left + right) / w[:, None]
        dL_dt = w * v * np.einsum("kn,kn->k", traj.f_t, lam)  # (N,)
        mu_int = np.cumsum(dL_dt[::-1])[::-1][1:]  # mu_k = sum_{j > k} dL/dt_j, (N-1,)
        # Knot mu: the same average with the clock's weights.  t_{k+1} - t_k = D_k theta is the warp's,
        # not the scheme's: for the nonparametric warp D is the trapezoid of v, so (D^T mu_int)_j =
        # w_j mu_j, which makes grad_theta = w H_v (13) exactly.
        mu = (np.concatenate([[0.0], 0.5 * h * mu_int]) + np.concatenate([0.5 * h * mu_int, [0.0]])) / w
        lam_f = np.einsum("kn,kn->k", lam, traj.f)
        if pb.effort == "system_time_average":
            H_u_direct = 2.0 / pb.duration * (u @ pb.R_u)
            H_v_direct = np.zeros(N)
        else:
            H_u_direct = 2.0 * v[:, None] * (u @ pb.R_u)
            uRu = np.einsum("km,mn,kn->k", u, pb.R_u, u) if u.shape[1] else np.zeros(N)
            H_v_direct = uRu + 2.0 * pb.R_v * (v - 1.0)
        H_u = H_u_direct + v[:, None] * np.einsum("knm,kn->km", traj.f_u, lam)
        grad_u = w[:, None] * H_u
        grad_v_explicit = w * (H_v_direct + lam_f)
        grad_theta = self.B.T @ grad_v_explicit + self.D.T @ mu_int
        H_v = H_v_direct + lam_f + mu
        grad_c = None
        if c is not None:
            warp = self._output_warp()
            grad_c = warp.tracking_gradient(c, self.r_bar, traj.y, pb.Q, scale * w) + warp.regularizer(c)[1]
        return CostateGradient(
            trajectory=traj,
            p=p_int,
            lam=lam,
            mu_interval=mu_int,
            mu=mu,
            H_u=H_u,
            H_v=H_v,
            grad_u=grad_u,
            grad_theta=grad_theta,
            grad_c=grad_c,
        )

    # -------------------------------------------------- metric and constraints
    def metric(self) -> tuple[np.ndarray, np.ndarray]:
        """Diagonal weights ``(M_u (N,), M_theta (nθ,))`` of the L2 inner product on the free variables.

        ``u`` and a nonparametric ``v`` are functions sampled on the knots: their
        inner product is the quadrature ``sum_k w_k a_k b_k``, so ``grad / w`` is the
        function-space gradient and its norm reads the same on every knot count.
        Parametric ``theta`` and ``c`` are finite-dimensional: Euclidean (weight 1).
        """
        M_u = self.weights
        M_theta = self.theta_metric.copy()
        return M_u, M_theta

    def active_mask(self, point: Point, gradient: CostateGradient, tol: float = 1e-9):
        """``(mask_u (N, m), mask_theta (nθ,))``: True where a bound is active and the gradient pushes outward.

        The bounds are the box ones: ``u_min <= u <= u_max`` and, when the warp's
        :class:`~workbench.warps.time.WarpBounds` has an ``inner_box`` (each knot's ``v`` a
        convex combination of ``theta``: nonparametric, linear, b-spline),
        ``theta_lower <= theta <= theta_upper`` (``v_min``, ``v_max`` on every parameter).
        That box *is* the feasible set ``v_min <= B theta <= v_max`` when ``theta_bounds.box``
        (nonparametric, linear, a b-spline whose nodes are all knots) and a subset of it
        otherwise (a b-spline with a node between knots, where ``theta_i`` may go below
        ``v_min`` while every knot's ``v`` stays above it): there the projected descent stays in
        the inner box, and a parameter on its face with the gradient pushing outward counts as
        active although the rows would let it move; the transcription, which keeps the rows
        unless ``box``, can find a lower cost.  A warp without an inner box (polynomial,
        ``B theta >= v_min`` general rows) is not projected: the descent rejects infeasible
        trials (:meth:`feasible`), and no ``theta`` component is masked.
        """
        pb = self.problem
        mask_u = np.zeros(point.u.shape, bool)
        if pb.u_min is not None:
            mask_u |= (point.u <= pb.u_min + tol) & (gradient.grad_u > 0)
        if pb.u_max is not None:
            mask_u |= (point.u >= pb.u_max - tol) & (gradient.grad_u < 0)
        mask_theta = np.zeros(self.num_theta, bool)
        lower, upper = self.theta_bounds.theta_lower, self.theta_bounds.theta_upper
        if self.projects_theta and lower is not None and upper is not None:  # both set exactly when inner_box
            mask_theta |= (point.theta <= lower + tol) & (gradient.grad_theta > 0)
            mask_theta |= (point.theta >= upper - tol) & (gradient.grad_theta < 0)
        return mask_u, mask_theta

    def project(self, point: Point) -> Point:
        """Clip onto the box bounds: ``u``'s, and ``theta``'s inner box when there is one (see :meth:`active_mask`)."""
        pb = self.problem
        u = point.u
        if pb.u_min is not None or pb.u_max is not None:
            u = np.clip(u, pb.u_min if pb.u_min is not None else -np.inf, pb.u_max if pb.u_max is not None else np.inf)
        theta = point.theta
        if self.projects_theta:
            theta = self.theta_bounds.clip(theta)
        return Point(u, theta, point.c)

    def feasible(self, point: Point) -> bool:
        """``lower <= A theta <= upper``, the rows of :attr:`theta_bounds` (``v_min <= B theta (<= v_max)``
        at every knot, the transcription's constraint), to 1e-12."""
        return self.theta_bounds.feasible(point.theta, slack=1e-12)

    def norm(self, point: Point, gradient: CostateGradient, projected: bool = True) -> float:
        """The L2 norm of the (projected) gradient: ``sqrt(sum g_u^2 / w + sum g_theta^2 / M_theta + |g_c|^2)``."""
        M_u, M_theta = self.metric()
        g_u, g_theta = gradient.grad_u.copy(), gradient.grad_theta.copy()
        if projected:
            mask_u, mask_theta = self.active_mask(point, gradient)
            g_u[mask_u] = 0.0
            g_theta[mask_theta] = 0.0
        total = float(np.sum(g_u**2 / M_u[:, None])) + float(np.sum(g_theta**2 / M_theta))
        if gradient.grad_c is not None:
            total += float(gradient.grad_c @ gradient.grad_c)
        return float(np.sqrt(total))


def _at_knot(failure: StageNotConverged, system: str, scheme: str, knot: int) -> StageNotConverged:
    """The stage solver's failure, said with the system, the knot and what to do about it."""
    if failure.reason == "non-finite":
        message = f"forward pass of {system}: non-finite state at knot {knot} (a diverged Newton step)"
    else:
        detail = "; singular stage Jacobian" if failure.reason == "singular" else ""
        message = (
            f"forward pass of {system}: Newton on the {scheme} stage did not converge at knot {knot} "
            f"(residual {failure.error:.3g}{detail}); the step h v f_x is too stiff"
        )
    return StageNotConverged(message, failure.error, failure.reason)


def _jacobians(system, x, u, t, n, m):
    if not np.all(np.isfinite(x)):
        # A diverged Newton iterate: the system's own solvers would fail less clearly on it.
        raise SolverError(f"forward pass of {system.name}: non-finite state (a diverged trial step)")
    try:
        f, f_x, f_u, f_t = system.f_jacobians(x, u, t)
    except (np.linalg.LinAlgError, FloatingPointError) as error:
        raise SolverError(f"forward pass of {system.name}: {error}") from error
    f = np.asarray(f, float).reshape(n)
    if not np.all(np.isfinite(f)):
        # Said here, with the point: the Newton step would report only "non-finite state" a knot later.
        kind = "NaN" if np.any(np.isnan(f)) else "inf"
        raise SolverError(
            f"forward pass of {system.name}: f returned {kind} at t = {t:.6g} s, "
            f"x = {format_vector(x)}, u = {format_vector(u)}"
        )
    return (
        f,
        np.asarray(f_x, float).reshape(n, n),
        np.asarray(f_u, float).reshape(n, m),
        np.asarray(f_t, float).reshape(n),
    )


def initial_point(problem: TrackingProblem, guess: InitialGuess | None = None) -> Point:
    """The point of ``guess``; by default the identity time warp, zero input and the identity output warp."""
    guess = guess or InitialGuess()
    tau = problem.tau
    N, m = problem.num_points, problem.system.num_inputs
    if guess.theta is not None:
        theta = np.asarray(guess.theta, float).reshape(-1)
    elif guess.v is not None:
        theta = problem.time_warp.fit(np.asarray(guess.v, float).reshape(N), tau)
    else:
        theta = problem.time_warp.identity(tau)
    u = np.zeros((N, m)) if guess.u is None else np.asarray(guess.u, float).reshape(N, m)
    c = None
    if problem.output_warp is not None:
        warp = problem.output_warp
        c = warp.initial_parameters() if guess.c is None else warp.check_initial_parameters(guess.c)
    return Point(u, theta, c)


def gradient_norm(problem: TrackingProblem, point: Point, projected: bool = True) -> float:
    """The L2 norm of the costate gradient at ``point`` (see :meth:`CostateSolver.norm`)."""
    solver = CostateSolver(problem)
    return solver.norm(solver.check_point(point), solver.gradient(point), projected)


def fonc_residual(problem: TrackingProblem, solution, initial: InitialGuess | None = None) -> float:
    """``||grad J(solution)|| / ||grad J(initial)||``: the residual of the FONCs (12)-(13), (28), (35)/(40)-(41).

    ``solution`` is anything with ``u`` (N, m), ``theta`` and ``c`` (a
    :class:`~workbench.optim.solution.TrackingSolution` or a descent result).  The states
    are re-simulated from ``(u, theta)`` by the trapezoid scheme, the costates
    integrated backward, and the gradient taken in the L2 sense (quadrature-weighted
    on the knots, projected on active box bounds, see :meth:`CostateSolver.norm`).
    ``initial`` defaults to the identity time warp, zero input and the identity output warp.
    0 means the point satisfies the paper's optimality conditions for the
    discretised problem; 1 means no better than the initial guess.
    """
    solver = CostateSolver(problem)
    at = solver.check_point(
        Point(
            np.asarray(solution.u, float),
            np.asarray(solution.theta, float),
            None if solution.c is None else np.asarray(solution.c, float),
        )
    )
    start = solver.check_point(initial_point(problem, initial))
    denominator = solver.norm(start, solver.gradient(start))
    if not denominator > 0:
        raise InputError("fonc_residual: the gradient vanishes at the initial guess; the ratio is undefined")
    return solver.norm(at, solver.gradient(at)) / denominator


def polynomial_gradient_via_nu(problem: TrackingProblem, gradient: CostateGradient) -> np.ndarray:
    """``dJ/dxi`` of a polynomial warp by Theorem 2.2: ``i! nu_i(0)`` with ``nu`` from (29).

    (29) gives ``-nu_1' = dH/dv``, ``-nu_i' = nu_{i-1}``, ``nu(T) = 0``, so by Cauchy's
    repeated-integral formula ``nu_i(0) = int_0^T tau^(i-1)/(i-1)! dH/dv dtau``
    (trapezoid on the knots).  With ``w = sum xi_i tau^i`` (26) and ``v_i(0)`` the
    initial values of the chain (27), ``v_1 = w'`` gives ``v_i(0) = i! xi_i``, hence
    ``dJ/dxi_i = i! nu_i(0)``.  Erratum: (28)/(30) print the factor as
    ``diag(1, 1/2, 1/3!, ...)``; the tests check ``i!`` against finite differences.
    Equal to :attr:`CostateGradient.grad_theta` for time-invariant systems; for
    time-varying ones the ``mu`` part differs by the O(h^2) quadrature error of ``D``.
    """
    degree = getattr(problem.time_warp, "polynomial_degree", None)
    if degree is None:
        raise InputError(
            f"polynomial_gradient_via_nu needs a warp of the form (26), theta the monomial coefficients of w "
            f"(a PolynomialWarp), got {problem.time_warp.name}"
        )
    tau, w = problem.tau, problem.quadrature_weights
    i = np.arange(1, int(degree) + 1)
    kernel = tau[:, None] ** (i[None, :] - 1) / np.array([factorial(k - 1) for k in i])[None, :]
    nu0 = kernel.T @ (w * gradient.H_v)
    return np.array([factorial(k) for k in i]) * nu0
