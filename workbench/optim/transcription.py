"""Direct transcription of the warped tracking problem into one Drake ``MathematicalProgram``.

Trapezoidal collocation in reference time on the knots ``tau_k`` (paper eq. 3)::

    x_{k+1} - x_k = h_k/2 (v_k g_k + v_{k+1} g_{k+1}),   g_k = A_x x_k + A_u u_k + A_F F_k,
    R(x_k, u_k, t_k, F_k) = 0,                            v_k = B_k theta,
    t_{k+1} - t_k = D_k theta,   t_0 = 0,   x_0 = x0,      v_min <= v_k <= v_max,

(``A``, ``R`` from :meth:`ControlSystem.transcription_form`, ``B``, ``D`` from the
time warp) and the cost (5)/(34) by the trapezoid rule.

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
"""

from __future__ import annotations

import collections
import os
import re
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import (
    CommonSolverOption,
    IpoptSolver,
    MathematicalProgram,
    QuadraticConstraint,
    SnoptSolver,
    SolverOptions,
)

from workbench.errors import InputError, SolverError
from workbench.optim.problem import TrackingProblem
from workbench.optim.rollout import simulate_on_knots
from workbench.optim.solution import InitialGuess, TrackingSolution
from workbench.warps.time import NonparametricWarp

__all__ = ["Transcription", "solve", "SOLVERS"]

SOLVERS = ("snopt", "ipopt", "gauss_newton")

#: how many recent evaluation points a time-limited SNOPT solve keeps, to return the last major iterate.
_RECENT_POINTS = 64


class _TimeLimitReached(Exception):
    """Raised inside a solver callback to stop a solve at the workbench's time limit."""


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


