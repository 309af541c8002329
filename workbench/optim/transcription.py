"""Direct transcription of the warped tracking problem into one Drake ``MathematicalProgram``.

Collocation in reference time on the points ``tau_k`` (paper eq. 3), by the problem's scheme
(:mod:`workbench.optim.schemes`: the trapezoid rule, shown here, or separated Hermite-Simpson)::

    x_{k+1} - x_k = h_k/2 (v_k g_k + v_{k+1} g_{k+1}),   g_k = A_x x_k + A_u u_k + A_F F_k,
    R(x_k, u_k, t_k, F_k) = 0,                            v_k = B_k theta,
    t_{k+1} - t_k = D_k theta,   t_0 = 0,   x_0 = x0,      v_min <= v_k <= v_max,

(``A``, ``R`` from :meth:`ControlSystem.transcription_form`, ``B``, ``D`` from the
time warp) and the cost (5)/(34) by the scheme's quadrature (trapezoid, or Simpson).

Why this shape (DEVELOPERS.md measured the costs): every Python callback costs
~70 us plus ~0.1-0.2 us per Jacobian entry, while Drake's own constraint and cost
classes run in C++ inside the solver.  So:

* the collocation defects are bilinear in ``(v, g)`` and are one small
  ``QuadraticConstraint`` per row and interval (C++);
* the only Python callback per knot is the residual ``R`` (for a mechanical system
  the inverse dynamics, ``11 x 41`` for the marionette), returning value and
  Jacobian by the chain rule;
* the tracking cost is a small ``QuadraticCost`` per knot when ``h`` is linear
  (output warps are linear in their parameters for fixed reference samples), else a
  Python cost per knot over the states ``h`` needs;
* the effort ``v ||u||_R^2`` is a symbolic cubic per knot (``ExpressionCost``, C++);
* every binding is kept small: the solver wrapper differentiates each binding
  with dense AutoDiff over that binding's own variables.

The rate bounds ``v_min <= B theta <= v_max`` are what the time warp states
(:meth:`~workbench.warps.time.TimeWarp.theta_bounds`): one bounding box on ``theta`` when its rows
are equivalent to one (nonparametric, linear, a b-spline whose nodes are knots), else one row per
knot.  :meth:`Transcription.solve` picks the engine: SNOPT and IPOPT through
:func:`~workbench.optim.drake_solvers.solve_with_drake` (options, time limit, logs, status), or
Gauss-Newton (:mod:`workbench.optim.gauss_newton`, on :func:`~workbench.optim.program_view.program_view`);
every one returns a :class:`~workbench.optim.solution.TrackingSolution` with a
:class:`~workbench.optim.status.SolveStatus`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram, QuadraticConstraint

from workbench.errors import InputError, SolverError
from workbench.optim.costate import CostateSolver, Point
from workbench.optim.drake_solvers import EvaluationTap, solve_with_drake
from workbench.optim.gauss_newton import GaussNewtonOptions, GaussNewtonRun, GaussNewtonSQP
from workbench.optim.linear_rows import LinearRows, input_rate_rows
from workbench.optim.problem import TrackingProblem
from workbench.optim.program_view import DecisionLayout, program_view
from workbench.optim.rollout import simulate_on_knots
from workbench.optim.schemes import TrapezoidScheme
from workbench.optim.solution import InitialGuess, TrackingSolution
from workbench.optim.status import SolveStatus

__all__ = ["Transcription", "solve", "SOLVERS", "CASADI_SOLVERS"]

#: the solvers of any program
SOLVERS = ("snopt", "ipopt", "gauss_newton")
#: the solvers of a program whose system gives its residual as a CasADi function (``casadi_residual()``)
CASADI_SOLVERS = ("casadi_ipopt",)

#: the cost reported where a term is undefined (a singular output warp): large but finite, so that the
#: solvers' line searches treat it as a very bad trial point.
_UNDEFINED_COST = 1e20


def _autodiff_block(function: Callable, dim_out: int):
    """Wrap ``function(z) -> (value (dim_out,), jacobian (dim_out, len z))`` as a Drake callback.

    Drake calls it with floats (value only) or AutoDiffXd (value and gradient by the chain rule).
    """

    def callback(z):
        if z.dtype == float:
            return function(z)[0]
        values = ExtractValue(z).reshape(-1)
        value, jacobian = function(values)
        return InitializeAutoDiff(value.reshape(dim_out, 1), jacobian @ ExtractGradient(z)).reshape(dim_out)

    return callback


def _scalar_autodiff(function: Callable):
    """Wrap ``function(z) -> (value, gradient (len z,))`` as a Drake cost callback."""

    def callback(z):
        if z.dtype == float:
            return function(z)[0]
        values = ExtractValue(z).reshape(-1)
        value, gradient = function(values)
        return InitializeAutoDiff(np.array([[value]]), gradient.reshape(1, -1) @ ExtractGradient(z))[0, 0]

    return callback


class _QuadraticRow:
    """Accumulates ``sum c_ab z_a z_b + sum c_a z_a`` over unique Drake variables."""

    __slots__ = ("index", "variables", "bilinear", "linear")

    def __init__(self):
        self.index = {}
        self.variables = []
        self.bilinear = []
        self.linear = []

    def _slot(self, var) -> int:
        key = var.get_id()
        slot = self.index.get(key)
        if slot is None:
            slot = len(self.variables)
            self.index[key] = slot
            self.variables.append(var)
        return slot

    def add_bilinear(self, coefficient: float, a, b):
        self.bilinear.append((coefficient, self._slot(a), self._slot(b)))

    def add_linear(self, coefficient: float, a):
        self.linear.append((coefficient, self._slot(a)))

    def matrices(self):
        size = len(self.variables)
        Q = np.zeros((size, size))
        b = np.zeros(size)
        for c, i, j in self.bilinear:
            # 0.5 z'Qz convention: a term c z_i z_j puts c on both (i, j) and (j, i).
            Q[i, j] += c
            Q[j, i] += c
        for c, i in self.linear:
            b[i] += c
        return Q, b, np.array(self.variables)


class Transcription:
    """The program for one :class:`~workbench.optim.problem.TrackingProblem`; build once, solve from many guesses."""

    def __init__(self, problem: TrackingProblem, rollout: str = "continuous"):
        """``rollout``: how missing initial states are filled: ``"continuous"`` (an accurate ODE
        solution of (3)) or ``"discrete"`` (this transcription's own trapezoid steps, so the
        guess satisfies every defect exactly: the better start for stiff, lightly damped systems)."""
        if rollout not in ("continuous", "discrete"):
            raise InputError(f"rollout must be 'continuous' or 'discrete', got {rollout!r}")
        self.rollout = rollout
        self.problem = problem
        self._gauss_newton: GaussNewtonSQP | None = None  # built on the first gauss_newton solve
        self._casadi: Any = (
            None  # the CasADi program (workbench.optim.casadi_ipopt), built on the first casadi_ipopt solve
        )
        build_start = time.perf_counter()
        self._build()
        self.build_seconds = time.perf_counter() - build_start

    # ------------------------------------------------------------------ build
    def _build(self):
        """The program, in the order its constraints and costs are added (the solvers' row order)."""
        pb = self.problem
        self.form = pb.system.transcription_form()
        self.scheme = pb.scheme
        self.tau = pb.tau
        self.weights = pb.quadrature_weights
        self.B, self.D = pb.time_warp.matrices(self.tau)
        self.r_bar = pb.reference_on_knots()
        self.prog = MathematicalProgram()
        self._add_variables()
        self._find_layout()
        self._add_boundary_and_warp_constraints()
        self._add_variable_bounds()
        self._add_input_rate_rows()
        self._add_collocation_defects()
        self._add_residuals()
        self._add_tracking_cost()
        self._add_effort_cost()
        self._add_time_warp_cost()
        self._add_output_warp_cost()
        # One callback for the program's lifetime (Drake cannot remove one); each Drake solve listens to it.
        self._tap = EvaluationTap.attach(self.prog)

    def _add_variables(self):
        """``X`` (N, n), ``U`` (N, m), ``F`` (N, nF), ``T`` (N,), ``theta`` (nθ,), ``C_vars`` (nc,) or None;
        and the output warp's affine map ``target_k = A_out[k] c + b_out[k]``."""
        pb, prog = self.problem, self.prog
        system = pb.system
        N, n, m, p = pb.num_points, system.num_states, system.num_inputs, system.num_outputs
        self.X = prog.NewContinuousVariables(N, n, "x")
        self.U = prog.NewContinuousVariables(N, m, "u") if m else np.zeros((N, 0), dtype=object)
        self.F = prog.NewContinuousVariables(N, self.form.num_auxiliary, "F")
        self.T = prog.NewContinuousVariables(N, "t")
        self.theta = prog.NewContinuousVariables(self.B.shape[1], "theta")
        warp = pb.output_warp
        if warp is not None:
            self.C_vars = prog.NewContinuousVariables(warp.num_parameters, "c")
            self.A_out, self.b_out = warp.linear_map(self.r_bar)
        else:
            self.C_vars = None
            self.A_out, self.b_out = np.zeros((N, p, 0)), self.r_bar

    def _find_layout(self):
        """``layout``: where each block of variables sits in the decision vector ``z``."""
        pb = self.problem
        find = self.prog.FindDecisionVariableIndices
        N, n, m, nF = pb.num_points, pb.system.num_states, pb.system.num_inputs, self.form.num_auxiliary
        self.layout = DecisionLayout.of(
            x=np.array(find(self.X.reshape(-1))).reshape(N, n),
            u=np.array(find(self.U.reshape(-1))).reshape(N, m) if m else np.zeros((N, 0), int),
            F=np.array(find(self.F.reshape(-1))).reshape(N, nF),
            t=np.array(find(self.T)),
            theta=np.array(find(self.theta)),
            c=None if self.C_vars is None else np.array(find(self.C_vars)),
        )

    def _add_input_rate_rows(self):
        """``|u_{j+1} - u_j| <= u_rate_max (t_{j+1} - t_j)`` (:func:`~workbench.optim.linear_rows.input_rate_rows`)
        as one sparse linear constraint over the inputs and times; ``linear_rows`` keeps them over ``z``."""
        pb, prog = self.problem, self.prog
        num_vars = prog.num_vars()
        if pb.u_rate_max is None or not pb.system.num_inputs:
            self.linear_rows = LinearRows.empty(num_vars)
            return
        self.linear_rows = rows = input_rate_rows(self.layout.u, self.layout.t, pb.u_rate_max, num_vars, self.tau)
        if rows.num_rows:
            columns = np.unique(rows.A.indices)
            prog.AddLinearConstraint(
                rows.A[:, columns].tocsc(), rows.lower, rows.upper, prog.decision_variables()[columns]
            ).evaluator().set_description("input rate")

    def _add_boundary_and_warp_constraints(self):
        """``x_0 = x0``, ``t_0 = 0``; the rate bounds ``v_min <= B theta <= v_max`` as the time warp states
        them (:meth:`~workbench.warps.time.TimeWarp.theta_bounds`: a box on ``theta``, else one row per
        knot over its support); ``t_{k+1} - t_k = D_k theta``."""
        pb, prog, theta, T = self.problem, self.prog, self.theta, self.T
        prog.AddBoundingBoxConstraint(pb.x0, pb.x0, self.X[0])
        prog.AddBoundingBoxConstraint(0.0, 0.0, T[0])
        # Asked once: the Gauss-Newton view (program_view) reads it from here.
        self.warp_bounds = rates = pb.time_warp.theta_bounds(self.tau, pb.v_min, pb.v_max)
        if rates.box:
            prog.AddBoundingBoxConstraint(rates.theta_lower, rates.theta_upper, theta)
        else:
            for row, lower, upper in zip(rates.A, rates.lower, rates.upper):
                support = np.flatnonzero(row)
                prog.AddLinearConstraint(row[support].reshape(1, -1), [lower], [upper], theta[support])
        D = self.D
        for k in range(pb.num_points - 1):
            support = np.flatnonzero(D[k])
            coefficients = np.concatenate([[1.0, -1.0], -D[k, support]])
            prog.AddLinearEqualityConstraint(
                coefficients.reshape(1, -1), [0.0], np.concatenate([[T[k + 1], T[k]], theta[support]])
            )

    def _add_variable_bounds(self):
        """The problem's bounds on the inputs (and ``u_0 = u_initial``), the states after ``x_0``, ``c`` and
        ``|F| <= F_max``."""
        pb, prog = self.problem, self.prog
        N, n, m = pb.num_points, pb.system.num_states, pb.system.num_inputs
        if m and (pb.u_min is not None or pb.u_max is not None):
            lower = -np.inf * np.ones(m) if pb.u_min is None else pb.u_min
            upper = np.inf * np.ones(m) if pb.u_max is None else pb.u_max
            for k in range(N):
                prog.AddBoundingBoxConstraint(lower, upper, self.U[k])
        if m and pb.u_initial is not None:
            prog.AddBoundingBoxConstraint(pb.u_initial, pb.u_initial, self.U[0])
        if pb.x_min is not None or pb.x_max is not None:
            lower = -np.inf * np.ones(n) if pb.x_min is None else pb.x_min
            upper = np.inf * np.ones(n) if pb.x_max is None else pb.x_max
            for k in range(1, N):
                prog.AddBoundingBoxConstraint(lower, upper, self.X[k])
        C_vars = self.C_vars
        if C_vars is not None and (pb.c_min is not None or pb.c_max is not None):
            lower = -np.inf * np.ones(C_vars.size) if pb.c_min is None else pb.c_min
            upper = np.inf * np.ones(C_vars.size) if pb.c_max is None else pb.c_max
            prog.AddBoundingBoxConstraint(lower, upper, C_vars)
        if pb.F_max is not None:
            for k in range(N):
                prog.AddBoundingBoxConstraint(-pb.F_max, pb.F_max, self.F[k])

    def _add_collocation_defects(self):
        """The scheme's defects (3): one bilinear row in ``(theta, x, u, F)`` per state and defect row.

        Row ``r`` of :meth:`~workbench.optim.schemes.TrapezoidScheme.defect_terms`, state ``i``:
        ``sum_p alpha_rp x_p[i] + sum_p beta_rp (B_p theta) (A_x[i] x_p + A_u[i] u_p + A_F[i] F_p)``.
        """
        pb, prog, form, B = self.problem, self.prog, self.form, self.B
        X, U, F, theta = self.X, self.U, self.F, self.theta
        n, m = pb.system.num_states, pb.system.num_inputs
        A_x, A_u, A_F = form.A_x, form.A_u, form.A_F
        rows = []
        for i in range(n):
            rows.append(
                (
                    [(A_x[i, j], j) for j in np.flatnonzero(A_x[i])],
                    [(A_u[i, j], j) for j in np.flatnonzero(A_u[i])] if m else [],
                    [(A_F[i, j], j) for j in np.flatnonzero(A_F[i])],
                )
            )
        terms = pb.scheme.defect_terms(self.tau)
        x_terms = [[] for _ in range(terms.num_rows)]
        g_terms = [[] for _ in range(terms.num_rows)]
        for r, point, coefficient in zip(terms.x_rows, terms.x_points, terms.x_coefficients):
            x_terms[r].append((int(point), float(coefficient)))
        for r, point, coefficient in zip(terms.g_rows, terms.g_points, terms.g_coefficients):
            g_terms[r].append((int(point), float(coefficient)))
        indefinite = QuadraticConstraint.HessianType.kIndefinite
        for r in range(terms.num_rows):
            for i in range(n):
                row = _QuadraticRow()
                for point, coefficient in x_terms[r]:
                    row.add_linear(coefficient, X[point, i])
                for point, beta in g_terms[r]:
                    for s in np.flatnonzero(B[point]):
                        scale = beta * B[point, s]
                        for coefficient, j in rows[i][0]:
                            row.add_bilinear(scale * coefficient, theta[s], X[point, j])
                        for coefficient, j in rows[i][1]:
                            row.add_bilinear(scale * coefficient, theta[s], U[point, j])
                        for coefficient, j in rows[i][2]:
                            row.add_bilinear(scale * coefficient, theta[s], F[point, j])
                Q, b, variables = row.matrices()
                prog.AddQuadraticConstraint(Q, b, 0.0, 0.0, variables, indefinite)

    def _add_residuals(self):
        """``R(x_k, u_k, t_k, F_k) = 0`` at every knot: symbolic ``F = f`` for an explicit system, else the
        one Python callback per knot (value and Jacobian by the chain rule)."""
        pb, prog, form = self.problem, self.prog, self.form
        system = pb.system
        X, U, F, T = self.X, self.U, self.F, self.T
        m, nF = system.num_inputs, form.num_auxiliary
        idx = np.asarray(form.state_indices)
        n_sub = idx.size
        uses_u = bool(form.uses_input and m)
        uses_t = bool(form.uses_time)

        def residual_block(z):
            x_sub = z[:n_sub]
            offset = n_sub
            u_k = z[offset : offset + m] if uses_u else np.zeros(m)
            offset += m if uses_u else 0
            t_k = z[offset] if uses_t else 0.0
            offset += 1 if uses_t else 0
            F_k = z[offset : offset + nF]
            R, R_x, R_u, R_t, R_F = form.residual(x_sub, u_k, t_k, F_k)
            blocks = [R_x]
            if uses_u:
                blocks.append(np.asarray(R_u).reshape(nF, m))
            if uses_t:
                blocks.append(np.asarray(R_t).reshape(nF, 1))
            blocks.append(R_F)
            return np.asarray(R, float), np.hstack(blocks)

        residual_callback = _autodiff_block(residual_block, nF)
        zeros = np.zeros(nF)
        symbolic = None
        if system.implicit_form() is None:
            with np.errstate(all="ignore"):
                symbolic = system.f_symbolic(X[0], U[0], T[0])
        for k in range(pb.num_points):
            if symbolic is not None:
                with np.errstate(all="ignore"):  # numpy flags object-array arithmetic spuriously
                    expressions = F[k] - system.f_symbolic(X[k], U[k], T[k])
                prog.AddConstraint(np.array([e == 0 for e in expressions]).reshape(-1, 1))
                continue
            parts = [X[k, idx]]
            if uses_u:
                parts.append(U[k])
            if uses_t:
                parts.append([T[k]])
            parts.append(F[k])
            prog.AddConstraint(residual_callback, zeros, zeros, np.concatenate(parts), description=f"residual[{k}]")

    def _add_tracking_cost(self):
        """``omega_k ||h(x_k) - A_out[k] c - b_out[k]||_Q^2`` per knot: a ``QuadraticCost`` for a linear ``h``,
        else a Python cost over the states ``h`` reads."""
        pb, prog = self.problem, self.prog
        system = pb.system
        X, C_vars, A_out, b_out, weights = self.X, self.C_vars, self.A_out, self.b_out, self.weights
        N, n = pb.num_points, system.num_states
        tracking_scale = pb.tracking_scale
        Qw = pb.Q
        C_lin = system.output_matrix
        if C_lin is not None:
            cols = np.flatnonzero(np.any(C_lin != 0, axis=0))
            for k in range(N):
                G = np.hstack([C_lin[:, cols], -A_out[k]])
                omega = tracking_scale * weights[k]
                if omega == 0:
                    continue
                GQ = G.T @ Qw
                variables = X[k, cols] if C_vars is None else np.concatenate([X[k, cols], C_vars])
                prog.AddQuadraticCost(
                    2 * omega * GQ @ G,
                    -2 * omega * GQ @ b_out[k],
                    omega * b_out[k] @ Qw @ b_out[k],
                    variables,
                    is_convex=True,
                )
            return
        out_idx = np.asarray(system.output_state_indices)

        def make_tracking(k):
            omega = tracking_scale * weights[k]
            A_k, b_k = A_out[k], b_out[k]
            n_out = out_idx.size

            def tracking(z):
                x = np.zeros(n)
                x[out_idx] = z[:n_out]
                y, h_x = system.h_jacobian(x)
                e = y - A_k @ z[n_out:] - b_k
                Qe = Qw @ e
                gradient = np.concatenate([2 * omega * (h_x[:, out_idx].T @ Qe), -2 * omega * (A_k.T @ Qe)])
                return omega * float(e @ Qe), gradient

            return tracking

        for k in range(N):
            if weights[k] == 0:
                continue
            variables = X[k, out_idx] if C_vars is None else np.concatenate([X[k, out_idx], C_vars])
            prog.AddCost(_scalar_autodiff(make_tracking(k)), variables, description=f"tracking[{k}]")

    def _add_effort_cost(self):
        """The effort: ``w_k v_k u_k' R_u u_k`` (5) per knot as a symbolic cubic, or the averaged (7) quadratic."""
        pb, prog, B, theta, U, weights = self.problem, self.prog, self.B, self.theta, self.U, self.weights
        m = pb.system.num_inputs
        R_u = pb.R_u
        if not (m and np.any(R_u != 0)):
            return
        for k in range(pb.num_points):
            if pb.effort == "system_time_average":
                omega = weights[k] / pb.duration
                prog.AddQuadraticCost(2 * omega * R_u, np.zeros(m), U[k], is_convex=True)
            else:
                support = np.flatnonzero(B[k])
                v_k = sum(B[k, s] * theta[s] for s in support)
                with np.errstate(all="ignore"):
                    prog.AddCost(weights[k] * v_k * (U[k] @ R_u @ U[k]))

    def _add_time_warp_cost(self):
        """``R_v sum_k w_k (v_k - 1)^2``: one small cost per knot where ``theta`` is ``v`` (``B = I``), else one
        quadratic in ``theta``."""
        pb, prog, B, theta, weights = self.problem, self.prog, self.B, self.theta, self.weights
        if not (pb.R_v > 0 and pb.effort != "system_time_average"):
            return
        N = pb.num_points
        if B.shape == (N, N) and np.array_equal(B, np.eye(N)):
            for k in range(N):
                omega = pb.R_v * weights[k]
                prog.AddQuadraticCost(
                    np.array([[2 * omega]]), np.array([-2 * omega]), omega, theta[k : k + 1], is_convex=True
                )
        else:
            Wd = weights[:, None] * B
            prog.AddQuadraticCost(
                2 * pb.R_v * B.T @ Wd, -2 * pb.R_v * Wd.sum(axis=0), pb.R_v * weights.sum(), theta, is_convex=True
            )

    def _add_output_warp_cost(self):
        """The output warp's regulariser (37) over ``c`` (a Python cost; huge at a singular warp)."""
        if self.C_vars is None:
            return
        warp = self.problem.output_warp

        def regularizer(z):
            try:
                value, gradient = warp.regularizer(z)
            except InputError:
                # A trial step reached a singular warp, where (37) is infinite: report a huge cost
                # so that the solver's line search backs off, instead of aborting the solve.
                return _UNDEFINED_COST, np.zeros(z.size)
            return float(value), np.asarray(gradient, float)

        self.prog.AddCost(_scalar_autodiff(regularizer), self.C_vars, description="output_warp")

    # ------------------------------------------------------------ evaluation
    def unpack(self, z: np.ndarray) -> dict:
        """Split a decision vector into named arrays."""
        L = self.layout
        out = {"x": z[L.x], "u": z[L.u], "F": z[L.F], "t": z[L.t], "theta": z[L.theta]}
        out["c"] = None if L.c is None else z[L.c]
        return out

    def outputs(self, x: np.ndarray) -> np.ndarray:
        """(N, p) ``h(x_k)``."""
        return self.problem.system.outputs(x)

    def target(self, c: np.ndarray | None) -> np.ndarray:
        """(N, p) the warped reference ``s_c(r_bar(tau_k))``."""
        if c is None:
            return self.b_out.copy()
        return np.einsum("kpc,c->kp", self.A_out, c) + self.b_out

    def cost_terms(self, x, u, theta, c) -> dict:
        """The cost (5)/(34)/(7) split into its terms, by the same quadrature as the program."""
        pb = self.problem
        terms = pb.quadrature_cost_terms(self.outputs(x) - self.target(c), u, self.B @ theta)
        warp = pb.output_warp
        if c is None or warp is None:
            output_warp = 0.0
        else:
            try:
                output_warp = float(warp.regularizer(c)[0])
            except InputError:
                output_warp = _UNDEFINED_COST
        return {**terms, "output_warp": output_warp}

    def cost(self, z: np.ndarray) -> float:
        parts = self.unpack(z)
        return float(sum(self.cost_terms(parts["x"], parts["u"], parts["theta"], parts["c"]).values()))

    # ----------------------------------------------------------- initial guess
    def initial_vector(self, guess: InitialGuess | None = None) -> np.ndarray:
        """The decision vector of ``guess``; missing states come from simulating (3) under the guessed inputs."""
        pb = self.problem
        guess = guess or InitialGuess()
        system = pb.system
        N, m = pb.num_points, system.num_inputs
        tau = self.tau
        if guess.theta is not None:
            theta = np.asarray(guess.theta, float).reshape(self.B.shape[1])
        elif guess.v is not None:
            theta = pb.time_warp.fit(np.asarray(guess.v, float).reshape(N), tau)
        else:
            theta = pb.time_warp.identity(tau)
        pb.check_time_warp_parameters(theta)
        v = self.B @ theta
        if np.any(v < pb.v_min - 1e-12):
            raise InputError(f"initial guess: v = w' falls to {v.min():.4g} < v_min = {pb.v_min}")
        u = np.zeros((N, m)) if guess.u is None else np.asarray(guess.u, float).reshape(N, m)
        t = np.concatenate([[0.0], np.cumsum(self.D @ theta)])
        if pb.output_warp is not None:
            # A given c is checked before the rollout and any solve: a singular initial M is refused
            # (README), not solved on.
            c = (
                pb.output_warp.initial_parameters()
                if guess.c is None
                else pb.output_warp.check_initial_parameters(guess.c)
            )
        else:
            c = None
        if guess.x is not None:
            x = np.asarray(guess.x, float).reshape(N, system.num_states)
        else:
            x = (
                self._discrete_rollout(u, theta)
                if self.rollout == "discrete"
                else simulate_on_knots(system, pb.x0, tau, u, v)[0]
            )
        F = np.array([self._auxiliary(x[k], u[k], t[k]) for k in range(N)])
        z = np.zeros(self.prog.num_vars())
        L = self.layout
        z[L.x], z[L.u], z[L.F], z[L.t], z[L.theta] = x, u, F, t, theta
        if c is not None:
            z[L.c] = c
        return z

    def _discrete_rollout(self, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """States that satisfy this transcription's own trapezoid defects under ``(u, theta)``.

        A continuous-time rollout misses the discrete dynamics by the collocation error, which for a
        stiff, lightly damped system is large; starting exactly feasible lets the solver spend its
        first iterations on the cost rather than on restoring feasibility.  Falls back to an
        accurate ODE solution if the implicit trapezoid step fails to converge.
        """
        pb = self.problem
        if not isinstance(pb.scheme, TrapezoidScheme):
            return self._scheme_rollout(u, theta)
        try:
            return (
                CostateSolver(pb)
                .simulate(Point(u, theta, None if pb.output_warp is None else pb.output_warp.initial_parameters()))
                .x
            )
        except (SolverError, InputError):
            return simulate_on_knots(pb.system, pb.x0, self.tau, u, self.B @ theta)[0]

    def _scheme_rollout(self, u: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """The scheme's own forward pass (the Gauss-Newton rollout, stage by stage), from an ODE start."""
        pb = self.problem
        x = simulate_on_knots(pb.system, pb.x0, self.tau, u, self.B @ theta)[0]
        t = np.concatenate([[0.0], np.cumsum(self.D @ theta)])
        z = np.zeros(self.prog.num_vars())
        L = self.layout
        z[L.x], z[L.u], z[L.t], z[L.theta] = x, u, t, theta
        z[L.F] = np.array([self._auxiliary(x[k], u[k], t[k]) for k in range(pb.num_points)])
        rolled = self.gauss_newton().rollout(z)
        return x if rolled is None else rolled[L.x]

    def _auxiliary(self, x, u, t) -> np.ndarray:
        form = self.form
        idx = form.state_indices
        zero = np.zeros(form.num_auxiliary)
        R0, _, _, _, R_F = form.residual(x[idx], u, t, zero)
        return -np.linalg.solve(R_F, R0)

    # ------------------------------------------------------------------ solve
    def gauss_newton(self) -> GaussNewtonSQP:
        """The Gauss-Newton SQP of this program (built once, on first use): its rollout, reduced gradient, solve."""
        if self._gauss_newton is None:
            self._gauss_newton = GaussNewtonSQP(program_view(self))
        return self._gauss_newton

    def _solve_gauss_newton(
        self, z0, initial_cost, max_iterations, tolerance, progress, progress_seconds, time_limit, solver_options
    ) -> GaussNewtonRun:
        fields = dict(max_iterations=int(max_iterations), tolerance=float(tolerance), time_limit=time_limit)
        known = set(GaussNewtonOptions.__dataclass_fields__)
        for key, value in (solver_options or {}).items():
            if key not in known:
                raise SolverError(f"unknown gauss_newton option {key!r}; choose from {sorted(known)}")
            fields[key] = value
        options = GaussNewtonOptions(**fields)
        options.check()
        engine = self.gauss_newton()
        started = time.perf_counter()
        try:
            return engine.solve(z0, options, progress=progress, progress_seconds=progress_seconds)
        except (SolverError, RuntimeError, np.linalg.LinAlgError) as error:
            # Reported, not raised (as for SNOPT and IPOPT): the guess comes back with the reason.
            return GaussNewtonRun(
                z=z0,
                status=SolveStatus.FAILED,
                message=f"{type(error).__name__}: {error}",
                iterations=0,
                cost_history=[initial_cost],
                violation_history=[self.constraint_violation(z0)],
                seconds_history=[0.0],
                seconds=time.perf_counter() - started,
            )

    def _solve_casadi_ipopt(
        self, z0, initial_cost, max_iterations, tolerance, progress, progress_seconds, time_limit, solver_options
    ) -> TrackingSolution:
        from workbench.optim.casadi_ipopt import casadi_program, solve_casadi_ipopt

        if self._casadi is None:
            self._casadi = casadi_program(self)
        options = {
            (key if key.startswith("ipopt.") else f"ipopt.{key}"): value
            for key, value in (solver_options or {}).items()
        }
        run = solve_casadi_ipopt(
            self,
            z0,
            time_limit=time_limit,
            max_iterations=max_iterations,
            tolerance=tolerance,
            program=self._casadi,
            options=options,
            progress=progress,
            progress_seconds=progress_seconds,
        )
        z, message = run.z, f"IPOPT (CasADi, exact Hessians): {run.ipopt_status} after {run.iterations} iterations"
        costs, stamps, violations = list(run.cost_history), list(run.seconds_history), list(run.violation_history)
        seconds = run.seconds
        if run.violation > GaussNewtonOptions.feasibility_tolerance:
            # The last iterate and the cheapest nearly feasible one passed on the way, each projected onto the
            # constraints: the cheaper of those that get there (an interior-point path is not monotone).
            started = time.perf_counter()
            engine = self.gauss_newton()
            candidates = [("last iterate", run.z, run.cost, run.violation)]
            i = run.best_index
            if run.best_z is not None and i is not None and i != len(costs) - 1:
                candidates.append((f"iterate {i}", run.best_z, costs[i], violations[i]))
            projected = []
            for name, point, cost, violation in candidates:
                moved, left = engine.project(point)
                # the cheaper of those on the constraints (1e-6), else the nearer
                projected.append((left > 1e-6, float(self.cost(moved)), left, name, moved, cost, violation))
            seconds += time.perf_counter() - started
            _, moved_cost, left, name, moved, cost, violation = min(
                projected, key=lambda entry: (entry[0], entry[2] if entry[0] else entry[1])
            )
            if left < run.violation:
                message += (
                    f"; its {name}, {violation:.1e} off the constraints, projected onto them (to "
                    f"{left:.1e}): cost {cost:.6g} -> {moved_cost:.6g}"
                )
                z = moved
                # The projection is the solve's last step: on record as one more point of the histories.
                costs.append(moved_cost)
                stamps.append(seconds)
                violations.append(left)
        return self._solution(
            z, "casadi_ipopt", run.status, message, run.iterations, seconds, initial_cost, costs, stamps, violations
        )

    def _solution(
        self,
        z,
        solver,
        status,
        message,
        iterations,
        seconds,
        initial_cost,
        history,
        history_seconds,
        violation_history=(),
    ) -> TrackingSolution:
        """The :class:`TrackingSolution` of decision vector ``z`` with what the solver reported."""
        parts = self.unpack(z)
        terms = self.cost_terms(parts["x"], parts["u"], parts["theta"], parts["c"])
        return TrackingSolution(
            tau=self.tau.copy(),
            x=parts["x"],
            u=parts["u"],
            v=self.B @ parts["theta"],
            w=parts["t"],
            theta=parts["theta"],
            c=parts["c"],
            y=self.outputs(parts["x"]),
            target=self.target(parts["c"]),
            cost=float(sum(terms.values())),
            cost_terms=terms,
            initial_cost=initial_cost,
            solver=solver,
            status=status,
            message=message,
            iterations=iterations,
            solve_seconds=seconds,
            cost_history=history,
            cost_history_seconds=history_seconds,
            violation_history=list(violation_history),
            max_constraint_violation=self.constraint_violation(z),
            F=parts["F"],
        )

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` (num_vars,): the intersection of the program's bounding-box constraints."""
        prog = self.prog
        lower, upper = -np.inf * np.ones(prog.num_vars()), np.inf * np.ones(prog.num_vars())
        for binding in prog.bounding_box_constraints():
            index = np.asarray(prog.FindDecisionVariableIndices(binding.variables()))
            lower[index] = np.maximum(lower[index], binding.evaluator().lower_bound())
            upper[index] = np.minimum(upper[index], binding.evaluator().upper_bound())
        return lower, upper

    def constraint_violation(self, z: np.ndarray) -> float:
        """The largest violation of any constraint at ``z``."""
        worst = 0.0
        prog = self.prog
        for binding in prog.GetAllConstraints():
            value = prog.EvalBinding(binding, z)
            lower = binding.evaluator().lower_bound()
            upper = binding.evaluator().upper_bound()
            worst = max(worst, float(np.max(np.maximum(lower - value, value - upper), initial=0.0)))
        return worst

    def solve(
        self,
        guess: InitialGuess | None = None,
        solver: str = "snopt",
        max_iterations: int = 3000,
        tolerance: float = 1e-6,
        progress: Callable[[int, float, float], None] | None = None,
        progress_seconds: float = 10.0,
        record_history: bool = True,
        time_limit: float | None = None,
        solver_options: dict | None = None,
    ) -> TrackingSolution:
        """Solve from ``guess`` with ``solver`` (``"snopt"``, ``"ipopt"``, ``"gauss_newton"`` or ``"casadi_ipopt"``).

        SNOPT and IPOPT run through Drake (:func:`~workbench.optim.drake_solvers.solve_with_drake`:
        their options, the time limit and the logs; Drake gives IPOPT no Hessian); ``"gauss_newton"`` is
        the workbench's structure-exploiting SQP on this same program (:mod:`workbench.optim.gauss_newton`),
        and ``solver_options`` then names fields of :class:`~workbench.optim.gauss_newton.GaussNewtonOptions`
        (for SNOPT and IPOPT they are the solver's own options, set after and over the defaults).
        ``"casadi_ipopt"`` is IPOPT with the exact Hessian of the Lagrangian on this program rebuilt in
        CasADi (:mod:`workbench.optim.casadi_ipopt`; the system must give ``casadi_residual()``);
        ``solver_options`` are IPOPT's options (``"mu_strategy"`` or ``"ipopt.mu_strategy"``).  IPOPT
        stopped by a limit ends a little off the constraints (its iterates are feasible only in the
        limit): that last iterate is moved onto them by
        :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.project` (minimum-norm Newton steps; the
        message gives the violation and the cost before and after).

        ``time_limit`` [s] stops the solver (status ``time_limit``).
        ``progress(count, cost, elapsed_seconds)`` (``count``: function evaluations for SNOPT and IPOPT,
        iterations for ``gauss_newton``) is called every ``progress_seconds`` of wall time at most (at
        the next function evaluation).  A solver failure is reported in the returned solution (its
        :class:`~workbench.optim.status.SolveStatus` and message), not raised.
        """
        name = str(solver).lower()
        if name not in SOLVERS + CASADI_SOLVERS:
            raise SolverError(f"unknown solver {solver!r}; choose one of {list(SOLVERS + CASADI_SOLVERS)}")
        z0 = self.initial_vector(guess)
        initial_cost = self.cost(z0)
        if name == "casadi_ipopt":
            return self._solve_casadi_ipopt(
                z0, initial_cost, max_iterations, tolerance, progress, progress_seconds, time_limit, solver_options
            )
        if name == "gauss_newton":
            run = self._solve_gauss_newton(
                z0, initial_cost, max_iterations, tolerance, progress, progress_seconds, time_limit, solver_options
            )
            status, message = _gauss_newton_status(run.status, run.message)
            return self._solution(
                run.z,
                name,
                status,
                message,
                run.iterations,
                run.seconds,
                initial_cost,
                list(run.cost_history),
                list(run.seconds_history),
                list(run.violation_history),
            )
        report = solve_with_drake(
            self.prog,
            z0,
            name,
            tap=self._tap,
            cost=self.cost,
            initial_cost=initial_cost,
            max_iterations=max_iterations,
            tolerance=tolerance,
            time_limit=time_limit,
            solver_options=solver_options,
            free_variables=self._free_variables(),
            progress=progress,
            progress_seconds=progress_seconds,
            record_history=record_history,
        )
        return self._solution(
            report.z,
            name,
            report.status,
            report.message,
            report.iterations,
            report.seconds,
            initial_cost,
            report.cost_history,
            report.cost_history_seconds,
        )

    def _free_variables(self) -> int:
        """The program's free degrees of freedom: inputs and warp on every knot, and ``c``."""
        pb = self.problem
        return pb.num_points * (pb.system.num_inputs + 1) + (0 if self.C_vars is None else self.C_vars.size)


def _gauss_newton_status(status, message: str) -> tuple[SolveStatus, str]:
    """Gauss-Newton's status as a :class:`SolveStatus` (a string of one's value is accepted); an
    unknown one is ``failed``, its name kept at the head of the message."""
    try:
        return SolveStatus(str(status)), message
    except ValueError:
        return SolveStatus.FAILED, f"{status}: {message}"


def solve(problem: TrackingProblem, guess: InitialGuess | None = None, **options) -> TrackingSolution:
    """Build the transcription of ``problem`` and solve it once (see :meth:`Transcription.solve`)."""
    return Transcription(problem).solve(guess, **options)