@dataclass
class _Layout:
    """Indices of each block of variables in the program's decision vector."""

    x: np.ndarray
    u: np.ndarray
    F: np.ndarray
    t: np.ndarray
    theta: np.ndarray
    c: np.ndarray | None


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
        build_start = time.perf_counter()
        self._build()
        self.build_seconds = time.perf_counter() - build_start

    # ------------------------------------------------------------------ build
    def _build(self):
        pb = self.problem
        system = pb.system
        form = system.transcription_form()
        self.form = form
        n, m, p = system.num_states, system.num_inputs, system.num_outputs
        nF = form.num_auxiliary
        N = pb.num_knots
        tau = pb.tau
        self.tau = tau
        h = np.diff(tau)
        weights = pb.quadrature_weights
        self.weights = weights
        B, D = pb.time_warp.matrices(tau)
        self.B, self.D = B, D
        ntheta = B.shape[1]
        r_bar = pb.reference_on_knots()
        self.r_bar = r_bar

        prog = MathematicalProgram()
        self.prog = prog
        X = prog.NewContinuousVariables(N, n, "x")
        U = prog.NewContinuousVariables(N, m, "u") if m else np.zeros((N, 0), dtype=object)
        F = prog.NewContinuousVariables(N, nF, "F")
        T = prog.NewContinuousVariables(N, "t")
        theta = prog.NewContinuousVariables(ntheta, "theta")
        self.X, self.U, self.F, self.T, self.theta = X, U, F, T, theta
        warp = pb.output_warp
        if warp is not None:
            C_vars = prog.NewContinuousVariables(warp.num_parameters, "c")
            A_out, b_out = warp.linear_map(r_bar)
        else:
            C_vars = None
            A_out, b_out = np.zeros((N, p, 0)), r_bar
        self.C_vars = C_vars
        self.A_out, self.b_out = A_out, b_out

        # Boundary conditions and the warp's own constraints.
        prog.AddBoundingBoxConstraint(pb.x0, pb.x0, X[0])
        prog.AddBoundingBoxConstraint(0.0, 0.0, T[0])
        v_max = np.inf if pb.v_max is None else pb.v_max
        nonparametric = isinstance(pb.time_warp, NonparametricWarp)
        if nonparametric:
            prog.AddBoundingBoxConstraint(pb.v_min, v_max, theta)
        else:
            for k in range(N):
                support = np.flatnonzero(B[k])
                prog.AddLinearConstraint(B[k, support].reshape(1, -1), [pb.v_min], [v_max], theta[support])
        for k in range(N - 1):
            support = np.flatnonzero(D[k])
            coefficients = np.concatenate([[1.0, -1.0], -D[k, support]])
            prog.AddLinearEqualityConstraint(
                coefficients.reshape(1, -1), [0.0], np.concatenate([[T[k + 1], T[k]], theta[support]])
            )
        if m and (pb.u_min is not None or pb.u_max is not None):
            lower = -np.inf * np.ones(m) if pb.u_min is None else pb.u_min
            upper = np.inf * np.ones(m) if pb.u_max is None else pb.u_max
            for k in range(N):
                prog.AddBoundingBoxConstraint(lower, upper, U[k])

        if pb.x_min is not None or pb.x_max is not None:
            lower = -np.inf * np.ones(n) if pb.x_min is None else pb.x_min
            upper = np.inf * np.ones(n) if pb.x_max is None else pb.x_max
            for k in range(1, N):
                prog.AddBoundingBoxConstraint(lower, upper, X[k])
        if C_vars is not None and (pb.c_min is not None or pb.c_max is not None):
            lower = -np.inf * np.ones(C_vars.size) if pb.c_min is None else pb.c_min
            upper = np.inf * np.ones(C_vars.size) if pb.c_max is None else pb.c_max
            prog.AddBoundingBoxConstraint(lower, upper, C_vars)
        if pb.F_max is not None:
            for k in range(N):
                prog.AddBoundingBoxConstraint(-pb.F_max, pb.F_max, F[k])

        # Collocation defects: one bilinear row per state and interval.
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
        indefinite = QuadraticConstraint.HessianType.kIndefinite
        for k in range(N - 1):
            for i in range(n):
                row = _QuadraticRow()
                row.add_linear(1.0, X[k + 1, i])
                row.add_linear(-1.0, X[k, i])
                for knot in (k, k + 1):
                    for s in np.flatnonzero(B[knot]):
                        scale = -0.5 * h[k] * B[knot, s]
                        for coefficient, j in rows[i][0]:
                            row.add_bilinear(scale * coefficient, theta[s], X[knot, j])
                        for coefficient, j in rows[i][1]:
                            row.add_bilinear(scale * coefficient, theta[s], U[knot, j])
                        for coefficient, j in rows[i][2]:
                            row.add_bilinear(scale * coefficient, theta[s], F[knot, j])
                Q, b, variables = row.matrices()
                prog.AddQuadraticConstraint(Q, b, 0.0, 0.0, variables, indefinite)

        # The residual R(x, u, t, F) = 0 at every knot: the one Python callback per knot.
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
        for k in range(N):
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

        # Costs.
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
        else:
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

        R_u = pb.R_u
        if m and np.any(R_u != 0):
            for k in range(N):
                if pb.effort == "system_time_average":
                    omega = weights[k] / pb.duration
                    prog.AddQuadraticCost(2 * omega * R_u, np.zeros(m), U[k], is_convex=True)
                else:
                    support = np.flatnonzero(B[k])
                    v_k = sum(B[k, s] * theta[s] for s in support)
                    with np.errstate(all="ignore"):
                        prog.AddCost(weights[k] * v_k * (U[k] @ R_u @ U[k]))

        if pb.R_v > 0 and pb.effort != "system_time_average":
            if nonparametric:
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

        if C_vars is not None:

            def regularizer(z):
                try:
                    value, gradient = warp.regularizer(z)
                except InputError:
                    # A trial step reached a singular warp, where (37) is infinite: report a huge cost
                    # so that the solver's line search backs off, instead of aborting the solve.
                    return _UNDEFINED_COST, np.zeros(z.size)
                return float(value), np.asarray(gradient, float)

            prog.AddCost(_scalar_autodiff(regularizer), C_vars, description="output_warp")

        # One callback for the program's lifetime (Drake cannot remove one); each solve sets its recorder.
        self._recorder = None
        prog.AddVisualizationCallback(self._on_evaluation, prog.decision_variables())

        find = prog.FindDecisionVariableIndices
        self.layout = _Layout(
            x=np.array(find(X.reshape(-1))).reshape(N, n),
            u=np.array(find(U.reshape(-1))).reshape(N, m) if m else np.zeros((N, 0), int),
            F=np.array(find(F.reshape(-1))).reshape(N, nF),
            t=np.array(find(T)),
            theta=np.array(find(theta)),
            c=None if C_vars is None else np.array(find(C_vars)),
        )

    def _on_evaluation(self, z):
        if self._recorder is not None:
            self._recorder(np.asarray(z))

    # ------------------------------------------------------------ evaluation
    def unpack(self, z: np.ndarray) -> dict:
        """Split a decision vector into named arrays."""
        L = self.layout
        out = {"x": z[L.x], "u": z[L.u], "F": z[L.F], "t": z[L.t], "theta": z[L.theta]}
        out["c"] = None if L.c is None else z[L.c]
        return out

    def outputs(self, x: np.ndarray) -> np.ndarray:
        """(N, p) ``h(x_k)``."""
        system = self.problem.system
        if system.output_matrix is not None:
            return x @ system.output_matrix.T
        return np.array([system.h(xk) for xk in x])

    def target(self, c: np.ndarray | None) -> np.ndarray:
        """(N, p) the warped reference ``s_c(r_bar(tau_k))``."""
        if c is None:
            return self.b_out.copy()
        return np.einsum("kpc,c->kp", self.A_out, c) + self.b_out

    def cost_terms(self, x, u, theta, c) -> dict:
        """The cost (5)/(34)/(7) split into its terms, by the same quadrature as the program."""
        pb = self.problem
        terms = pb.quadrature_cost_terms(self.outputs(x) - self.target(c), u, self.B @ theta)
        if c is None:
            output_warp = 0.0
        else:
            try:
                output_warp = float(pb.output_warp.regularizer(c)[0])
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
        N, m = pb.num_knots, system.num_inputs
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
        from workbench.optim.costate import CostateSolver, Point

        pb = self.problem
        try:
            return (
                CostateSolver(pb)
                .simulate(Point(u, theta, None if pb.output_warp is None else pb.output_warp.initial_parameters()))
                .x
            )
        except (SolverError, InputError):
            return simulate_on_knots(pb.system, pb.x0, self.tau, u, self.B @ theta)[0]

    def _auxiliary(self, x, u, t) -> np.ndarray:
        form = self.form
        idx = form.state_indices
        zero = np.zeros(form.num_auxiliary)
        R0, _, _, _, R_F = form.residual(x[idx], u, t, zero)
        return -np.linalg.solve(R_F, R0)

    # ------------------------------------------------------------------ solve
    def _solve_gauss_newton(
        self, guess, max_iterations, tolerance, progress, progress_seconds, time_limit, solver_options
    ) -> TrackingSolution:
        from workbench.optim.gauss_newton import GaussNewtonOptions, GaussNewtonSQP

        fields = dict(max_iterations=int(max_iterations), tolerance=float(tolerance), time_limit=time_limit)
        known = set(GaussNewtonOptions.__dataclass_fields__)
        for key, value in (solver_options or {}).items():
            if key not in known:
                raise SolverError(f"unknown gauss_newton option {key!r}; choose from {sorted(known)}")
            fields[key] = value
        options = GaussNewtonOptions(**fields)
        options.check()
        if getattr(self, "_gauss_newton", None) is None:
            self._gauss_newton = GaussNewtonSQP(self)
        z0 = self.initial_vector(guess)
        initial_cost = self.cost(z0)
        started = time.perf_counter()
        try:
            run = self._gauss_newton.solve(z0, options, progress=progress, progress_seconds=progress_seconds)
        except (SolverError, RuntimeError, np.linalg.LinAlgError) as error:
            # Reported, not raised (as for SNOPT and IPOPT): the guess comes back with the reason.
            from workbench.optim.gauss_newton import GaussNewtonRun

            run = GaussNewtonRun(
                z=z0,
                status="failed",
                message=f"{type(error).__name__}: {error}",
                iterations=0,
                cost_history=[initial_cost],
                violation_history=[self.constraint_violation(z0)],
                seconds_history=[0.0],
                seconds=time.perf_counter() - started,
            )
        return self._solution(
            run.z,
            "gauss_newton",
            run.status == "converged",
            run.status,
            run.message,
            run.iterations,
            run.seconds,
            initial_cost,
            list(run.cost_history),
            list(run.seconds_history),
            list(run.violation_history),
        )

    def _solution(
        self,
        z,
        solver,
        success,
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
            success=success,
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
        """Solve from ``guess`` with ``solver`` (``"snopt"``, ``"ipopt"`` or ``"gauss_newton"``).

        ``"gauss_newton"`` is the workbench's structure-exploiting SQP on this same program
        (:mod:`workbench.optim.gauss_newton`); ``solver_options`` then names fields of
        :class:`~workbench.optim.gauss_newton.GaussNewtonOptions`.

        ``time_limit`` [s] stops the solver (status then says so); ``solver_options``
        are passed to the solver by name, after (and over) the defaults here.
        ``progress(count, cost, elapsed_seconds)`` (``count``: function evaluations for SNOPT and IPOPT,
        iterations for ``gauss_newton``) is called every
        ``progress_seconds`` of wall time at most (at the next function evaluation).  A solver failure is reported in
        the returned solution (``success=False``, status and message), not raised.
        """
        name = str(solver).lower()
        if name not in SOLVERS:
            raise SolverError(f"unknown solver {solver!r}; choose one of {list(SOLVERS)}")
        if name == "gauss_newton":
            return self._solve_gauss_newton(
                guess, max_iterations, tolerance, progress, progress_seconds, time_limit, solver_options
            )
        engine = SnoptSolver() if name == "snopt" else IpoptSolver()
        if not engine.available() or not engine.enabled():
            raise SolverError(f"solver {name} is not available in this Drake build")
        z0 = self.initial_vector(guess)
        initial_cost = self.cost(z0)

        records = []
        # SNOPT checks its own "Time limit" only between major iterations, and its first, cold-start
        # QP can take minutes on a large problem: the workbench enforces the limit at every function
        # evaluation instead, keeping the recent evaluation points to return the last iterate.
        recent = collections.OrderedDict()
        start = time.perf_counter()
        enforce_limit = name == "snopt" and time_limit is not None
        if record_history or progress is not None or enforce_limit:
            last_report = [0.0]

            def recorder(z):
                cost = self.cost(z)
                elapsed = time.perf_counter() - start
                records.append((cost, elapsed))
                if enforce_limit:
                    recent[len(records)] = z.copy()
                    while len(recent) > _RECENT_POINTS:
                        recent.popitem(last=False)
                    if elapsed > time_limit:
                        raise _TimeLimitReached(f"{elapsed:.1f} s")
                if progress is not None and elapsed - last_report[0] >= progress_seconds:
                    last_report[0] = elapsed
                    progress(len(records), cost, elapsed)

            self._recorder = recorder

        options = SolverOptions()
        fd, log_path = tempfile.mkstemp(prefix=f"workbench_{name}_", suffix=".log")
        os.close(fd)
        if name == "snopt":
            sid = engine.solver_id()
            options.SetOption(CommonSolverOption.kPrintFileName, log_path)
            options.SetOption(sid, "Major iterations limit", int(max_iterations))
            options.SetOption(sid, "Iterations limit", int(max(10000, 50 * max_iterations)))
            options.SetOption(sid, "Major optimality tolerance", float(tolerance))
            options.SetOption(sid, "Major feasibility tolerance", float(tolerance))
            # Free degrees of freedom (inputs and warp on every knot) all become superbasic; SNOPT's
            # default limit (500) is too small for long horizons, and so is its default workspace.
            free = self.problem.num_knots * (self.problem.system.num_inputs + 1) + (
                0 if self.C_vars is None else self.C_vars.size
            )
            options.SetOption(sid, "Superbasics limit", int(max(500, free + 100)))
            options.SetOption(sid, "Total integer workspace", int(max(5_000_000, 200 * self.prog.num_vars())))
            options.SetOption(sid, "Total real workspace", int(max(5_000_000, 200 * self.prog.num_vars())))
        else:
            sid = engine.solver_id()
            options.SetOption(sid, "print_level", 0)
            options.SetOption(sid, "output_file", log_path)
            options.SetOption(sid, "file_print_level", 5)
            options.SetOption(sid, "max_iter", int(max_iterations))
            options.SetOption(sid, "tol", float(tolerance))
            if time_limit is not None:
                options.SetOption(sid, "max_wall_time", float(time_limit))
        for key, value in (solver_options or {}).items():
            options.SetOption(sid, key, value)
        start = time.perf_counter()
        result = None
        try:
            result = engine.Solve(self.prog, z0, options)
        except RuntimeError as error:
            if _TimeLimitReached.__name__ not in str(error):
                raise
        finally:
            self._recorder = None
        seconds = time.perf_counter() - start
        with open(log_path, errors="replace") as handle:
            log = handle.read()
        os.unlink(log_path)
        iterations, history, history_seconds = _parse_log(name, log, records, initial_cost)
        if result is not None:
            z = np.asarray(result.GetSolution(self.prog.decision_variables()), float)
            success = bool(result.is_success())
            status = result.get_solution_result().name
            message = _message(name, result, log)
        else:
            # Stopped by the time limit: return the iterate of the last completed major iteration.
            majors = _snopt_majors(log)
            last_major = majors[-1][1] if majors else 0
            z = recent.get(last_major, next(reversed(recent.values())) if recent else z0)
            success, status = False, "kTimeLimit"
            message = (
                f"stopped by the {time_limit:g} s time limit after {iterations or 0} major iterations; "
                "the last major iterate is returned"
            )
        return self._solution(
            z, name, success, status, message, iterations, seconds, initial_cost, history, history_seconds
        )


_SNOPT_ROW = re.compile(r"^\s*(\d+)\s+(\d+)\s+(\d+)\s+(?:[0-9.E+-]+\s+)?(\d+)\s+[\(]?[0-9.E+-]+")


def _snopt_majors(log: str) -> list:
    """``(major iteration, function evaluations so far)`` for each row of SNOPT's major-iteration table."""
    majors = []
    in_table = False
    for line in log.splitlines():
        if "Itns Major Minors" in line:
            in_table = True
            continue
        if in_table:
            match = _SNOPT_ROW.match(line)
            if match:
                majors.append((int(match.group(2)), int(match.group(4))))
            elif line.strip() == "":
                in_table = False
    return majors


def _parse_log(name: str, log: str, records: list, initial_cost: float):
    """Iterations, and the cost after each major iteration with its time, from the solver's own log.

    ``records`` holds ``(cost, seconds)`` of every function evaluation, in order.  SNOPT's log gives
    each major iteration's evaluation count (``nCon``): its iterate is that evaluation.  IPOPT's log
    gives the objective per iteration directly; its times come from the evaluation records, which
    IPOPT makes about once per iteration plus line-search trials.
    """
    if name == "snopt":
        majors = _snopt_majors(log)
        iterations = majors[-1][0] if majors else None
        history, seconds = [initial_cost], [0.0]
        if records:
            for _, evaluations in majors[1:]:
                cost, elapsed = records[min(evaluations, len(records)) - 1]
                history.append(cost)
                seconds.append(elapsed)
        return iterations, history, seconds
    rows = re.findall(r"^\s*(\d+)r?\s+([-+0-9.eE]+)\s+[-+0-9.eE]+\s+[-+0-9.eE]+", log, flags=re.M)
    iterations = int(rows[-1][0]) if rows else None
    history = [float(value) for _, value in rows]
    if history:
        history[0] = initial_cost
    if records:
        total = records[-1][1]
        seconds = [total * i / max(1, len(history) - 1) for i in range(len(history))]
    else:
        seconds = []
    return iterations, history, seconds


def _message(name: str, result, log: str) -> str:
    if name == "snopt":
        lines = [line.strip() for line in log.splitlines() if "SNOPTA INFO" in line or "SNOPTA EXIT" in line]
        info = result.get_solver_details().info
        return "; ".join(lines[-2:]) if lines else f"SNOPT info {info}"
    found = re.findall(r"^EXIT: (.*)$", log, flags=re.M)
    return found[-1] if found else f"IPOPT status {result.get_solver_details().status}"


def solve(problem: TrackingProblem, guess: InitialGuess | None = None, **options) -> TrackingSolution:
    """Build the transcription of ``problem`` and solve it once (see :meth:`Transcription.solve`)."""
    return Transcription(problem).solve(guess, **options)
