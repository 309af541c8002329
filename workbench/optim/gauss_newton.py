"""Gauss-Newton SQP on a :class:`~workbench.optim.transcription.Transcription`: the same program, solved by its structure.

The program is the transcription's (same decision vector, constraints and cost; the tests
check the values and Jacobians here against Drake's own evaluation of the
``MathematicalProgram``).  Each iteration solves one equality-constrained quadratic
program in the step ``d`` (constrained Gauss-Newton, Bock's method as used by
multiple-shooting and collocation codes)::

    min_d  g^T d + 1/2 d^T (H + delta I) d    s.t.   c(z) + J(z) d = 0,   d_i = 0 for i in A

where ``c`` stacks every equality constraint of the transcription (collocation defects,
residuals ``R = 0``, the time recursion ``t_{k+1} = t_k + D_k theta``), ``J = dc/dz`` is
exact, ``g`` is the exact cost gradient and ``H`` the Gauss-Newton Hessian of the cost::

    tracking (5):  sum_k omega_k e_k^T Q e_k,  e_k = h(x_k) - A_k c - b_k
                   H = 2 omega_k [h_x, -A_k]^T Q [h_x, -A_k]        (the h_xx e terms dropped)
    effort (5):    sum_k w_k v_k u_k^T R_u u_k      H_uu = 2 w_k v_k R_u  (the v-u coupling dropped)
    warp (34):     R_v sum_k w_k (v_k - 1)^2        H = 2 R_v B^T W B     (exact)
    output warp (37): its Hessian by central differences of its gradient, clipped to >= 0.

The constraints' curvature (``lambda^T c_zz``) is dropped: for a tracking problem whose
residuals are small this is the classical Gauss-Newton trade, linear convergence at a
fraction of a Newton step's cost.  ``GaussNewtonOptions(curvature="convexified")`` adds it back: the
Lagrangian's Hessian on each point's variables (:meth:`GaussNewtonSQP.curvature_blocks`, with the
previous QP's multipliers), each point's block convexified (docs/gauss_newton.md: measured on the puppet).
One sparse ``L D L^T`` of the (regularised, quasi-definite)
KKT matrix per iteration (QDLDL, :class:`_KKT`) is the whole linear algebra: 0.11 s at 201 knots
of the marionette (10k variables, 8.4k constraints), where IPOPT's quasi-Newton iterations took
1.5-3 s each (README, docs/gauss_newton.md).

Globalisation: every trial point is first made feasible by :meth:`GaussNewtonSQP.rollout` (the
constraints are causal, so ``(u, theta)`` determine ``(x, F, t)``), else by chord corrections;
backtracking on the l1 merit ``phi = J + mu ||c||_1`` with ``mu >= 1.1 ||lambda||_inf`` (the QP
step is then a descent direction of ``phi``); a Levenberg-Marquardt damping ``delta`` driven by
the ratio of actual to predicted decrease (the cost's on the constraints, ``phi``'s off them).
Bounds are kept by a primal active set: a step is cut at the first bound it meets, the bound is
then held, and it is released when its multiplier says the bound no longer holds it (or when the
rollout has moved a held state off it); a bound released at an iterate and met again there by a
zero step stays held until the next step (anti-cycling).  Simple
bounds (``x_0``, ``t_0``, input, state, ``F`` and output-warp bounds, and the rate bounds
``v_min <= v <= v_max`` when the time warp states them as a box on ``theta``) are held as
``d_i = 0``.  When the warp's rate bounds are general rows ``lower <= A theta <= upper`` (a
polynomial warp (26), a b-spline whose nodes are not knots; :meth:`~workbench.warps.time.TimeWarp.theta_bounds`),
a held row enters the QP as one more equality row of the KKT system,
``a_r^T (theta + d_theta) = bound_r``, and it is released when its multiplier ``lambda_r`` has the
wrong sign (``> 0`` on a lower bound, ``< 0`` on an upper one); rows implied by the held ones are
left out, so the KKT system stays nonsingular.  The program's other linear rows (the input-rate bound,
thousands of rows that an active set would add one step at a time) are kept by a log barrier on their
slacks whose weight ``mu`` falls to ``barrier_final`` (:meth:`GaussNewtonSQP._build_barrier`,
docs/gauss_newton.md).

The solver reads the program through a :class:`~workbench.optim.program_view.ProgramView` (layout,
blocks, bounds, the collocation scheme), never the transcription itself; the defects' coefficients
and the rollout's per-knot Newton are the scheme's (:mod:`workbench.optim.schemes`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.linalg
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from workbench.errors import InputError, SolverError, WorkbenchError
from workbench.optim.program_view import ProgramView, program_view
from workbench.optim.status import SolveStatus

if TYPE_CHECKING:  # the transcription imports this module (lazily): no runtime import back
    from workbench.optim.transcription import Transcription

__all__ = ["GaussNewtonOptions", "GaussNewtonSQP", "GaussNewtonRun", "CURVATURES", "compile_kkt_assembly"]

CURVATURES = ("gauss_newton", "convexified", "exact")


#: Late in a solve (``GaussNewtonOptions.tail_barrier``), on the constraints, a trial is corrected down to the
#: iterate's own violation but not below this (the constraints' roundoff, in their own units), and then judged by the
#: objective alone if it ends within twice that (see the line search).
TAIL_VIOLATION_FLOOR = 1e-11


@dataclass
class GaussNewtonOptions:
    """Settings of :class:`GaussNewtonSQP`.

    Fields:
        max_iterations: QP steps at most.
        tolerance: converged when the largest constraint violation is below ``feasibility_tolerance``
            and the step's predicted cost decrease ``-g^T d`` is below ``tolerance * (1 + J)``.
        feasibility_tolerance: in the constraints' own units (states, residual forces, seconds).
        time_limit: wall seconds, None for none; checked after every iteration and line-search trial.
        damping: initial Levenberg-Marquardt ``delta`` (1/units of the variables squared, times cost units).
        armijo: sufficient-decrease fraction of the merit's directional derivative.
        max_backtracks: trial steps (the full one, then halvings) before the line search gives up; then
            ``delta`` grows fourfold and the QP is solved again (a cut step costs as much as a new QP here).
        rollout: make every trial point feasible by :meth:`GaussNewtonSQP.rollout` (exact, causal) before
            judging it; False uses only the chord corrections (an infeasible-path SQP).
        verbose: print one line per iteration and per rejected trial.
        curvature: ``"gauss_newton"`` (the Gauss-Newton Hessian of the cost alone), ``"convexified"``:
            add the Lagrangian's curvature at the iterate with the previous QP's multipliers, per point
            (:meth:`GaussNewtonSQP.curvature_blocks`), each point's block convexified (negative eigenvalues
            clipped at 0) so the KKT matrix stays quasi-definite; or ``"exact"``: the same curvature unclipped
            (the Lagrangian's Hessian, the true Newton step where the reduced Hessian is positive definite),
            with IPOPT's inertia correction (Wachter and Biegler 2006, Algorithm IC): when the factorised KKT
            matrix has not ``n`` positive and ``m`` negative pivots, ``delta_w I`` is added to ``H`` and the
            matrix factorised again, ``delta_w`` from a third of the last one used (else 1e-4) growing eightfold
            (a hundredfold the first time) until it has.
        barrier, barrier_final: the log barrier's weight on the program's linear rows (the input-rate
            bound) at the start and at the end (a primal-dual barrier: the rows' multipliers take Newton
            steps from ``lambda s = mu omega`` and weight the barrier's curvature ``lambda / s``; measured on
            the puppet's start 0 at 115 s: 2.96 against the primal barrier's 3.68, whose curvature
            ``mu omega / s^2`` misjudged the steps near the rows): the iterates stay strictly inside the rows, and each time
            the barrier problem is solved (predicted decrease below
            ``max(tolerance, barrier_solved_factor mu) (1 + J)``) ``mu`` falls to
            ``max(barrier_final, min(mu / 5, mu^1.5))``; convergence is declared at ``barrier_final``
            only (the barrier then moves the cost by at most ``barrier_final`` times the dance's length
            per row side, ~1e-5 on the puppet).
        barrier_model_steps, barrier_model_mu, barrier_model_cut: when the linear rows' fraction to the boundary
            cuts the QP step to ``a < barrier_model_cut`` and the barrier's weight is at most ``barrier_model_mu``,
            up to ``barrier_model_steps`` Newton steps
            on the iteration's model with the rows' exact log barrier (:meth:`GaussNewtonSQP._barrier_model_step`,
            one factorisation each) take the step to that model's minimiser inside the rows instead; 0: never.
        barrier_solved_factor: how tightly each barrier problem is solved before ``mu`` falls (above).  Below 1 the
            iterates descend further while the barrier is large, its rows far, its steps cheap: on the puppet's
            coarse mesh (``R_u`` 0.1) 0.1 converged starts 2 and 3 in 90.4 and 89.0 s against 143.6 and 181.7 s at 1
            (docs/gauss_newton.md).
        tail_barrier: on the infeasible path (``rollout`` False, whose trials the chord corrections bring back),
            once the linear rows' barrier is at most this (on a program without them, throughout), a
            trial from an iterate on the constraints is corrected down to that iterate's violation (not below
            ``TAIL_VIOLATION_FLOOR``) and, if it ends within twice that, judged by the objective's Armijo test
            instead of the merit's: the merit's ``mu ||c||_1`` sums the corrections' roundoff over every row and
            outweighs the last steps' decreases (measured on the puppet's coarse mesh, start 3 with ``R_u`` 0.1:
            from the barrier's last fall to convergence 99 iterations, 80 with a trial rejected so; with the rule
            10).  1e-6 takes the puppet's last two barrier levels (1.8e-7, 1e-9); negative: never.
        damping_floor: the least damping ``delta`` (it falls by 3 after a good step).  Late in a puppet solve the
            steps are longest in the accelerations ``F`` (``|d_F|^2`` 4.5 against ``|d_x|^2`` 1e-3), so the floor's
            ``delta |d|^2`` was 4.5e-10 of a model curvature of 9.7e-10 along the step (the function's 5.2e-10):
            every step went half way and the last barrier level took 6 iterations at ``rho`` 1.46 (1e-12: 2).
        exact_curvature_violation: with ``curvature="exact"``, the constraints' curvature is convexified (as with
            ``"convexified"``) while the iterate's largest violation is above this: from a coarse answer read on a
            finer mesh (2.0 off its dynamics) the exact model's inertia shifts grew 1 -> 51 in five iterations, the
            rows' fraction to the boundary cut every step to ``a`` = 0.002-0.006, and the solve failed (KKT matrix
            singular at damping 7e8); convexified, the same start was on the dynamics in 9 iterations.
        exact_curvature_shift: when finite, the switch above is made only where it is needed: once the inertia
            correction needs ``delta_w`` above this, the curvature is convexified (the QP solved again) until the
            iterate is within ``exact_curvature_violation`` of the constraints.  Convexified from every coarse answer
            instead, one start's default-mesh stage (whose exact opening needed no shift) crawled at ``rho`` 1.96:
            55 iterations in 100 s against 38 to convergence in 81 s.
        watchdog_violation: when the chord corrections leave a full-length trial at most this far off the
            constraints (and the objective fell), the trial is taken on watch (Chamberlain, Powell, Lemarechal and
            Pedersen 1982; Nocedal and Wright, section 15.6): the next iteration's QP, with its own Jacobian, corrects
            it, and the step is kept if the merit (with the watched iterate's penalty) is then below the watched
            iterate's by the Armijo test, else the solve goes back to the watched iterate and backtracks as usual.
            The run counts both (``GaussNewtonRun.watched_steps``, ``watched_undone``).  0: never.
        chord_mixing_depth: how many earlier chord corrections Anderson mixing fits in each trial's chord
            corrections (:meth:`GaussNewtonSQP._restore`, :func:`_anderson_step`); 0: plain chord steps.  Measured on
            the puppet's default program (2026-12-24, one process beside another, each pair under the same
            conditions): start 0's coarse stage converged in 217 iterations and 40.7 s with 3 against 239 and 45.8 s
            plain (2,027 constraint evaluations in its chord corrections against 2,484); start 2's in 193 iterations
            either way, 37.2 s; the default-mesh stage of start 0 in 42 iterations either way, 36.9 s against 43.4 s
            alone; the study's five starts 10.5 % faster (docs/gauss_newton.md).
    """

    max_iterations: int = 200
    tolerance: float = 1e-8
    feasibility_tolerance: float = 1e-8
    time_limit: float | None = None
    damping: float = 0.05
    damping_floor: float = 1e-10
    exact_curvature_violation: float = np.inf
    exact_curvature_shift: float = np.inf
    watchdog_violation: float = 0.0
    armijo: float = 1e-4
    max_backtracks: int = 3
    rollout: bool = True
    verbose: bool = False
    curvature: str = "gauss_newton"
    barrier: float = 1e-2
    barrier_final: float = 1e-9
    barrier_model_steps: int = 0
    barrier_model_mu: float = 1e-4
    barrier_model_cut: float = 1.0
    tail_barrier: float = 1e-6
    barrier_solved_factor: float = 1.0
    chord_mixing_depth: int = 3

    def check(self) -> None:
        if int(self.max_iterations) < 0:
            raise InputError(f"max_iterations must be >= 0, got {self.max_iterations}")
        for name in ("tolerance", "feasibility_tolerance", "damping", "barrier", "barrier_final"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{name} must be finite and > 0, got {value}")
        if self.time_limit is not None and not (self.time_limit > 0):
            raise InputError(f"time_limit must be > 0, got {self.time_limit}")
        if int(self.barrier_model_steps) < 0:
            raise InputError(f"barrier_model_steps must be >= 0, got {self.barrier_model_steps}")
        if not (np.isfinite(self.barrier_model_mu) and self.barrier_model_mu > 0):
            raise InputError(f"barrier_model_mu must be finite and > 0, got {self.barrier_model_mu}")
        if not (np.isfinite(self.barrier_solved_factor) and self.barrier_solved_factor > 0):
            raise InputError(f"barrier_solved_factor must be finite and > 0, got {self.barrier_solved_factor}")
        if not (0 < self.barrier_model_cut <= 1):
            raise InputError(f"barrier_model_cut must lie in (0, 1], got {self.barrier_model_cut}")
        if int(self.chord_mixing_depth) != self.chord_mixing_depth or self.chord_mixing_depth < 0:
            raise InputError(f"chord_mixing_depth must be an integer >= 0, got {self.chord_mixing_depth}")
        if int(self.max_backtracks) < 1:
            raise InputError(f"max_backtracks must be >= 1, got {self.max_backtracks}")
        if not (np.isfinite(self.watchdog_violation) and self.watchdog_violation >= 0):
            raise InputError(f"watchdog_violation must be finite and >= 0, got {self.watchdog_violation}")
        if not self.exact_curvature_violation > 0:
            raise InputError(f"exact_curvature_violation must be > 0, got {self.exact_curvature_violation}")
        if not self.exact_curvature_shift > 0:
            raise InputError(f"exact_curvature_shift must be > 0, got {self.exact_curvature_shift}")
        if not (np.isfinite(self.damping_floor) and self.damping_floor > 0):
            raise InputError(f"damping_floor must be finite and > 0, got {self.damping_floor}")
        if self.barrier_final > self.barrier:
            raise InputError(f"barrier_final = {self.barrier_final:g} must not exceed barrier = {self.barrier:g}")
        if self.curvature not in CURVATURES:
            raise InputError(f"curvature must be one of {CURVATURES}, got {self.curvature!r}")
        if not (0 < self.armijo < 1):
            raise InputError(f"armijo must lie in (0, 1), got {self.armijo}")


class _TimeUp(Exception):
    pass


class GaussNewtonSQP:
    """Constraint values and Jacobians, cost gradient and Gauss-Newton Hessian of a program, and the solve.

    Built from a :class:`~workbench.optim.program_view.ProgramView` (:meth:`from_transcription` builds
    one; given anything else, e.g. a transcription, the constructor calls
    :func:`~workbench.optim.program_view.program_view` on it).  Shapes: ``z`` is the program's decision
    vector (``num_vars``,); constraints are ordered defects ((N-1) n,), residuals (N n_F,), time
    recursion (N-1,); the KKT system appends the warp's rate-bound rows (``num_rows``, 0 for a box).
    """

    def __init__(self, view: ProgramView | Transcription):
        if not isinstance(view, ProgramView):  # a transcription (Transcription._solve_gauss_newton passes itself)
            view = program_view(view)
        self.view = view
        form = view.form
        self.form = form
        L = view.layout
        self.layout = L
        N, n, m, nF = view.N, view.n, view.m, view.nF
        self.N, self.n, self.m, self.nF = N, n, m, nF
        self.num_vars = view.num_vars
        self.tau = view.tau
        self.scheme = view.scheme
        # The defects' coefficients d_r = sum_p alpha_rp x_p + sum_p beta_rp v_p g_p (the scheme's rows).
        self._terms = self.scheme.defect_terms(view.tau)
        self.B, self.D = view.B, view.D
        self.state_indices = np.asarray(form.state_indices)
        self.uses_u = bool(form.uses_input and m)
        self.uses_t = bool(form.uses_time)
        self.num_defects = self._terms.num_rows * n
        # The controls w = (u, theta, c), which the rollout takes as given, and the variables it fixes from them
        # (x after x_0, every F, t after t_0): the split of reduced_gradient and of the descent on any scheme.
        L = view.layout
        self.control_indices = np.concatenate([L.u.ravel(), L.theta] + ([] if L.c is None else [L.c]))
        self.dependent_indices = np.concatenate([L.x[1:].ravel(), L.F.ravel(), L.t[1:]])
        self.num_residuals = N * nF
        self.num_constraints = self.num_defects + self.num_residuals + (N - 1)
        self._build_patterns()
        self._build_bounds()
        self._build_constant_hessian()

    @classmethod
    def from_transcription(cls, transcription: Transcription) -> GaussNewtonSQP:
        """The solver of ``transcription``'s program (through :func:`~workbench.optim.program_view.program_view`)."""
        return cls(program_view(transcription))

    # ------------------------------------------------------------ patterns
    def _build_patterns(self):
        """Row/column indices of every Jacobian entry; only the values change between iterations."""
        N, n, nF = self.N, self.n, self.nF
        L = self.layout
        form = self.form
        K = np.arange(N - 1)
        T = self._terms
        states = np.arange(n)
        # alpha_rp x_p[i]: constant entries
        rr = (T.x_rows[:, None] * n + states[None, :]).ravel()
        self._defect_const = (rr, L.x[T.x_points].ravel(), np.repeat(T.x_coefficients, n))
        # beta_rp v_p A[i, l] on the variables of g_p = A_x x_p + A_u u_p + A_F F_p
        self._defect_blocks = []
        for A, index in ((form.A_x, L.x), (form.A_u, L.u), (form.A_F, L.F)):
            A = np.asarray(A, float)
            if A.size == 0:
                continue
            ii, ll = np.nonzero(A)
            if ii.size == 0:
                continue
            rr = T.g_rows[:, None] * n + ii[None, :]
            self._defect_blocks.append((rr.ravel(), index[T.g_points][:, ll].ravel(), A[ii, ll]))
        # theta: beta_rp B[p, s] g_p[i], one entry per (triplet, nonzero of B's row p, state i)
        Bc = sp.csr_matrix(self.B)
        counts = np.diff(Bc.indptr)[T.g_points]
        pair_e = np.repeat(np.arange(T.g_points.size), counts)
        starts = Bc.indptr[T.g_points]
        within = np.arange(pair_e.size) - np.repeat(np.cumsum(counts) - counts, counts)
        entry = np.repeat(starts, counts) + within
        self._theta_pairs = (pair_e, Bc.indices[entry], Bc.data[entry])
        # residual blocks: rows of knot k, columns x[idx], u, t, F
        parts = [L.x[:, self.state_indices]]
        if self.uses_u:
            parts.append(L.u)
        if self.uses_t:
            parts.append(L.t[:, None])
        parts.append(L.F)
        columns = np.hstack(parts)  # (N, width)
        width = columns.shape[1]
        offset = self.num_defects
        rr = offset + np.arange(N)[:, None, None] * nF + np.arange(nF)[None, :, None]
        self._residual_rows = np.broadcast_to(rr, (N, nF, width)).ravel()
        self._residual_cols = np.broadcast_to(columns[:, None, :], (N, nF, width)).ravel()
        # time recursion: t_{k+1} - t_k - D_k theta
        offset = self.num_defects + self.num_residuals
        Dc = sp.coo_matrix(self.D)
        rows = [offset + K, offset + K, offset + Dc.row]
        cols = [L.t[1:], L.t[:-1], L.theta[Dc.col]]
        data = [np.ones(N - 1), -np.ones(N - 1), -Dc.data]
        self._time_entries = (np.concatenate(rows), np.concatenate(cols), np.concatenate(data))

    def _build_bounds(self):
        """Simple bounds: the program's own bounding boxes (``x_0``, ``t_0``, ``u``, ``x``, ``F``, ``c``, and
        the rate bounds when the warp states them as a box on ``theta``), so that the solvers hold exactly
        the same ones; the warp's general rows ``lower <= A theta <= upper`` otherwise; and the program's linear
        rows (the input-rate bound) as a barrier's slacks (:meth:`_build_barrier`)."""
        view = self.view
        self.lb, self.ub = np.array(view.lower, float), np.array(view.upper, float)
        self.equal = self.lb == self.ub
        bounds = view.warp_bounds
        if bounds.box:
            A = np.zeros((0, view.num_theta))
            lower = upper = np.zeros(0)
        else:
            A = np.asarray(bounds.A, float)
            lower, upper = np.asarray(bounds.lower, float), np.asarray(bounds.upper, float)
        self.row_A, self.row_lower, self.row_upper = A, lower, upper
        self.num_rows = A.shape[0]
        self.row_equal = lower == upper
        # Their constant entries in the KKT system's constraint block, after the equality constraints.
        Ac = sp.coo_matrix(A)
        self._row_entries = (self.num_constraints + Ac.row, self.layout.theta[Ac.col], Ac.data)
        self._build_barrier(view.linear_rows)

    def _build_barrier(self, linear):
        """The program's linear rows (the input-rate bound) as slacks ``s = G z - h > 0`` of a log barrier.

        Each finite side of a row ``lower <= a^T z <= upper`` is one slack: ``a^T z - lower`` or
        ``upper - a^T z``, weighted by the row's ``weights`` (its interval of reference time).  The barrier
        ``b(z) = -sum_r omega_r log s_r`` has the gradient ``-G^T (omega / s)`` and the Hessian
        ``G^T diag(omega / s^2) G``, positive semidefinite, whose entries (four columns per input-rate row,
        so 16 per slack) are on a fixed pattern built here.
        """
        A = sp.csr_matrix(linear.A)
        lower_side = np.isfinite(linear.lower)
        upper_side = np.isfinite(linear.upper)
        weights = linear.row_weights
        G = sp.vstack([A[lower_side], -A[upper_side]]).tocsr()
        self._slack_G = G
        self._slack_h = np.concatenate([linear.lower[lower_side], -linear.upper[upper_side]])
        self._slack_weights = np.concatenate([weights[lower_side], weights[upper_side]])
        self._slack_rows = np.concatenate([np.flatnonzero(lower_side), np.flatnonzero(upper_side)])  # for messages
        self.num_slacks = G.shape[0]
        if not self.num_slacks:
            self._barrier_pattern = (np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0, int))
            return
        slack_of_entry, r_idx, c_idx, coefficient = [], [], [], []
        G.sort_indices()
        for r in range(self.num_slacks):
            cols = G.indices[G.indptr[r] : G.indptr[r + 1]]
            vals = G.data[G.indptr[r] : G.indptr[r + 1]]
            r_idx.append(np.repeat(cols, cols.size))
            c_idx.append(np.tile(cols, cols.size))
            coefficient.append(np.outer(vals, vals).ravel())
            slack_of_entry.append(np.full(cols.size**2, r))
        self._barrier_pattern = (
            np.concatenate(r_idx),
            np.concatenate(c_idx),
            np.concatenate(coefficient),
            np.concatenate(slack_of_entry),
        )

    def slacks(self, z: np.ndarray) -> np.ndarray:
        """(num_slacks,) the linear rows' slacks ``G z - h`` at ``z`` (> 0 strictly inside)."""
        return self._slack_G @ z - self._slack_h if self.num_slacks else np.zeros(0)

    def _barrier_value(self, z: np.ndarray) -> float:
        """``-sum omega log s`` (``inf`` when a slack is not positive)."""
        if not self.num_slacks:
            return 0.0
        s = self.slacks(z)
        if np.any(s <= 0):
            return np.inf
        return float(-np.sum(self._slack_weights * np.log(s)))

    def _barrier_derivatives(self, z: np.ndarray, mu: float, duals: np.ndarray | None = None):
        """``(mu b, mu grad b, Hessian entries (rows, cols, values))`` at a strictly feasible ``z``.

        The Hessian is the primal barrier's ``G^T diag(mu omega / s^2) G``, or with ``duals`` (the rows'
        multiplier estimates ``lambda``) the primal-dual one ``G^T diag(lambda / s) G`` (equal when
        ``lambda = mu omega / s``, the barrier problem's own complementarity)."""
        rows, cols, coefficient, slack_of_entry = self._barrier_pattern
        if not self.num_slacks:
            return 0.0, np.zeros(self.num_vars), (rows, cols, coefficient)
        s = self.slacks(z)
        omega = self._slack_weights
        with np.errstate(divide="ignore", invalid="ignore"):
            value = float(-np.sum(omega * np.log(s))) if np.all(s > 0) else np.inf
            grad = -(self._slack_G.T @ (omega / s))
            sigma = mu * omega / s**2 if duals is None else duals / s
            curvature = sigma[slack_of_entry] * coefficient
        return mu * value, mu * grad, (rows, cols, curvature)

    def _barrier_step_limit(self, z: np.ndarray, d: np.ndarray, fraction: float = 0.995) -> float:
        """The largest ``a <= 1`` with ``s(z + a d) >= (1 - fraction) s(z)`` (fraction to the boundary)."""
        if not self.num_slacks:
            return 1.0
        s, Gd = self.slacks(z), self._slack_G @ d
        falling = Gd < 0
        if not np.any(falling):
            return 1.0
        return float(min(1.0, np.min(fraction * s[falling] / -Gd[falling])))

    def _barrier_model_step(
        self,
        z,
        d,
        grad,
        H_entries,
        barrier_slice,
        duals,
        kkt,
        J_all,
        active,
        shift,
        rows_on,
        row_side,
        mu,
        c,
        steps,
        exact,
    ):
        """``(D, model decrease, factorisations)``: the step to the minimiser of the iteration's model with the
        linear rows' exact log barrier, from ``D = a d / 2`` (``a`` the rows' fraction to the boundary that cut
        ``d``), or ``(None, 0, factorisations)`` when no Newton step could be taken.

        The model is the QP's: ``m(D) = g_f^T D + 1/2 D^T H_f D - mu sum omega log(s + G D)`` on
        ``c + J D = 0`` (and the held warp rows), where ``g_f = g + mu G^T (omega / s)`` and ``H_f`` are the
        objective's gradient and Hessian without the barrier's (the QP had the barrier quadratised at ``D = 0``,
        which is blind to rows far from their bound: the step crosses them and the fraction to the boundary cuts
        it).  Each Newton step solves ``[H_f + G^T diag(mu omega / s_D^2) G, J^T; J, 0]`` at ``s_D = s + G D``
        (one factorisation on the same pattern, the barrier's entries ``barrier_slice`` of ``H_entries``
        replaced), goes by the fraction to the boundary, stops at a variable bound or warp row it meets, and
        backtracks until ``m`` falls.  The KKT factors are left with the last model's matrix (the line search's
        chord corrections use them: any positive definite ``H`` gives a least-norm correction)."""
        nz = self.num_vars
        free = ~active
        G, omega = self._slack_G, self._slack_weights
        s = self.slacks(z)
        rows, cols, values = H_entries
        _, _, coefficient, slack_of_entry = self._barrier_pattern
        H_main = kkt.H  # H_f + G^T diag(duals / s) G, damped, held variables masked
        sigma_rows = duals / s  # the QP's barrier curvature (the primal-dual one)
        g_f = grad + mu * (G.T @ (omega / s))
        theta_index = self.layout.theta
        J_eq = None

        def H_f_times(D):
            return H_main @ D - G.T @ (sigma_rows * (G @ D))

        def model(D):
            sD = s + G @ D
            if np.any(sD <= 0):
                return np.inf
            return float(g_f @ D + 0.5 * D @ H_f_times(D) - mu * np.sum(omega * np.log(sD / s)))

        D = 0.5 * self._barrier_step_limit(z, d) * d
        factorisations = 0
        took = False
        for _ in range(steps):
            kkt.check_deadline()
            sD = s + G @ D
            grad_m = (g_f + H_f_times(D) - mu * (G.T @ (omega / sD))) * free
            entries = values.copy()
            entries[barrier_slice] = (mu * omega / sD**2)[slack_of_entry] * coefficient
            kkt.factor((rows, cols, entries), J_all, active, shift, rows_on)
            factorisations += 1
            if exact and not kkt.has_descent_inertia():
                break
            if J_eq is None:
                J_eq = kkt.J[: self.num_constraints]
            theta = z[theta_index] + D[theta_index]
            rhs = np.concatenate([-grad_m, -c - J_eq @ D, self._row_rhs(theta, row_side)])
            try:
                step = kkt.solve(rhs, rtol=1e-9, fallbacks=False)[:nz]
            except ValueError:
                break
            step[active] = 0.0
            decrement = -float(grad_m @ step)
            if not decrement > 0:
                break
            beta = self._barrier_step_limit(z + D, step)
            bound_limit = float(np.min(self._bound_limits(z + D, step, free), initial=np.inf))
            row_limit = self._row_step_limit(theta, step[theta_index], row_side)[0]
            blocked = min(bound_limit, row_limit) < beta
            beta = min(beta, bound_limit, row_limit)
            if not beta > 0:
                break
            m0 = model(D)
            for _ in range(4):
                if model(D + beta * step) <= m0 - 1e-4 * beta * decrement:
                    break
                beta *= 0.5
            else:
                break
            D = D + beta * step
            took = True
            if blocked or decrement <= 1e-12 * (1.0 + abs(m0)):
                break
        if not took:
            return None, 0.0, factorisations
        return D, -model(D), factorisations

    def _bound_limits(self, z: np.ndarray, d: np.ndarray, free: np.ndarray) -> np.ndarray:
        """(num_vars,) per free variable the step ``a`` along ``d`` from ``z`` at which it meets its bound (inf if
        never, or held)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            to_lower = np.where(free & (d < 0), (self.lb - z) / d, np.inf)
            to_upper = np.where(free & (d > 0), (self.ub - z) / d, np.inf)
        return np.minimum(to_lower, to_upper)

    def variable_label(self, i: int) -> str:
        """The name of decision variable ``i`` in the layout's terms, e.g. ``u[12, 3]`` (point 12, input 3)."""
        for name in ("x", "u", "F", "t", "theta", "c"):
            block = getattr(self.layout, name)
            if block is None or block.size == 0:
                continue
            where = np.argwhere(block == i)
            if where.size:
                return f"{name}[{', '.join(str(int(j)) for j in where[0])}]"
        raise IndexError(f"variable {i} is not in the decision vector ({self.num_vars} variables)")

    def _build_constant_hessian(self):
        """The time-warp term's exact Hessian ``2 R_v B^T W B`` as (rows, cols, values) in ``z``."""
        view, L = self.view, self.layout
        w = view.weights
        if view.R_v > 0 and view.effort != "system_time_average":
            Bs = sp.csr_matrix(self.B)
            Htheta = (2 * view.R_v * (Bs.T @ sp.diags(w) @ Bs)).tocoo()
            self._hessian_const = (L.theta[Htheta.row], L.theta[Htheta.col], Htheta.data)
        else:
            self._hessian_const = (np.zeros(0, int), np.zeros(0, int), np.zeros(0))

    # ---------------------------------------------------------- evaluation
    def _split(self, z):
        L = self.layout
        return z[L.x], z[L.u], z[L.F], z[L.t], z[L.theta], (None if L.c is None else z[L.c])

    def _g(self, x, u, F):
        form = self.form
        g = x @ np.asarray(form.A_x, float).T + F @ np.asarray(form.A_F, float).T
        if self.m:
            g = g + u @ np.asarray(form.A_u, float).T
        return g

    def _residuals(self, z, jacobian: bool):
        x, u, F, t, theta, _ = self._split(z)
        idx = self.state_indices
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(F)) and np.all(np.isfinite(u))):
            # A diverged trial point: report non-finite constraints (the callers reject it) instead of
            # letting the system's own input check raise.
            if jacobian:
                raise SolverError("constraint Jacobian requested at a non-finite point")
            return np.full(self.N * self.nF, np.nan), None
        if self.form.residual_batch is not None:
            U = u if self.m else np.zeros((self.N, 0))
            values, data = self.form.residual_batch(x[:, idx], U, t, F, jacobian)
            values = np.asarray(values, float)
            width = idx.size + (self.m if self.uses_u else 0) + (1 if self.uses_t else 0) + self.nF
            expected: list[tuple[str, np.ndarray, tuple[int, ...]]] = [("R", values, (self.N, self.nF))]
            if jacobian:
                data = np.asarray(data, float)
                expected.append(("blocks", data, (self.N, self.nF, width)))
            for name, array, shape in expected:
                if array.shape != shape:
                    raise SolverError(
                        f"{self.view.system.name}: residual_batch returned {name} of shape {array.shape}, expected {shape}"
                    )
            return values.ravel(), (data.ravel() if jacobian else None)
        values = np.empty((self.N, self.nF))
        blocks = []
        zero_u = np.zeros(self.m)
        for k in range(self.N):
            R, R_x, R_u, R_t, R_F = self.form.residual(x[k, idx], u[k] if self.m else zero_u, t[k], F[k])
            values[k] = R
            if jacobian:
                parts = [R_x]
                if self.uses_u:
                    parts.append(np.asarray(R_u).reshape(self.nF, self.m))
                if self.uses_t:
                    parts.append(np.asarray(R_t).reshape(self.nF, 1))
                parts.append(R_F)
                blocks.append(np.hstack(parts))
        return values.ravel(), (np.stack(blocks).ravel() if jacobian else None)

    def constraints(self, z: np.ndarray) -> np.ndarray:
        """``c(z)`` (num_constraints,): defects, residuals, time recursion (all = 0 when feasible)."""
        return self._constraints(z, jacobian=False)[0]

    def _constraints(self, z, jacobian: bool):
        x, u, F, t, theta, _ = self._split(z)
        v = self.B @ theta
        g = self._g(x, u, F)
        defects = self._terms.apply(x, v[:, None] * g).ravel()  # the terms built once, not per evaluation
        residuals, residual_data = self._residuals(z, jacobian)
        times = t[1:] - t[:-1] - self.D @ theta
        c = np.concatenate([defects, residuals, times])
        if not jacobian:
            return c, None
        rows, cols, data = [self._defect_const[0]], [self._defect_const[1]], [self._defect_const[2]]
        T = self._terms
        beta_v = T.g_coefficients * v[T.g_points]
        for rr, cc, a in self._defect_blocks:
            rows.append(rr)
            cols.append(cc)
            data.append((beta_v[:, None] * a[None, :]).ravel())
        n = self.n
        pair_e, pair_s, pair_b = self._theta_pairs
        rows.append((T.g_rows[pair_e][:, None] * n + np.arange(n)[None, :]).ravel())
        cols.append(np.repeat(self.layout.theta[pair_s], n))
        data.append(((T.g_coefficients[pair_e] * pair_b)[:, None] * g[T.g_points[pair_e]]).ravel())
        rows += [self._residual_rows, self._time_entries[0]]
        cols += [self._residual_cols, self._time_entries[1]]
        data += [residual_data, self._time_entries[2]]
        return c, (np.concatenate(rows), np.concatenate(cols), np.concatenate(data))

    def constraints_jacobian(self, z: np.ndarray):
        """``(c (num_constraints,), J = dc/dz)`` as a SciPy CSR matrix."""
        c, (rows, cols, data) = self._constraints(z, jacobian=True)
        return c, sp.csr_matrix((data, (rows, cols)), shape=(self.num_constraints, self.num_vars))

    def cost(self, z: np.ndarray) -> float:
        """The transcription's cost (5)/(34)/(37) at ``z``, by the program's own quadrature (inf where undefined)."""
        if not np.all(np.isfinite(z)):
            return np.inf
        try:
            return self.view.cost(z)
        except WorkbenchError:  # e.g. a singular output warp at a trial point
            return np.inf

    def cost_derivatives(self, z: np.ndarray):
        """``(J, g (num_vars,), H)``: the cost, its exact gradient and its Gauss-Newton Hessian (CSR)."""
        value, grad, (rows, cols, data) = self._cost_derivatives(z)
        return value, grad, sp.csr_matrix((data, (rows, cols)), shape=(self.num_vars, self.num_vars))

    def _cost_derivatives(self, z: np.ndarray):
        view, L = self.view, self.layout
        system = view.system
        x, u, F, t, theta, c = self._split(z)
        N = self.N
        w = view.weights
        v = self.B @ theta
        grad = np.zeros(self.num_vars)
        rows, cols, data = [self._hessian_const[0]], [self._hessian_const[1]], [self._hessian_const[2]]
        Q = view.Q
        omega = view.tracking_scale * w
        A_out = view.A_out
        target = view.target(c)
        C_lin = system.output_matrix
        if C_lin is not None:
            out_idx = np.flatnonzero(np.any(np.asarray(C_lin) != 0, axis=0))
            h_x = np.broadcast_to(np.asarray(C_lin, float)[:, out_idx], (N,) + (C_lin.shape[0], out_idx.size))
            y = x @ np.asarray(C_lin, float).T
        else:
            out_idx = np.asarray(system.output_state_indices)
            y, h_all = system.outputs(x, jacobian=True)
            h_x = h_all[:, :, out_idx]
        e = y - target
        Qe = e @ Q  # Q symmetric
        grad_x_out = 2 * omega[:, None] * np.einsum("kpj,kp->kj", h_x, Qe)
        np.add.at(grad, L.x[:, out_idx], grad_x_out)
        QH = np.matmul(Q, h_x)  # (N, P, no): Q h_x at each point
        Hxx = 2 * omega[:, None, None] * np.matmul(h_x.transpose(0, 2, 1), QH)
        xo = L.x[:, out_idx]
        no = out_idx.size
        rows.append(np.repeat(xo, no, axis=1).ravel())
        cols.append(np.tile(xo, (1, no)).ravel())
        data.append(Hxx.ravel())
        if L.c is not None:
            nc = L.c.size
            grad[L.c] += -2 * np.einsum("k,kpc,kp->c", omega, A_out, Qe)
            Hxc = -2 * omega[:, None, None] * np.matmul(QH.transpose(0, 2, 1), A_out)  # (N, no, nc)
            r_xc = np.repeat(xo, nc, axis=1).ravel()
            c_xc = np.tile(L.c, N * no)
            rows += [r_xc, c_xc]
            cols += [c_xc, r_xc]
            data += [Hxc.ravel(), Hxc.ravel()]
            # sum_k omega_k A_k^T Q A_k as one (N P, nc) product: the four-operand einsum looped over k, p, q, c, d
            # at once (68 ms of the 90 ms these derivatives took at 649 points, measured; this: under 1 ms).
            weighted = (omega[:, None, None] * A_out).reshape(-1, nc)
            Hcc = 2 * weighted.T @ np.matmul(Q, A_out).reshape(-1, nc)
            value, reg_grad, reg_hess = self._regularizer(c)
            Hcc = Hcc + reg_hess
            rows.append(np.repeat(L.c, nc))
            cols.append(np.tile(L.c, nc))
            data.append(Hcc.ravel())
            grad[L.c] += reg_grad
        else:
            value = 0.0
        R_u = view.R_u
        if self.m and np.any(R_u != 0):
            uR = u @ R_u
            uRu = np.einsum("km,km->k", uR, u)
            scale = w / view.duration if view.effort == "system_time_average" else w * v
            grad[L.u] += 2 * scale[:, None] * uR
            if view.effort != "system_time_average":
                grad[L.theta] += self.B.T @ (w * uRu)
            Huu = 2 * scale[:, None, None] * R_u[None]
            m = self.m
            rows.append(np.repeat(L.u, m, axis=1).ravel())
            cols.append(np.tile(L.u, (1, m)).ravel())
            data.append(Huu.ravel())
        if view.R_v > 0 and view.effort != "system_time_average":
            grad[L.theta] += 2 * view.R_v * self.B.T @ (w * (v - 1))
        # The value by the problem's one quadrature (the transcription's and the costate solver's too).
        value += sum(view.cost_terms(e, u, v).values())
        return value, grad, (np.concatenate(rows), np.concatenate(cols), np.concatenate(data))

    def _regularizer(self, c):
        warp = self.view.output_warp
        try:
            value, gradient = warp.regularizer(c)
        except InputError as error:
            raise SolverError(f"output warp regulariser undefined at the current iterate: {error}") from error
        gradient = np.asarray(gradient, float)
        step = 1e-6 * (1 + np.abs(c))
        hessian = np.empty((c.size, c.size))
        try:
            for i in range(c.size):
                plus, minus = c.copy(), c.copy()
                plus[i] += step[i]
                minus[i] -= step[i]
                hessian[:, i] = (np.asarray(warp.regularizer(plus)[1]) - np.asarray(warp.regularizer(minus)[1])) / (
                    2 * step[i]
                )
        except InputError:  # within 1e-6 of a singular warp: no curvature from (37) this iteration
            hessian[:] = 0.0
        hessian = 0.5 * (hessian + hessian.T)
        eigenvalues, vectors = np.linalg.eigh(hessian)
        hessian = (vectors * np.maximum(eigenvalues, 0.0)) @ vectors.T
        return float(value), gradient, hessian

    # ------------------------------------------------------- curvature
    def _curvature_layout(self):
        """Per point ``p`` the columns (N, w) of its curvature block: ``x_p``, ``u_p``, ``F_p`` and ``theta_p``
        when the warp is nonparametric (``B`` the identity); built once, so the KKT pattern stays fixed."""
        if not hasattr(self, "_curvature_columns"):
            L = self.layout
            parts = [L.x]
            if self.m:
                parts.append(L.u)
            parts.append(L.F)
            B = np.asarray(self.B)
            self._curvature_theta = bool(B.shape[0] == B.shape[1] and np.array_equal(B, np.eye(B.shape[0])))
            if self._curvature_theta:
                parts.append(L.theta[:, None])
            self._curvature_columns = np.hstack(parts)
            # The residual's curvature is differenced over x[idx] (and u if the residual reads it); over F too
            # unless R is affine in F (R_F independent of F), which is checked here at point 0's own x, u, t.
            self._residual_affine_in_F = self._check_affine_in_F()
        return self._curvature_columns

    def _check_affine_in_F(self) -> bool:
        rng = np.random.default_rng(0)
        xk = np.asarray(self.view.x0, float)[self.state_indices]
        uk = np.zeros(self.m)
        R_F = [np.asarray(self.form.residual(xk, uk, 0.0, rng.standard_normal(self.nF))[4]) for _ in range(2)]
        return bool(np.allclose(R_F[0], R_F[1], rtol=1e-12, atol=1e-12 * (1 + np.max(np.abs(R_F[0])))))

    def curvature_blocks(self, z: np.ndarray, lam: np.ndarray):
        """``(columns (N, w), curvature (N, w, w), gauss_newton (N, w, w))`` at ``z`` with multipliers ``lam``.

        ``lam`` (num_constraints,) are the equality constraints' multipliers in the QP's sign
        (``H d + J^T lam = -g``: the Lagrangian is ``f + lam^T c``).  ``curvature[p]`` is the part of the
        Lagrangian's Hessian on point ``p``'s variables (:meth:`_curvature_layout`) that the Gauss-Newton
        Hessian drops:

        * the residuals' ``sum_i lam_res[p, i] nabla^2 R_i``: the form's batched ``residual_curvature`` when
          it gives one (the marionette's: its closed form in one compiled loop, 0.03 s per 813 points of the puppet,
          where its forward differences took 0.29 s and the loop below 2.4 s per 640, measured), else central
          differences of their Jacobian
          over ``x[idx]`` (and ``u`` if the residual reads it; over ``F`` too if ``R`` is not affine in
          ``F``), one Python call per point and column; its curvature in ``t`` is not modelled (the
          marionette's residual does not read ``t``);
        * with ``B = I``, the defects' bilinear ``theta_p``-``(x_p, u_p, F_p)`` terms
          ``sum_{r, i} lam_def[r n + i] beta_rp A[i, l]`` and the effort's ``theta_p``-``u_p`` term
          ``2 w_p R_u u_p`` (effort ``"paper5"``);
        * the tracking term's ``2 omega_p (Q e_p)^T nabla^2 h(x_p)``, from the system's
          :meth:`~workbench.systems.base.ControlSystem.output_curvature` (none for a linear output).

        ``gauss_newton[p]`` is the Gauss-Newton Hessian's part that is separable by points and lies in
        the block (``H_uu``; ``H_thth`` when ``B = I``; the tracking ``H_xx`` without an output warp), so
        that :meth:`_curvature_entries` convexifies their sum and the rest of the Gauss-Newton Hessian,
        PSD on its own, is left as it is.
        """
        columns = self._curvature_layout()
        view, L = self.view, self.layout
        N, n, m, nF = self.N, self.n, self.m, self.nF
        x, u, F, t, theta, c = self._split(z)
        v = self.B @ theta
        w = np.asarray(view.weights, float)
        width = columns.shape[1]
        ox, ou, oF = 0, n, n + m
        oth = n + m + nF
        curv = np.zeros((N, width, width))
        gn = np.zeros((N, width, width))
        lam_def = lam[: self.num_defects]
        lam_res = lam[self.num_defects : self.num_defects + self.num_residuals].reshape(N, nF)
        idx = self.state_indices
        # (1) residuals: d/dy_j of lam_res^T [R_x, R_u, R_F] over the differenced columns y_j
        positions = [ox + idx]  # block positions of the residual's arguments x[idx], u, F
        if self.uses_u:
            positions.append(ou + np.arange(m))
        positions.append(oF + np.arange(nF))
        res_cols = np.concatenate(positions)
        num_diff = idx.size + (m if self.uses_u else 0) + (0 if self._residual_affine_in_F else nF)
        zero_u = np.zeros(m)

        def jac_row(k, xk, uk, Fk):
            _, R_x, R_u, _, R_F = self.form.residual(xk, uk, t[k], Fk)
            parts = [R_x]
            if self.uses_u:
                parts.append(np.asarray(R_u).reshape(nF, m))
            parts.append(np.asarray(R_F).reshape(nF, nF))
            return lam_res[k] @ np.hstack(parts)

        if self.form.residual_curvature is not None:  # the system's own batched curvature
            active_points = np.flatnonzero(np.any(lam_res != 0, axis=1))
            if active_points.size:
                hess = np.asarray(
                    self.form.residual_curvature(
                        x[active_points][:, idx],
                        u[active_points] if m else np.zeros((active_points.size, 0)),
                        t[active_points],
                        F[active_points],
                        lam_res[active_points],
                    ),
                    float,
                )
                if hess.shape != (active_points.size, res_cols.size, res_cols.size):
                    raise SolverError(
                        f"{view.system.name}: residual_curvature returned shape {hess.shape}, expected "
                        f"({active_points.size}, {res_cols.size}, {res_cols.size})"
                    )
                curv[active_points[:, None, None], res_cols[None, :, None], res_cols[None, None, :]] += hess
        else:  # differences of the residual's Jacobian, one call per point and column
            for k in range(N):
                if not np.any(lam_res[k]):
                    continue
                args = np.concatenate([x[k, idx], u[k] if self.uses_u else np.zeros(0), F[k]])
                hess = np.zeros((res_cols.size, res_cols.size))
                for j in range(num_diff):
                    step = 1e-5 * (1 + abs(args[j]))
                    rows = []
                    for sign in (1.0, -1.0):
                        a = args.copy()
                        a[j] += sign * step
                        xk = a[: idx.size]
                        uk = a[idx.size : idx.size + m] if self.uses_u else (u[k] if m else zero_u)
                        rows.append(jac_row(k, xk, uk, a[res_cols.size - nF :]))
                    hess[:, j] = (rows[0] - rows[1]) / (2 * step)
                if self._residual_affine_in_F:  # the F columns by symmetry (F-F is zero)
                    hess[:, num_diff:] = hess[num_diff:, :].T
                hess = 0.5 * (hess + hess.T)
                curv[k][np.ix_(res_cols, res_cols)] += hess
        # (3) tracking: 2 omega_p (Q e_p)^T nabla^2 h(x_p) over the output states
        system = view.system
        omega = view.tracking_scale * w
        if system.output_matrix is None:
            out_idx = np.asarray(system.output_state_indices)
            target = view.target(c)
            Q = np.asarray(view.Q, float)
            separable = L.c is None  # the tracking's Gauss-Newton H_xx is then separable by points
            y, h_all = system.outputs(x, jacobian=True)
            G = (y - target) @ Q.T
            if separable:
                ho = h_all[:, :, out_idx]
                block = 2 * omega[:, None, None] * np.einsum("kpi,pq,kqj->kij", ho, Q, ho)
                gn[:, (ox + out_idx)[:, None], (ox + out_idx)[None, :]] += block
            # 2 omega_p nabla^2 (G_p^T h): the system's closed form or its differences (ControlSystem)
            hess = np.asarray(system.output_curvature(x, G), float)
            curv[:, (ox + out_idx)[:, None], (ox + out_idx)[None, :]] += 2 * omega[:, None, None] * hess
        elif L.c is None:
            C = np.asarray(system.output_matrix, float)
            out_idx = np.flatnonzero(np.any(C != 0, axis=0))
            Co = C[:, out_idx]
            block = Co.T @ np.asarray(view.Q, float) @ Co
            gn[:, (ox + out_idx)[:, None], (ox + out_idx)[None, :]] += 2 * omega[:, None, None] * block[None]
        R_u = np.asarray(view.R_u, float)
        effort = bool(m and np.any(R_u != 0))
        if effort:
            scale = w / view.duration if view.effort == "system_time_average" else w * v
            gn[:, ou : ou + m, ou : ou + m] += 2 * scale[:, None, None] * R_u[None]
        if self._curvature_theta:
            if view.R_v > 0 and view.effort != "system_time_average":
                gn[:, oth, oth] += 2 * view.R_v * w
            # (2) defects: row r, state i holds beta_rp v_p g_p[i], g_p = A_x x_p + A_u u_p + A_F F_p
            T = self._terms
            Lam = np.zeros((N, n))
            np.add.at(Lam, T.g_points, T.g_coefficients[:, None] * lam_def.reshape(-1, n)[T.g_rows])
            cross = [(ox, Lam @ np.asarray(self.form.A_x, float)), (oF, Lam @ np.asarray(self.form.A_F, float))]
            if m:
                cross.append((ou, Lam @ np.asarray(self.form.A_u, float)))
            # (4) effort: d^2/dtheta_p du_p of w_p v_p u_p^T R_u u_p
            if effort and view.effort != "system_time_average":
                cross.append((ou, 2 * w[:, None] * (u @ R_u)))
            for offset, values in cross:
                size = values.shape[1]
                curv[:, oth, offset : offset + size] += values
                curv[:, offset : offset + size, oth] += values
        return columns, curv, gn

    @staticmethod
    def convexify(blocks: np.ndarray) -> np.ndarray:
        """Each symmetric block (N, w, w) with its negative eigenvalues clipped at 0 (PSD)."""
        blocks = 0.5 * (blocks + np.swapaxes(blocks, 1, 2))
        # One LAPACK call per block, by divide and conquer (?syevd, NumPy's driver; 0.22 ms per 50 x 50 block).
        # Not MRRR (?syevr, driver="evr"): it stops with "Internal Error" (INFO > 0) on some of these blocks,
        # whose eigenvalues cluster at 0 (scipy#17880; met at iteration 21 of the puppet's DTW start, default
        # mesh, no rollout).  QR (?syev) is the fallback should ?syevd not converge.
        out = np.empty_like(blocks)
        for k, block in enumerate(blocks):
            try:
                eigenvalues, vectors = scipy.linalg.eigh(block, driver="evd")
            except np.linalg.LinAlgError:
                eigenvalues, vectors = scipy.linalg.eigh(block, driver="ev")
            out[k] = (vectors * np.maximum(eigenvalues, 0.0)) @ vectors.T
        return out

    def _curvature_entries(self, z, lam, convexified: bool = True):
        """The curvature as Hessian entries ``(rows, cols, values)`` on a fixed pattern (the dense per-point
        blocks, zeros when ``lam`` is None): ``convexify(gn + curvature) - gn``, or with ``convexified`` False
        the curvature itself."""
        columns = self._curvature_layout()
        N, width = columns.shape
        rows = np.repeat(columns, width, axis=1).ravel()
        cols = np.tile(columns, (1, width)).ravel()
        if lam is None:
            return rows, cols, np.zeros(rows.size)
        _, curv, gn = self.curvature_blocks(z, lam)
        if not convexified:
            return rows, cols, curv.ravel()
        return rows, cols, (self.convexify(gn + curv) - gn).ravel()

    def lagrangian_hessian(self, z: np.ndarray, lam: np.ndarray) -> sp.csr_matrix:
        """The Gauss-Newton Hessian plus the (unconvexified) curvature of :meth:`curvature_blocks` (CSR)."""
        _, _, (hr, hc, hd) = self._cost_derivatives(z)
        columns, curv, _ = self.curvature_blocks(z, lam)
        width = columns.shape[1]
        rows = np.concatenate([hr, np.repeat(columns, width, axis=1).ravel()])
        cols = np.concatenate([hc, np.tile(columns, (1, width)).ravel()])
        return sp.csr_matrix((np.concatenate([hd, curv.ravel()]), (rows, cols)), shape=(self.num_vars, self.num_vars))

    # ------------------------------------------------------ optimality
    def reduced_gradient(self, z: np.ndarray, barrier_mu: float | None = None) -> np.ndarray:
        """The cost's gradient in the controls ``(u, theta, c)`` along the constraints, by the discrete costates.

        The constraints are causal: at a feasible ``z`` they fix the dependent variables ``y`` (``x`` after
        ``x_0``, every ``F``, ``t`` after ``t_0``) given the controls ``w``, with ``J_y`` square and
        nonsingular.  The multipliers ``lambda`` of ``J_y^T lambda = g_y`` are the discrete costates of
        the scheme's defects (for the trapezoid, those of the paper's (27) up to the quadrature weights),
        and ``dJ/dw = g_w - J_w^T lambda`` is the gradient whose vanishing is the FONCs (12)-(13), (28),
        (35)/(40)-(41) of the discretised problem.  Returns (num_vars,), zero outside ``w``.

        With linear rows (the input-rate bound) the gradient is that of the cost plus ``barrier_mu`` times
        their log barrier (default :class:`GaussNewtonOptions`' ``barrier_final``): the barrier's gradient
        ``-mu G^T (omega / s)`` is the rows' term ``-G^T lambda`` of the KKT conditions with the interior
        multipliers ``lambda = mu omega / s``, so at a converged solve it vanishes with the rest.
        """
        g = self._objective_gradient(z, barrier_mu)
        _, J = self.constraints_jacobian(z)
        dependent, controls = self.dependent_indices, self.control_indices
        J = J.tocsc()
        J_y, J_w = J[:, dependent], J[:, controls]
        if J_y.shape[0] != J_y.shape[1]:
            raise SolverError(f"reduced gradient: {J_y.shape[0]} constraints fix {J_y.shape[1]} dependent variables")

        costates = splu(J_y.T.tocsc()).solve(g[dependent])
        gradient = np.zeros(self.num_vars)
        gradient[controls] = g[controls] - J_w.T @ costates
        return gradient

    def first_order_residual(self, z: np.ndarray, z_initial: np.ndarray) -> float:
        """``||P dJ/dw (z)|| / ||P dJ/dw (z_initial)||``: the FONC residual on the program's own scheme.

        ``dJ/dw`` is :meth:`reduced_gradient`; ``P`` zeroes the components of controls held at a simple
        bound that the gradient pushes outward (the projected gradient); the norm is the L2 norm of the
        continuous problem, ``sum_k (dJ/du_k)^2 / w_k`` for the per-point inputs (and rates, for a
        nonparametric warp), as :func:`~workbench.optim.costate.fonc_residual` measures it on the trapezoid.
        0 means a first-order point of the discretised problem; 1 no better than ``z_initial``.
        """
        numerator = self._projected_norm(z)
        denominator = self._projected_norm(z_initial)
        if not denominator > 0:
            raise InputError("first_order_residual: the gradient vanishes at the initial point; the ratio is undefined")
        return numerator / denominator

    def fitted_first_order_residual(self, z: np.ndarray, z_initial: np.ndarray) -> float:
        """``||r(z)|| / ||r(z_initial)||``: the residual of the paper's first-order conditions with fitted costates.

        On the scheme the conditions are the Lagrangian's stationarity, one row per variable: the rows of the
        states ``x_k`` are the discrete costate equation (16)-(17) (the defects' multipliers ``lambda`` are the
        costates ``p_k``), those of ``u``, ``theta`` and ``c`` the gradient (18), (13)/(28), (35).
        :meth:`first_order_residual` solves the state rows exactly, backward, and reports the rest; along a
        motion that is unstable open loop that solve multiplies whatever the state rows miss by the adjoint's
        growth (e^(12 t) over 6 s on the puppet's answers, ~1e31: 1e11-1e15 there whatever the solver reached).
        Here the costates (and the active linear rows' multipliers) are the least-squares ones over every row at
        once (:meth:`kkt_residual`'s, in the Euclidean norm), and ``r`` is all that is left, the costate equation's
        residual included: 0 exactly where the backward residual is 0 too (a first-order point of the discretised
        problem), and in the Euclidean norm never above it where no bound is held (the backward costates are one
        candidate of the fit).
        The norm is the continuous problem's L2 one, ``sum_k r_k^2 / w_k`` over every per-point variable
        (``x``, ``u``, ``F``, ``t``, and a nonparametric warp's rates), 1 for a parametric warp's ``theta`` and
        for ``c``; components held at a bound the gradient pushes against are left out, as in
        :meth:`first_order_residual`.  1 means no nearer the conditions than ``z_initial``.
        """
        numerator, denominator = self._fitted_norm(z), self._fitted_norm(z_initial)
        if not denominator > 0:
            raise InputError(
                "fitted_first_order_residual: the conditions hold at the initial point; the ratio is undefined"
            )
        return numerator / denominator

    def _fitted_norm(self, z):
        w = np.asarray(self.view.weights, float)
        if not np.all(w > 0):
            raise SolverError("fitted_first_order_residual: the quadrature weights must be positive")
        L = self.layout
        metric = self._l2_metric((L.x, L.u, L.F, L.t))
        # The costates fitted in the Euclidean norm (kkt_residual's), measured in the L2 one: fitted in the L2 norm
        # itself (the columns scaled by 1 / sqrt(w), up to 100 on the 1.25 ms steps) the quasi-definite system broke
        # down on bench answers (QDLDL: not quasi-definite; with w as its first block, no error but normal equations
        # off by 9.6 relative, measured), where this one is the KKT residual's, solved at every answer.
        fit = self._fitted_stationarity(z)
        free = fit["free"]
        return float(np.sqrt(np.sum(metric[free] * fit["residual"][free] ** 2)))

    def _objective_gradient(self, z: np.ndarray, barrier_mu: float | None) -> np.ndarray:
        """The cost's gradient plus ``barrier_mu`` (default ``barrier_final``) times the linear rows' barrier's."""
        _, g, _ = self._cost_derivatives(z)
        if self.num_slacks:
            mu = GaussNewtonOptions.barrier_final if barrier_mu is None else float(barrier_mu)
            g = g + self._barrier_derivatives(z, mu)[1]
        return g

    def _fitted_stationarity(self, z: np.ndarray, active_tolerance: float = 1e-4) -> dict:
        """The least-squares multipliers of :meth:`kkt_residual` at ``z`` and the stationarity residual they leave:
        ``c``, ``s`` (the linear rows' slacks), ``residual`` ``g + J^T lambda - G_A^T nu`` (num_vars,),
        ``free`` (indices of the variables not held at a bound the gradient pushes against), ``outward`` (mask of
        those held), ``lam``, ``nu`` and ``sides`` (the active row sides counted)."""
        _, g, _ = self._cost_derivatives(z)
        c, J = self.constraints_jacobian(z)
        with np.errstate(invalid="ignore"):  # infinite bounds: inf - inf compares False, as it should
            outward = (
                (self.equal)
                | ((z <= self.lb + 1e-9 * (1 + np.abs(self.lb))) & (g > 0))
                | ((z >= self.ub - 1e-9 * (1 + np.abs(self.ub))) & (g < 0))
            )
        free = np.flatnonzero(~outward)
        m = J.shape[0]
        s = self.slacks(z)
        sides = np.flatnonzero(s <= active_tolerance) if self.num_slacks else np.zeros(0, int)
        J = J.tocsc()
        for attempt in range(5):
            G_active = self._slack_G[sides].tocsc() if sides.size else sp.csc_matrix((0, self.num_vars))
            C = sp.vstack([J, -G_active]).tocsc()[:, free]
            k = C.shape[0]
            solution = _least_norm_solve(C, np.concatenate([-g[free], np.zeros(k)]))
            lam, nu = solution[free.size : free.size + m], solution[free.size + m :]
            if not np.any(nu < 0) or attempt == 4:
                break
            sides = sides[nu >= 0]
        residual = g + J.T @ lam - (G_active.T @ nu if sides.size else 0.0)
        return dict(c=c, s=s, residual=residual, free=free, outward=outward, lam=lam, nu=nu, sides=sides)

    def kkt_residual(self, z: np.ndarray, active_tolerance: float = 1e-4) -> dict:
        """The first-order (KKT) residual of the program (the NLP, not a barrier problem) at ``z``, as IPOPT scales it.

        Stationarity is ``g + J^T lambda - G_A^T nu - zeta = 0`` with ``lambda`` the equality constraints'
        multipliers, ``nu >= 0`` those of the linear rows' sides ``s = G z - h >= 0`` that are active
        (``s <= active_tolerance``, in the rows' units) and ``zeta`` the simple bounds' (a variable at a
        bound that the gradient pushes outward there is held: its component is ``zeta``'s).  The multipliers
        are the least-squares ones, ``min ||g_F + J_F^T lambda - G_AF^T nu||`` over the free variables,
        solved as the quasi-definite system ``[[I, C^T], [C, -eps I]] [r; (lambda, -nu)] = [-g_F; 0]`` with
        ``C = [J_F; G_AF]``; an active side whose ``nu`` comes out negative (the cost wants to leave it) is
        freed and the system solved again, so that every ``nu`` counted has the right sign (at most five
        passes; ``wrong_sign`` is what is left).  Returns ``stationarity`` ``||r||_inf``,
        ``complementarity`` ``max s nu`` over the active sides, ``scaled`` ``max(stationarity,
        complementarity) / s_d`` with IPOPT's ``s_d = max(100, ||(lambda, nu, zeta)||_1 / count) / 100``
        (Wachter and Biegler 2006, eq. 5), ``violation`` the largest violation of the equality constraints
        and the linear rows, ``multiplier_norm`` ``||lambda||_inf``, ``active_rows`` the sides counted and
        ``wrong_sign`` ``max(0, -nu)``.  The issue's convergence test is ``scaled <= 1e-6``.  The default
        ``active_tolerance`` (1e-4 m/s on the puppet's handle-rate rows) counts the sides an interior-point
        answer converged to 1e-6 sits near (slacks ``mu / nu`` of 1e-6 to 1e-5): counted inactive, their
        multipliers' pull would show as stationarity error (measured 2e-5 on such an answer), counted active
        it shows as complementarity ``s nu`` instead.

        It needs no costates integrated through the motion (unlike :meth:`first_order_residual`, the reduced
        gradient along the dynamics): along an answer that is unstable open loop those grow as the motion's
        perturbations do (e^(8 t) on a puppet answer), and that ratio reached 1e19 where this stays finite.
        The same measure for every solver's answer (IPOPT's own ``inf_du`` uses its own multipliers and
        barrier, so it can be lower).
        """
        fit = self._fitted_stationarity(z, active_tolerance)
        c, s, residual, free, outward = fit["c"], fit["s"], fit["residual"], fit["free"], fit["outward"]
        lam, nu, sides = fit["lam"], fit["nu"], fit["sides"]
        m = lam.size
        stationarity = float(np.max(np.abs(residual[free]), initial=0.0))
        zeta = residual[outward & ~self.equal]  # the held bounds' multipliers
        count = m + nu.size + zeta.size
        s_d = max(100.0, float(np.sum(np.abs(lam)) + np.sum(np.abs(nu)) + np.sum(np.abs(zeta))) / max(count, 1)) / 100.0
        row_violation = float(np.max(-s, initial=0.0)) if self.num_slacks else 0.0
        complementarity = float(np.max(s[sides] * nu, initial=0.0)) if sides.size else 0.0
        return {
            "stationarity": stationarity,
            "scaled": max(stationarity, complementarity) / s_d,
            "violation": max(float(np.max(np.abs(c), initial=0.0)), row_violation),
            "multiplier_norm": float(np.max(np.abs(lam), initial=0.0)),
            "active_rows": int(sides.size),
            "complementarity": complementarity,
            "wrong_sign": float(np.max(-nu, initial=0.0)) if nu.size else 0.0,
        }

    def project(self, z: np.ndarray, tolerance: float = 1e-9, max_steps: int = 8) -> tuple[np.ndarray, float]:
        """``(z', violation)``: ``z`` moved onto the constraints by minimum-norm Newton steps.

        Each step is the least-norm ``dz`` on the free variables with ``C dz = -r``, ``C`` the equality
        constraints' Jacobian and the rows of the linear rows' sides that ``z`` violates (``r`` their values,
        ``c`` and ``s < 0``), solved as the quasi-definite ``[[I, C^T], [C, -eps I]]``; variables at a simple
        bound stay there.  Stops at ``tolerance`` (the largest violation, the constraints' own units), after
        ``max_steps``, or when a step no longer halves the violation (then the better point is kept).
        What an interior-point solve that stopped at a time limit needs: IPOPT's last iterate is a few 1e-5
        off the dynamics, and ``dz`` is of that size, so the cost moves by ``g . dz`` only.
        """
        z = np.clip(np.asarray(z, float).copy(), self.lb, self.ub)

        def residual(z):
            c, J = self.constraints_jacobian(z)
            s = self.slacks(z)
            bad = np.flatnonzero(s < 0) if self.num_slacks else np.zeros(0, int)
            C = sp.vstack([J, self._slack_G[bad]]).tocsc() if bad.size else J.tocsc()
            r = np.concatenate([c, s[bad]])
            return r, C, float(np.max(np.abs(r), initial=0.0))

        r, C, violation = residual(z)
        for _ in range(max_steps):
            if not violation > tolerance:
                break
            with np.errstate(invalid="ignore"):
                held = self.equal | (z <= self.lb) | (z >= self.ub)
            free = np.flatnonzero(~held)
            C_free = C[:, free]
            step = _least_norm_solve(C_free, np.concatenate([np.zeros(free.size), -r]))
            trial = z.copy()
            trial[free] += step[: free.size]
            trial = np.clip(trial, self.lb, self.ub)
            r_trial, C_trial, v_trial = residual(trial)
            if not v_trial < violation:
                break
            halved = v_trial <= 0.5 * violation
            z, r, C, violation = trial, r_trial, C_trial, v_trial
            if not halved:
                break
        return z, violation

    def _projected_norm(self, z):
        gradient = self.reduced_gradient(z)
        finite_lower, finite_upper = np.isfinite(self.lb), np.isfinite(self.ub)
        lower = np.where(finite_lower, self.lb, 0.0)
        upper = np.where(finite_upper, self.ub, 0.0)
        at_lower = finite_lower & (z <= lower + 1e-9 * (1 + np.abs(lower))) & (gradient > 0)
        at_upper = finite_upper & (z >= upper - 1e-9 * (1 + np.abs(upper))) & (gradient < 0)
        gradient[at_lower | at_upper] = 0.0
        metric = self._l2_metric((self.layout.u,))
        return float(np.sqrt(np.sum(metric * gradient**2)))

    def _l2_metric(self, per_point) -> np.ndarray:
        """(num_vars,): the diagonal of the continuous problem's L2 norm on ``z``, ``1 / w_k`` on the per-point
        index blocks ``per_point`` (each (N,) or (N, k)) and on a nonparametric warp's rates, 1 elsewhere."""
        w = np.asarray(self.view.weights, float)
        metric = np.ones(self.num_vars)
        for block in per_point:
            metric[block] = (1.0 / w).reshape((-1,) + (1,) * (np.ndim(block) - 1))
        if self.B.shape[0] == self.B.shape[1] and np.array_equal(self.B, np.eye(self.N)):
            metric[self.layout.theta] = 1.0 / w
        return metric

    # --------------------------------------------------------------- solve
    def rollout(self, z: np.ndarray) -> np.ndarray | None:
        """``z`` with ``x``, ``F``, ``t`` replaced by the exact solution of the constraints for its ``(u, theta)``.

        The constraints are causal: ``t`` follows from ``theta``, ``F_0`` from ``R(x_0, ...) = 0`` (affine
        in ``F``), and interval ``k``'s defect with knot ``k+1``'s residual fix ``(x_{k+1}, F_{k+1})``
        given knot ``k``.  That ``n + n_F`` system is one stage of the scheme, solved by its
        :meth:`~workbench.optim.schemes.TrapezoidScheme.solve_stage` (Newton from ``z``'s own values, the
        QP's prediction, usually one or two iterations from the answer; the scheme's tolerances, relative
        to ``1 + |x_{k+1}|_inf``).  Returns None when a stage fails (a stiff or diverging trial point, a
        non-finite value, a singular step).
        """
        L, form = self.layout, self.form
        N, n, m = self.N, self.n, self.m
        z = z.copy()
        x, u, F = z[L.x].copy(), z[L.u], z[L.F].copy()
        x[0] = self.view.x0
        theta = z[L.theta]
        v = self.B @ theta
        t = np.concatenate([[0.0], np.cumsum(self.D @ theta)])
        A_x, A_F = np.asarray(form.A_x, float), np.asarray(form.A_F, float)
        Au_u = u @ np.asarray(form.A_u, float).T if m else np.zeros((N, n))
        idx = self.state_indices
        zero_u = np.zeros(m)

        def residual(k, xk, Fk):
            return form.residual(xk[idx], u[k] if m else zero_u, t[k], Fk)

        try:
            return self._rollout(z, x, F, t, v, A_x, A_F, Au_u, residual)
        except (WorkbenchError, np.linalg.LinAlgError, FloatingPointError):  # a diverged trial: say so
            return None

    def _rollout(self, z, x, F, t, v, A_x, A_F, Au_u, residual):
        L, n, nF, N = self.layout, self.n, self.nF, self.N
        idx = self.state_indices
        scheme = self.scheme
        if not hasattr(self, "_stage_data"):
            self._stage_data = self._build_stages()

        R, _, _, _, R_F = residual(0, x[0], F[0])
        F[0] = F[0] - np.linalg.solve(R_F, R)
        g = np.zeros((N, n))
        g[0] = A_x @ x[0] + A_F @ F[0] + Au_u[0]
        width = n + nF
        R_full = np.zeros((nF, n))

        for rows_x, rows_g, unknown, S_x, S_g, known_x, known_g in self._stage_data:
            P = unknown.size
            # the known points' part of each row (per state): sum alpha x_p + sum beta v_p g_p
            known = S_x @ x[known_x] + (S_g * v[known_g][None, :]) @ g[known_g] if known_g.size else S_x @ x[known_x]
            Sx_u, Sg_u = rows_x, rows_g * v[unknown][None, :]  # (P, P): the unknown points' coefficients
            constant = Sg_u @ Au_u[unknown]
            jacobian = np.zeros((P * width, P * width))
            for a in range(P):  # defect rows (a) against the unknown points (b): alpha I + beta v A
                for b in range(P):
                    jacobian[a * n : (a + 1) * n, b * width : b * width + n] = Sx_u[a, b] * np.eye(n) + Sg_u[a, b] * A_x
                    jacobian[a * n : (a + 1) * n, b * width + n : (b + 1) * width] = Sg_u[a, b] * A_F

            def stage(
                zk, P=P, unknown=unknown, known=known, constant=constant, Sx_u=Sx_u, Sg_u=Sg_u, jacobian=jacobian
            ):
                blocks = zk.reshape(P, width)
                xs, Fs = blocks[:, :n], blocks[:, n:]
                gs = xs @ A_x.T + Fs @ A_F.T
                values = [(known + Sx_u @ xs + Sg_u @ gs + constant).ravel()]
                for b in range(P):
                    Rb, R_x, _, _, R_F = residual(unknown[b], xs[b], Fs[b])
                    values.append(Rb)
                    R_full[:, idx] = R_x
                    row = P * n + b * nF
                    jacobian[row : row + nF, b * width : b * width + n] = R_full
                    jacobian[row : row + nF, b * width + n : (b + 1) * width] = R_F
                return np.concatenate(values), jacobian

            def state_size(zk, P=P):  # the tolerances are relative to |x|, not to the forces F
                return float(np.max(np.abs(zk.reshape(P, width)[:, :n])))

            start = np.hstack([x[unknown], F[unknown]]).ravel()
            zk, _ = scheme.solve_stage(stage, start, scale=state_size)
            blocks = zk.reshape(P, width)
            x[unknown], F[unknown] = blocks[:, :n], blocks[:, n:]
            g[unknown] = x[unknown] @ A_x.T + F[unknown] @ A_F.T + Au_u[unknown]
        z[L.x], z[L.F], z[L.t] = x, F, t
        return z

    def _build_stages(self):
        """Per stage of the scheme: its rows' coefficients on the unknown points ``(P, P)`` (alpha, beta)
        and on the known points they read (alpha over ``known_x``, beta over ``known_g``)."""
        S_x, S_g = self._terms.matrices(self.N)
        stages = []
        for rows, unknown in self.scheme.stages(self.N):
            known_x = np.setdiff1d(np.flatnonzero(np.any(S_x[rows] != 0, axis=0)), unknown)
            known_g = np.setdiff1d(np.flatnonzero(np.any(S_g[rows] != 0, axis=0)), unknown)
            stages.append(
                (
                    S_x[np.ix_(rows, unknown)],
                    S_g[np.ix_(rows, unknown)],
                    unknown,
                    S_x[np.ix_(rows, known_x)],
                    S_g[np.ix_(rows, known_g)],
                    known_x,
                    known_g,
                )
            )
        return stages

    def _rollout_within_bounds(self, z):
        """:meth:`rollout`, or None if it fails or leaves a simple bound (the chord corrections then take over)."""
        rolled = self.rollout(z)
        if rolled is None or np.any(rolled < self.lb) or np.any(rolled > self.ub):
            return None
        return rolled

    # ------------------------------------------------------- warp rows
    def _row_rhs(self, theta, row_side):
        """The held rows' right-hand sides ``bound_r - a_r^T theta`` (0 for the others): the QP lands on them."""
        if not self.num_rows:
            return np.zeros(0)
        Av = self.row_A @ theta
        return np.where(row_side < 0, self.row_lower - Av, np.where(row_side > 0, self.row_upper - Av, 0.0))

    def _row_basis(self, row_side):
        """An orthonormal basis (nθ, r) of the held rows' span."""
        held = self.row_A[row_side != 0]
        if held.shape[0] == 0:
            return np.zeros((self.row_A.shape[1], 0))
        q, r = np.linalg.qr(held.T)
        keep = np.abs(np.diag(r)) > 1e-10 * max(1.0, float(np.max(np.abs(r))))
        return q[:, keep]

    def _independent(self, rows, basis):
        """Mask of ``rows`` (r, nθ) not in the span of ``basis`` (relative 1e-10)."""
        residual = rows - (rows @ basis) @ basis.T
        return np.linalg.norm(residual, axis=1) > 1e-10 * np.maximum(np.linalg.norm(rows, axis=1), 1e-300)

    def _row_step_limit(self, theta, d_theta, row_side):
        """``(limit, blocking rows, sides)``: the largest ``a <= 1`` keeping the free rows within their bounds.

        Rows in the span of the held ones are left out (they are fixed while those are held); a row is
        moving only if ``|a_r^T d|`` exceeds the roundoff of its products.
        """
        empty = np.zeros(0, int)
        if not self.num_rows:
            return 1.0, empty, empty
        A = self.row_A
        free = row_side == 0
        if not np.any(free):
            return 1.0, empty, empty
        free[free] = self._independent(A[free], self._row_basis(row_side))
        Av, Ad = A @ theta, A @ d_theta
        noise = 1e-13 * (np.abs(A) @ np.abs(d_theta)) + 1e-300
        down = free & (Ad < -noise)
        up = free & (Ad > noise) & np.isfinite(self.row_upper)
        limits = np.full(self.num_rows, np.inf)
        limits[down] = np.maximum(Av[down] - self.row_lower[down], 0.0) / -Ad[down]
        limits[up] = np.maximum(self.row_upper[up] - Av[up], 0.0) / Ad[up]
        limit = float(np.min(limits))
        if limit >= 1.0:
            return 1.0, empty, empty
        limit = max(0.0, limit)
        blocking = np.flatnonzero(limits <= limit * (1 + 1e-12) + 1e-15)
        return limit, blocking, np.where(Ad[blocking] < 0, -1, 1)

    def _hold_rows(self, row_side, blocking, sides):
        """Hold the blocking rows one at a time, skipping those in the span of the rows already held."""
        for r, side in zip(blocking, sides):
            if self._independent(self.row_A[r : r + 1], self._row_basis(row_side))[0]:
                row_side[r] = side

    def _rows_hold(self, theta, reference_theta):
        """Whether ``theta`` keeps every row within its bounds, or at most as far out as ``reference_theta``."""
        if not self.num_rows:
            return True
        A = self.row_A
        slack = 1e-12 * (1.0 + np.abs(self.row_lower))
        Av, Av0 = A @ theta, A @ reference_theta
        low_floor = np.minimum(Av0 - self.row_lower, 0.0) - slack
        ok = np.all(Av - self.row_lower >= low_floor)
        finite = np.isfinite(self.row_upper)
        if np.any(finite):
            high_floor = np.minimum(self.row_upper[finite] - Av0[finite], 0.0) - slack[finite]
            ok = ok and bool(np.all(self.row_upper[finite] - Av[finite] >= high_floor))
        return bool(ok)

    def _restore(self, z, kkt, active, row_side, tolerance, mixing_depth: int):
        """Chord steps back onto the constraints from a trial point (second-order corrections).

        Used when :meth:`rollout` fails.  Each chord step is the least-``H``-norm move onto the
        constraints linearised at the iterate, ``[H J^T; J 0] [s; .] = [0; -c(z)]``, with the
        iteration's factorisation (a few milliseconds each; held warp rows kept on their bounds).
        Stops at ``tolerance``, when a step no longer halves the violation or would push ``theta``
        across a warp row, or after :data:`CHORD_MAX_STEPS`; returns ``(z, c(z))``, ``c`` None when the
        constraints are not finite.  A chord step whose refinement stalls is taken as refined, without the
        KKT solve's GMRES and LU fallbacks: the violation it leaves judges it, as any chord step's does.
        Measured on the puppet's default program, five starts of 112 s two at a time, the same run
        conditions: 1.962 / 2.473 / 2.371 / 2.532 / 2.647 without them against 2.460 / 2.533 / 2.640 / 2.674 /
        2.736 with them (GMRES had taken up to 2 s per chord step); a second run of the same chord steps ended
        starts 0-3 at 2.499 / 2.778 / 2.640 / 2.250: the runs' spread is as large as the difference.

        The chord steps are a fixed-point iteration ``z <- G(z) = z + s(z)``, which contracts only linearly (by
        0.3-0.4 a step on the puppet); from the second step on, Anderson mixing (Anderson 1965; Walker and Ni
        2011, type II) of the last ``mixing_depth`` corrections (``GaussNewtonOptions.chord_mixing_depth``) takes
        ``z <- G(z_k) - dG gamma``, ``gamma`` the least-squares fit ``dF gamma ~ s(z_k)`` of the corrections'
        differences ``dF`` (``dG`` the same of ``G``): the secant step on the chords' own history, no more solves.
        A mixed point is kept only if it halves the violation as a chord step must; otherwise the plain chord step
        is tried, as before.
        """
        c = self.constraints(z)
        if not np.all(np.isfinite(c)):
            return z, None
        nz = self.num_vars
        violation = float(np.max(np.abs(c), initial=0.0))
        # The last chord iterates z_k and their corrections s(z_k): the mixing's window, no more kept.
        points: deque[np.ndarray] = deque(maxlen=mixing_depth + 1)
        corrections: deque[np.ndarray] = deque(maxlen=mixing_depth + 1)
        for _ in range(CHORD_MAX_STEPS):
            if violation <= tolerance:
                break
            kkt.check_deadline()
            theta = z[self.layout.theta]
            rhs = np.concatenate([np.zeros(nz), -c, self._row_rhs(theta, row_side)])
            try:
                correction = kkt.solve(rhs, rtol=CHORD_RTOL, fallbacks=False)[:nz]
            except ValueError:  # a non-finite or singular solve: no correction; the line search judges the point
                break
            correction[active] = 0.0
            points.append(z)
            corrections.append(correction)
            steps = [correction]
            mixed = _anderson_step(points, corrections, mixing_depth)
            if mixed is not None:
                mixed[active] = 0.0
                steps.insert(0, mixed)
            moved = False
            for number, step in enumerate(steps):
                # Inside the linear rows too (the barrier's slacks stay positive): the correction by the fraction
                # to their boundary, else every corrected trial of an infeasible-path solve may land outside them.
                step = step * self._barrier_step_limit(z, step)
                candidate = np.clip(z + step, self.lb, self.ub)
                if not self._rows_hold(candidate[self.layout.theta], theta):
                    continue
                candidate_c = self.constraints(candidate)
                if not np.all(np.isfinite(candidate_c)):
                    continue
                candidate_violation = float(np.max(np.abs(candidate_c), initial=0.0))
                if candidate_violation <= 0.5 * violation:
                    z, c, violation, moved = candidate, candidate_c, candidate_violation, True
                    break
                if number == len(steps) - 1 and candidate_violation < violation:  # the plain chord step: end there
                    z, c = candidate, candidate_c
            if not moved:
                break
        return z, c

    def solve(
        self,
        z0: np.ndarray,
        options: GaussNewtonOptions = GaussNewtonOptions(),
        progress: Callable[[int, float, float], None] | None = None,
        progress_seconds: float = 10.0,
    ) -> GaussNewtonRun:
        """Iterate from ``z0`` (the transcription's decision vector); see the module docstring.

        Each iteration: the QP step ``d`` (one KKT factorisation); trial points ``z + a d`` for
        ``a = a_max, a_max/2, ...`` (``a_max`` the first bound met), each made feasible by
        :meth:`rollout` (or, if that fails, chord corrections); the first with
        ``phi(trial) <= phi(z) + armijo * a * D phi`` is taken.  ``delta`` follows the ratio ``rho``
        of actual to predicted decrease (Levenberg-Marquardt): ``rho > 0.75`` thirds it, ``rho < 0.25``
        or a backtracked step doubles it, and a failed line search quadruples it and solves the QP again.
        Convergence is declared only at the initial damping (a heavily damped step is short whatever
        the gradient).  An iteration is not started when the last accepted step's time would take it past
        ``time_limit``.  Releases, holds and retries count against ``10 max_iterations + 100`` QPs.
        A held warp row is one more row of the KKT system (``a_r^T d_theta = bound_r - a_r^T theta``).
        """
        options.check()
        start = time.perf_counter()
        z = np.clip(np.asarray(z0, float).copy(), self.lb, self.ub)
        if options.rollout:
            rolled = self._rollout_within_bounds(z)
            if rolled is not None:
                z = rolled
        active = self.equal.copy()
        # The warp's rate-bound rows: -1 held at the lower bound, +1 at the upper one, 0 free.
        row_side = np.where(self.row_equal, -1, 0)
        num_eq = self.num_constraints
        delta = float(options.damping)
        mu = 0.0
        nz = self.num_vars
        curved = options.curvature != "gauss_newton"
        exact = options.curvature == "exact"
        inertia_shift = 0.0  # the last delta_w the inertia correction needed (exact curvature)
        # The largest delta_w used at this iterate: the QPs after a hold or a release start from it, so that every
        # active set at one iterate is judged on one model (with a bound held the tangent space is smaller and may
        # need no shift; the held bound's multiplier then came from the unshifted model and released it, and the
        # shifted model's step met it again: an oscillator cycled so 3,100 QPs at one iterate, test_gauss_newton_curvature).
        shift_floor = 0.0
        # Bounds (and warp rows) released at this iterate and met again by a zero step at it stay held until the
        # next step (anti-cycling: with several bounds blocking at once an oscillator cycled hold 3 / release 1 /
        # release 2 / hold 2 for 3,100 QPs on a positive definite model); released / pinned at this iterate:
        released_here, pinned = np.zeros(nz, bool), np.zeros(nz, bool)
        released_rows_here, pinned_rows = np.zeros(len(row_side), bool), np.zeros(len(row_side), bool)
        unpinned_at = -1
        # The watchdog (Chamberlain, Powell, Lemarechal and Pedersen 1982): the iterate a trial was taken from
        # although the merit rejected it, and what it takes to go back there.
        watch: dict | None = None
        watchdog_blocked_at = -1
        watched_steps = watched_undone = 0

        # Off the dynamics after an inertia shift above exact_curvature_shift: the curvature stays convexified
        # until the iterate is within exact_curvature_violation of them.  The last call's (z, lam, base size)
        # let the present QP's curvature be rebuilt when the switch is made.
        off_dynamics = [False]
        curvature_call: list = [None]

        def hessian(z, H_entries, lam, violation=0.0):  # the Gauss-Newton entries, and the curvature's
            if not curved:
                return H_entries
            if off_dynamics[0] and violation <= options.exact_curvature_violation:
                off_dynamics[0] = False
            convexified = (
                not exact
                or off_dynamics[0]
                or (options.exact_curvature_shift == np.inf and violation > options.exact_curvature_violation)
            )
            curvature_call[0] = (z, lam, H_entries[0].size)
            extra = self._curvature_entries(z, lam, convexified=convexified)
            return tuple(np.concatenate([a, b]) for a, b in zip(H_entries, extra))

        # The linear rows' log barrier (interior: the start must be strictly inside them).
        barrier_mu = float(options.barrier) if self.num_slacks else 0.0
        if self.num_slacks and np.any(self.slacks(z) <= 0):
            r = int(np.argmin(self.slacks(z)))
            labels = self.view.linear_rows.labels
            label = labels[self._slack_rows[r]] if labels else f"row {self._slack_rows[r]}"
            raise InputError(
                f"the start is not strictly inside the program's linear rows: {label} (slack {self.slacks(z)[r]:.3g})"
            )

        def objective(z):  # the cost plus the barrier (inf outside the rows)
            value = self.cost(z)
            return value + barrier_mu * self._barrier_value(z) if self.num_slacks else value

        # The rows' multipliers (primal-dual barrier): lambda s = mu omega at the barrier problem's solution.
        duals = barrier_mu * self._slack_weights / self.slacks(z) if self.num_slacks else np.zeros(0)

        barrier_slice = [slice(0, 0)]  # where the barrier's curvature sits in the Hessian entries

        def objective_derivatives(z):  # (objective, gradient, Hessian entries, the cost alone)
            value, gradient, entries = self._cost_derivatives(z)
            if not self.num_slacks:
                return value, gradient, entries, value
            b, gb, Hb = self._barrier_derivatives(z, barrier_mu, duals)
            barrier_slice[0] = slice(entries[0].size, entries[0].size + Hb[0].size)
            return value + b, gradient + gb, tuple(np.concatenate([a, e]) for a, e in zip(entries, Hb)), value

        cost, grad, H_entries, true_cost = objective_derivatives(z)
        H_entries = hessian(z, H_entries, None)  # zeros: no multipliers yet, but the pattern is fixed
        c, J_entries = self._constraints(z, jacobian=True)
        history = [(true_cost, float(np.max(np.abs(c), initial=0.0)), 0.0)]
        # The answer is the last iterate if it satisfies the constraints, else the best one that did
        # (a held state bound can leave the last steps' chord corrections slightly off the dynamics).
        best_feasible = (true_cost, z.copy()) if history[0][1] <= options.feasibility_tolerance else None
        recorded = z  # the iterate of history[-1]: what a numerical failure mid-solve returns
        status, message = SolveStatus.MAX_ITERATIONS, f"stopped after {options.max_iterations} iterations"
        last_report = 0.0
        iteration = factorisations = 0
        damping_reset_at = -1
        # Releases, holds and damping retries solve the QP again without a step: bound them too.
        max_factorisations = 10 * options.max_iterations + 100
        kkt = _KKT(nz, num_eq + self.num_rows, None if options.time_limit is None else start + options.time_limit)
        J_all = self._kkt_entries(J_entries)

        def elapsed():
            return time.perf_counter() - start

        def merit(cost_value, constraint_values):
            return cost_value + mu * float(np.sum(np.abs(constraint_values)))

        def say(text):
            if options.verbose:
                print(f"    gauss-newton {iteration}: {text}", flush=True)

        try:
            while iteration < options.max_iterations:
                # Not started if it would end past the limit, judged by the last accepted step's time: an
                # iteration of the puppet takes 2-5 s, and a bench start with 112 s for its solve took 120.0 s.
                expected = history[-1][2] - history[-2][2] if len(history) > 1 else 0.0
                if options.time_limit is not None and elapsed() + expected > options.time_limit:
                    raise _TimeUp
                if factorisations >= max_factorisations:
                    status, message = (
                        SolveStatus.LINE_SEARCH_FAILED,
                        (f"{factorisations} QPs solved for {iteration} steps: the active set or the damping cycles"),
                    )
                    break
                free = ~active
                theta = z[self.layout.theta]
                rows_on = np.concatenate([np.ones(num_eq, bool), row_side != 0])
                try:
                    factorisations += 1
                    kkt.factor(H_entries, J_all, active, delta + shift_floor, rows_on)
                    if exact:
                        extra, tries = kkt.correct_inertia(
                            H_entries, J_all, active, delta + shift_floor, rows_on, inertia_shift
                        )
                        factorisations += tries
                        if extra > 0:  # IPOPT's delta_w^last: kept through QPs that need none
                            shift_floor += extra
                            inertia_shift = shift_floor
                        if shift_floor > options.exact_curvature_shift and not off_dynamics[0]:
                            off_dynamics[0] = True
                            z_c, lam_c, base = curvature_call[0]
                            H_entries = hessian(z_c, tuple(a[:base] for a in H_entries), lam_c, np.inf)
                            shift_floor = inertia_shift = 0.0
                            say(
                                f"inertia shift {extra:.2g}: the constraints' curvature convexified until the "
                                f"iterate is within {options.exact_curvature_violation:g} of them"
                            )
                            continue
                    solution = kkt.solve(np.concatenate([-grad * free, -c, self._row_rhs(theta, row_side)]))
                except (ValueError, RuntimeError) as error:  # QDLDL: not quasi-definite, or a non-finite solve
                    if exact and isinstance(error, RuntimeError) and shift_floor < 1e10:
                        # A zero pivot: the exact model is singular here, which is the inertia correction's to shift
                        # (IPOPT's delta_w, from 1e-4 growing 8-fold), not the damping's: raised tenfold, the damping
                        # outlives the iterate.  Measured on an oscillator restarted from its optimum 1.6e-10 inside
                        # its rows, the barrier's curvature ~1e17 there: every one of eight starts' first QP had an
                        # exactly zero pivot at delta = 0.05, and their restoring steps ended at 0.17 instead of 0.017.
                        shift_floor = max(1e-4, 8 * shift_floor)
                        inertia_shift = shift_floor
                        continue
                    delta *= 10
                    say(f"KKT solve failed ({error}): damping -> {delta:.2g}")
                    if delta > 1e8:
                        status, message = (
                            SolveStatus.LINE_SEARCH_FAILED,
                            f"KKT matrix singular even with damping {delta:g}: {error}",
                        )
                        break
                    continue
                d, lam = solution[:nz], solution[nz:]
                d[active] = 0.0
                # Release the bounds whose multiplier has the wrong sign (the QP wants to leave them).
                held = active & ~self.equal
                held_rows = (row_side != 0) & ~self.row_equal
                release = np.zeros_like(held)
                release_rows = np.zeros_like(held_rows)
                # A multiplier within roundoff of zero does not release (a degenerate bound would cycle).
                threshold = 1e-10 * (1.0 + float(np.max(np.abs(grad), initial=0.0)))
                if np.any(held):
                    reduced = kkt.bound_multipliers(grad, d, lam, H_entries, J_all)
                    at_lower = held & (np.abs(z - self.lb) <= np.abs(z - self.ub))
                    release = (at_lower & (reduced < -threshold)) | (held & ~at_lower & (reduced > threshold))
                    release &= ~pinned
                if np.any(held_rows):
                    # g + H d + J^T lambda = 0 with lambda_r a_r: a lower bound holds while lambda_r <= 0, an
                    # upper one while lambda_r >= 0.
                    lam_rows = lam[num_eq:]
                    release_rows = held_rows & (
                        ((row_side < 0) & (lam_rows > threshold)) | ((row_side > 0) & (lam_rows < -threshold))
                    )
                    release_rows &= ~pinned_rows
                if np.any(release) or np.any(release_rows):
                    active &= ~release
                    row_side[release_rows] = 0
                    released_here |= release
                    released_rows_here |= release_rows
                    say(f"released {int(np.sum(release))} bounds and {int(np.sum(release_rows))} warp rows")
                    continue
                predicted = -float(grad @ d)  # first-order decrease of the cost along d
                violation = float(np.max(np.abs(c), initial=0.0))
                barrier_solved = self.num_slacks and barrier_mu > options.barrier_final
                threshold_decrease = (
                    max(options.tolerance, options.barrier_solved_factor * barrier_mu)
                    if barrier_solved
                    else options.tolerance
                ) * (1 + abs(cost))
                if violation <= options.feasibility_tolerance and abs(predicted) <= threshold_decrease:
                    if (np.any(pinned) or np.any(pinned_rows)) and unpinned_at != iteration:
                        # A pinned bound may be held against its multiplier's sign: before convergence is declared
                        # the release test runs again with the pins lifted, once per iterate (so this cannot cycle).
                        pinned[:] = False
                        pinned_rows[:] = False
                        unpinned_at = iteration
                        continue
                    if delta > options.damping and damping_reset_at != iteration:
                        # A heavily damped step is short whatever the gradient: judge with the damping reset,
                        # once per iterate (if that step then fails its line search, the damping grows back
                        # and the judgement stands: resetting again would cycle).
                        delta = float(options.damping)
                        damping_reset_at = iteration
                        continue
                    if barrier_solved:  # this barrier problem is solved: a smaller barrier, the same point
                        barrier_mu = max(float(options.barrier_final), min(barrier_mu / 5, barrier_mu**1.5))
                        say(f"barrier mu -> {barrier_mu:.3g}")
                        cost, grad, H_entries, true_cost = objective_derivatives(z)
                        H_entries = hessian(z, H_entries, lam[:num_eq], violation)
                        continue
                    status, message = (
                        SolveStatus.CONVERGED,
                        (f"converged: predicted decrease {predicted:.2e}, largest violation {violation:.2e}"),
                    )
                    break
                mu = max(mu, 1.1 * float(np.max(np.abs(lam[:num_eq]), initial=0.0)) + 1e-8)
                # The step goes at most to the first bound it meets; that variable is then held there.
                limits = self._bound_limits(z, d, free)
                step_limit, blocking, limited_by = 1.0, None, ""
                if limits.size and float(np.min(limits)) < 1.0:
                    step_limit = max(0.0, float(np.min(limits)))
                    blocking = np.flatnonzero(limits <= step_limit * (1 + 1e-12) + 1e-15)
                    limited_by = f"bound of {self.variable_label(int(blocking[0]))}" if options.verbose else "bound"
                # The free warp rows the step meets first (general rows lower <= A theta <= upper).
                row_limit, blocking_rows, blocking_sides = self._row_step_limit(theta, d[self.layout.theta], row_side)
                if row_limit < step_limit * (1 - 1e-12) - 1e-15:
                    step_limit, blocking, limited_by = row_limit, None, "warp row"
                elif step_limit < row_limit * (1 - 1e-12) - 1e-15:
                    blocking_rows = blocking_sides = blocking_rows[:0]
                else:  # both within roundoff of the same step: both block
                    step_limit = min(step_limit, row_limit)
                # Fraction to the boundary of the linear rows (the barrier keeps them strictly inside).
                barrier_limit = self._barrier_step_limit(z, d)
                cut_by_rows = barrier_limit < step_limit
                if cut_by_rows:
                    step_limit, blocking, blocking_rows, blocking_sides = (
                        barrier_limit,
                        None,
                        blocking_rows[:0],
                        blocking_sides[:0],
                    )
                    limited_by = "linear rows' fraction to the boundary"
                model_decrease = None  # the barrier model's decrease at the step, when it replaced the QP's
                if (
                    cut_by_rows
                    and options.barrier_model_steps > 0
                    and step_limit < options.barrier_model_cut
                    and barrier_mu <= options.barrier_model_mu
                ):
                    D, decrease, tries = self._barrier_model_step(
                        z,
                        d,
                        grad,
                        H_entries,
                        barrier_slice[0],
                        duals,
                        kkt,
                        J_all,
                        active,
                        delta + shift_floor,
                        rows_on,
                        row_side,
                        barrier_mu,
                        c,
                        int(options.barrier_model_steps),
                        exact,
                    )
                    factorisations += tries
                    if D is not None and -float(grad @ D) > 0:
                        d, model_decrease = D, decrease
                        step_limit, blocking, blocking_rows, blocking_sides = (
                            1.0,
                            None,
                            blocking_rows[:0],
                            blocking_sides[:0],
                        )
                        predicted = -float(grad @ d)
                        limited_by = f"barrier model, {tries} Newton steps"
                if step_limit <= 1e-12 and (blocking is not None or blocking_rows.size):
                    # Already on the bound it would cross: hold it there and solve the QP again.
                    if blocking is not None:
                        active[blocking] = True
                        z[blocking] = np.where(d[blocking] < 0, self.lb[blocking], self.ub[blocking])
                        pinned[blocking] |= released_here[blocking]
                    self._hold_rows(row_side, blocking_rows, blocking_sides)
                    pinned_rows[blocking_rows] |= released_rows_here[blocking_rows]
                    say(f"holding {0 if blocking is None else blocking.size} bounds, {blocking_rows.size} warp rows")
                    continue
                violation_l1 = float(np.sum(np.abs(c)))
                tail_floor = (
                    max(violation, TAIL_VIOLATION_FLOOR)
                    if violation <= options.feasibility_tolerance
                    and options.tail_barrier >= 0
                    and not options.rollout
                    and (not self.num_slacks or barrier_mu <= options.tail_barrier)
                    else None
                )
                phi0 = cost + mu * violation_l1
                slope = -predicted - mu * violation_l1
                alpha, accepted = step_limit, False
                for _ in range(options.max_backtracks):
                    if options.time_limit is not None and elapsed() > options.time_limit:
                        raise _TimeUp
                    trial = z + alpha * d
                    held = active
                    if alpha == step_limit and blocking is not None:
                        trial[blocking] = np.where(d[blocking] < 0, self.lb[blocking], self.ub[blocking])
                        # ... and held there through the chord corrections: left free, they moved it back off, it
                        # was released, and the next step met it again a few 1e-3 or 1e-6 further (puppet start 0:
                        # 10 of 62 steps; 6-17 on the bounded oscillators, 0 now).
                        held = active.copy()
                        held[blocking] = True
                    rolled = self._rollout_within_bounds(trial) if options.rollout else None
                    if rolled is not None:
                        trial, trial_c = rolled, self.constraints(rolled)
                    else:
                        target = options.feasibility_tolerance if tail_floor is None else tail_floor
                        trial, trial_c = self._restore(
                            trial, kkt, held, row_side, target, int(options.chord_mixing_depth)
                        )
                    trial_cost = objective(trial) if trial_c is not None else np.inf
                    trial_merit = merit(trial_cost, trial_c) if np.isfinite(trial_cost) else np.inf
                    if trial_merit <= phi0 + options.armijo * alpha * min(slope, 0.0):
                        accepted = True
                        break
                    if (
                        tail_floor is not None
                        and np.isfinite(trial_cost)
                        and float(np.max(np.abs(trial_c), initial=0.0)) <= 2.0 * tail_floor
                        and trial_cost <= cost - options.armijo * alpha * max(predicted, 0.0)
                    ):
                        # Late in the solve, on the constraints: a trial corrected to the iterate's own
                        # violation (tail_floor) is judged by the objective alone, as rho below is.  The merit's
                        # mu ||c||_1 sums the corrections' roundoff over every row (1e-10 left against the iterate's
                        # 5e-12) and outweighed the last steps' 1e-9 decreases: on the puppet's coarse mesh (start 3,
                        # R_u 0.1) 80 of the 99 iterations after the barrier's last fall had a trial rejected so.
                        # Not letting the violation grow keeps the iterates from trading it for cost in the
                        # tolerance's band (allowed up to 1e-8, an oscillator cycled 500 iterations).
                        accepted = True
                        break
                    if (
                        options.watchdog_violation > 0
                        and watch is None
                        and watchdog_blocked_at != iteration
                        and alpha == step_limit
                        and trial_c is not None
                        and np.isfinite(trial_cost)
                        and trial_cost < cost
                        and float(np.max(np.abs(trial_c), initial=0.0)) <= options.watchdog_violation
                    ):
                        # The chord corrections (the iteration's Jacobian) could not bring the trial back onto the
                        # constraints, but the objective fell: take it, and let the next iteration's Newton step
                        # (a fresh Jacobian) do the rest; kept only if the merit has fallen after that one.
                        watch = {
                            "z": z,
                            "cost": cost,
                            "grad": grad,
                            "H_entries": H_entries,
                            "true_cost": true_cost,
                            "c": c,
                            "J_entries": J_entries,
                            "J_all": J_all,
                            "duals": duals,
                            "delta": delta,
                            "mu": mu,
                            "inertia_shift": inertia_shift,
                            "active": active.copy(),
                            "row_side": row_side.copy(),
                            "history": len(history),
                            "best_feasible": best_feasible,
                            "recorded": recorded,
                            "iteration": iteration,
                            "phi0": phi0,
                            "slope": slope,
                            "alpha": alpha,
                            "damping_reset_at": damping_reset_at,
                            "unpinned_at": unpinned_at,
                        }
                        watched_steps += 1
                        say(f"a = {alpha:.3g} taken on watch: violation left {float(np.max(np.abs(trial_c))):.1e}")
                        accepted = True
                        break
                    if options.verbose:  # the violation the corrections left: why most trials are rejected
                        left = float(np.max(np.abs(trial_c), initial=0.0)) if trial_c is not None else np.inf
                        say(
                            f"a = {alpha:.3g} rejected: objective {cost:.5f} -> {trial_cost:.5f}, violation left "
                            f"{left:.1e}, delta {delta:.2g}"
                        )
                    alpha *= 0.5
                watched_step = watch is not None and watch["iteration"] == iteration
                if watch is not None and not watched_step:
                    paid = accepted and trial_cost + watch["mu"] * float(np.sum(np.abs(trial_c))) <= watch[
                        "phi0"
                    ] + options.armijo * watch["alpha"] * min(watch["slope"], 0.0)
                    if not paid:  # back to the watched iterate, whose line search then runs as usual
                        z, cost, grad, H_entries, true_cost = (
                            watch[k] for k in ("z", "cost", "grad", "H_entries", "true_cost")
                        )
                        c, J_entries, J_all, duals, delta, mu = (
                            watch[k] for k in ("c", "J_entries", "J_all", "duals", "delta", "mu")
                        )
                        inertia_shift, best_feasible, recorded = (
                            watch["inertia_shift"],
                            watch["best_feasible"],
                            watch["recorded"],
                        )
                        damping_reset_at, unpinned_at = watch["damping_reset_at"], watch["unpinned_at"]
                        active, row_side = watch["active"].copy(), watch["row_side"].copy()
                        del history[watch["history"] :]
                        iteration = watchdog_blocked_at = watch["iteration"]
                        shift_floor = 0.0
                        for flags in (released_here, pinned, released_rows_here, pinned_rows):
                            flags[:] = False
                        watch = None
                        watched_undone += 1
                        say("watchdog: the merit did not fall, back to this iterate")
                        continue
                    watch = None
                if not accepted:
                    delta *= 4
                    if delta > 1e8:
                        status, message = (
                            SolveStatus.LINE_SEARCH_FAILED,
                            f"no step lowered the merit function (damping {delta:g})",
                        )
                        break
                    continue
                if alpha == step_limit and blocking is not None:
                    active[blocking] = True
                if alpha == step_limit and blocking_rows.size:
                    self._hold_rows(row_side, blocking_rows, blocking_sides)
                curvature = float(d @ kkt.hessian_times(d))
                model_at_alpha = alpha * predicted - 0.5 * alpha**2 * curvature  # the QP model's decrease at alpha
                if model_decrease is not None and alpha == step_limit:
                    model_at_alpha = model_decrease  # the barrier model's, exact log and all
                if violation > options.feasibility_tolerance:
                    # Off the constraints the ratio is the merit's: the model's decrease plus mu times the share
                    # alpha of the violation the linearised step removes, against the merit's actual decrease.  The
                    # cost's is negative wherever a step trades cost for feasibility: from a refinement's
                    # interpolated states (defects 1.2e-2) it doubled the damping every step to 6.6e3, whose steps
                    # then left the violation at 3e-6 after 21 iterations (measured).  On the constraints the cost's
                    # (the merit's would weigh the corrections' roundoff, mu times 1e-9 per row, against the tail's
                    # 1e-8 decreases: on the oscillator with binding rows 46 -> 71 iterations, measured).
                    model_merit = model_at_alpha + mu * alpha * violation_l1
                    rho = (phi0 - trial_merit) / model_merit if model_merit > 0 else float("nan")
                else:
                    rho = (cost - trial_cost) / model_at_alpha if model_at_alpha > 0 else float("nan")
                if watched_step:
                    pass  # the damping is judged on the step after it
                elif alpha < step_limit or rho < 0.25:
                    delta = min(2 * delta, 1e8)
                elif rho > 0.75:
                    delta = max(delta / 3, float(options.damping_floor))
                if self.num_slacks:
                    # The duals' Newton step from the linearised lambda s = mu omega, by the fraction to the
                    # boundary (lambda > 0), then kept within [1/k, k] of mu omega / s (IPOPT's kappa_Sigma).
                    s_old = self.slacks(z)
                    d_duals = (
                        barrier_mu * self._slack_weights / s_old
                        - duals
                        - (duals / s_old) * (self._slack_G @ (trial - z))
                    )
                    falling = d_duals < 0
                    step = (
                        min(1.0, float(np.min(0.995 * duals[falling] / -d_duals[falling]))) if np.any(falling) else 1.0
                    )
                    duals = duals + step * d_duals
                    centre = barrier_mu * self._slack_weights / self.slacks(trial)
                    duals = np.clip(duals, centre / 1e10, centre * 1e10)
                z = trial
                step_shift, shift_floor = shift_floor, 0.0  # the step's delta_w, for the log
                for flags in (released_here, pinned, released_rows_here, pinned_rows):
                    flags[:] = False
                # 1: the rollout recomputes x, F and t, so a held state or F bound may have left its bound.
                gap = np.minimum(np.abs(z - self.lb), np.abs(z - self.ub))
                active &= self.equal | (gap <= 1e-12 * (1.0 + np.abs(z)))
                cost, grad, H_entries, true_cost = objective_derivatives(z)
                c, J_entries = self._constraints(z, jacobian=True)
                J_all = self._kkt_entries(J_entries)
                seconds = elapsed()
                iteration += 1
                history.append((true_cost, float(np.max(np.abs(c), initial=0.0)), seconds))
                recorded = z
                if history[-1][1] <= options.feasibility_tolerance and (
                    best_feasible is None or true_cost <= best_feasible[0]
                ):
                    best_feasible = (true_cost, z.copy())
                say(
                    f"a = {alpha:.3g}"
                    + (f" (a_max {step_limit:.3g}: {limited_by})" if limited_by else "")
                    + f", rho {rho:.2f}, delta {delta:.2g}"
                    + (f", delta_w {step_shift:.2g}" if exact else "")
                    + f", cost {true_cost:.6f}, "
                    f"violation {history[-1][1]:.1e}, {seconds:.2f} s"
                    + (f", barrier mu {barrier_mu:.2g}" if self.num_slacks else "")
                )
                if progress is not None and seconds - last_report >= progress_seconds:
                    last_report = seconds
                    progress(iteration, true_cost, seconds)
                # Last, the next QP's curvature (the convexified eigendecompositions): the step is on record.
                H_entries = hessian(z, H_entries, lam[:num_eq], history[-1][1])
        except _TimeUp:
            status, message = (
                SolveStatus.TIME_LIMIT,
                f"stopped by the {options.time_limit:g} s time limit after {iteration} iterations",
            )
        except (SolverError, np.linalg.LinAlgError, FloatingPointError, RuntimeError) as error:
            # A numerical failure mid-solve (LAPACK, a singular output warp, ...) ends it at the last iterate
            # on record, not back at z0 (Transcription.solve's fallback, which lost every step taken).
            z = recorded
            status, message = (
                SolveStatus.FAILED,
                f"{type(error).__name__} after {iteration} iterations (cost {history[-1][0]:.6g}): {error}",
            )
        if self.num_slacks:
            message += f"; barrier mu {barrier_mu:.2g} on the linear rows (final {options.barrier_final:g})"
        if history[-1][1] > options.feasibility_tolerance:
            z, note, moved = self._answer_on_constraints(z, history[-1], best_feasible, options.feasibility_tolerance)
            message += note
            if moved is not None:  # the last iterate's entry records the point returned, and when
                history[-1] = (*moved, elapsed())
        return GaussNewtonRun(
            z=z,
            status=status,
            message=message,
            iterations=iteration,
            cost_history=[h[0] for h in history],
            violation_history=[h[1] for h in history],
            seconds_history=[h[2] for h in history],
            seconds=elapsed(),
            factorisations=factorisations,
            damping=delta,
            num_active_bounds=int(np.sum(active & ~self.equal)) + int(np.sum((row_side != 0) & ~self.row_equal)),
            watched_steps=watched_steps,
            watched_undone=watched_undone,
        )

    def _answer_on_constraints(self, z, last, best_feasible, tolerance):
        """``(z, note, moved)``: the answer when the last iterate ``z`` (its ``(cost, violation, seconds)``
        ``last``) misses the constraints by more than ``tolerance``; ``moved`` is the returned point's ``(cost,
        violation)`` when it is the last iterate moved onto them, else None.

        The infeasible path's iterates are on the constraints only to the chord corrections' accuracy, and a
        solve stopped by its time limit may end on one that missed ``tolerance`` by a little.  Returning the
        best feasible iterate instead threw those steps away (measured: the puppet's start 3, 112 s,
        returned iteration 47's 2.674, where the last, iteration 52, was 2.322 at 1.4e-7 off).  So the last
        iterate is first moved onto the constraints (:meth:`project`: minimum-norm Newton steps, held bounds
        kept), and is the answer if it reaches ``tolerance``, stays strictly inside the linear rows and costs
        no more than the best feasible iterate (``best_feasible``: ``(cost, z)`` or None); else the best
        feasible iterate, else ``z`` as it is."""
        try:
            projected, left = self.project(z, tolerance=tolerance)
        except (SolverError, ValueError, RuntimeError, FloatingPointError, np.linalg.LinAlgError):
            projected, left = z, np.inf  # the move failed numerically: as before, the best feasible iterate
        inside = not self.num_slacks or bool(np.all(self.slacks(projected) > 0))
        if left <= tolerance and inside:
            cost = self.cost(projected)
            if best_feasible is None or cost <= best_feasible[0]:
                note = (
                    f"; the last iterate missed the constraints by {last[1]:.1e}: moved onto them (violation "
                    f"{left:.1e}), cost {last[0]:.6g} -> {cost:.6g}"
                )
                return projected, note, (cost, left)
        if best_feasible is None:
            return z, f"; the last iterate misses the constraints by {last[1]:.1e} (no iterate met {tolerance:g})", None
        note = (
            f"; the last iterate misses the constraints by {last[1]:.1e} (moved onto them: {left:.1e}), so the best "
            f"feasible one (cost {best_feasible[0]:.6g}) is returned"
        )
        return best_feasible[1], note, None

    def _kkt_entries(self, J_entries):
        """The equality constraints' Jacobian entries with the warp rows' appended (the KKT constraint block)."""
        if not self.num_rows:
            return J_entries
        return tuple(np.concatenate([a, b]) for a, b in zip(J_entries, self._row_entries))


def compile_kkt_assembly() -> None:
    """Compile, or load from numba's on-disk cache, the KKT matrix's assembly (:mod:`workbench.optim.kkt_assembly`)
    for the argument types :class:`_KKT` passes, by factorising a 2-variable, 1-row matrix: a study calls it before
    its starts' clocks run (the first compile takes ~1 s)."""
    indices = np.arange(2)
    kkt = _KKT(2, 1)
    kkt.factor(
        (indices, indices, np.ones(2)), (np.zeros(2, indices.dtype), indices, np.ones(2)), np.zeros(2, bool), 0.0
    )


def _least_norm_solve(C, rhs: np.ndarray) -> np.ndarray:
    """``[[I, C^T], [C, -eps I]] [r; y] = rhs`` (quasi-definite, one QDLDL factorisation): with ``rhs = [-g; 0]``
    the least-squares multipliers ``y`` of ``min ||g + C^T y||`` and the residual ``r``; with ``rhs = [0; -c]``
    the least-norm step ``r`` with ``C r = -c``.  ``C`` (k, n) sparse."""
    import qdldl

    n, k = C.shape[1], C.shape[0]
    K = sp.bmat([[sp.identity(n), C.T], [C, -1e-12 * sp.identity(k)]], format="csc")
    return qdldl.Solver(sp.triu(K, format="csc"), upper=True).solve(rhs)


#: How closely each chord step solves its linear system, relative to the violation it corrects.
CHORD_RTOL = 1e-3
#: Chord steps at most per trial point (each one solve with the iteration's factors and one evaluation of the
#: constraints, ~5 ms on the puppet's coarse mesh).  The chords contract linearly, by 0.3-0.4 a step far from the
#: iterate, so ten left many trials at 1e-6-1e-8 still converging (puppet coarse mesh, start 0, 40 s: 113 of 169
#: trials rejected, all of them by the violation the corrections left).  25, measured on the same mesh against 10,
#: one process beside another: starts 0-4 at 40 / 60 / 60 / 60 / 60 s ended 1.741 / 1.372 / 1.398 / 1.351 / 1.521
#: against 1.828 / 1.412 / 1.379 / 1.401 / 1.620; 50 steps (start 0: 1.916) and a looser contraction test (0.8
#: instead of 0.5, 40 steps: 2.068) were worse, and so were a refactorisation at the trial when the chords stall
#: (1.895, fewer iterations but 0.1 s each) and the curvature computed every other iteration (starts 1, 3: 1.422,
#: 1.542).
CHORD_MAX_STEPS = 25
#: The pivoted LU's expected time as a multiple of the QDLDL factorisation's, when no LU has been measured yet
#: (measured ratios 4-160, see ``_KKT._check_lu_ends_in_time``).
LU_COST_FACTOR = 200.0
#: An LU starts only if this many times its expected time is left: SuperLU's time grows faster than QDLDL's with
#: the size (on the refinement's 1,485-point puppet program one took 115 s where 55.7 s was expected, 200 x QDLDL's
#: 0.28 s, and ended its 106 s solve at 152 s, measured).
LU_TIME_MARGIN = 3.0
#: Nor on a KKT matrix of more rows than this, whatever the time left: SuperLU's fill grows much faster than
#: QDLDL's (on the puppet's coarse mesh, 27,410 rows, 9.6 s against QDLDL's 61 ms; on the default mesh, 66,284
#: rows, 96 s against 216 ms; on the quick Hermite-Simpson program, 3,416 rows, 0.07-0.10 s), and the SQP's answer
#: to a failed solve, more damping, costs one factorisation.  Measured before the cap: with 360 s a start (R_u 0.1,
#: 813 points) start 1's last two iterations took 128 s, near convergence (damping at its 1e-10 floor, its
#: refinement stalled, GMRES failed), in one such LU, and its solve ended at the time limit.
LU_MAX_ROWS = 10_000


#: A KKT solve is accepted when each row's residual is within this fraction of the magnitudes the row sums,
#: ``(|K| |x| + |b|)_i``, where it fails the absolute test.  Late in a puppet solve the barrier's curvature puts
#: entries up to 5.5e12 in ``K`` (slacks near 0): in the slow valley of start 2's default-mesh stage every "failed"
#: solve had its largest residuals, 1.3e-9 to 4.7e-9 against the absolute 1.2e-9, in rows summing 1.4e7 to 6.7e7
#: (1e-16 of them, roundoff); refinement and GMRES stalled there (0.3-0.5 s each), the solve raised the damping
#: tenfold, 21 times in 77 iterations, and the stage crawled at ``rho`` ~2.  1e-12 is 4,500 machine epsilons.
ROUNDOFF_RESIDUAL = 1e-12


def _anderson_step(points, corrections, depth: int):
    """The step from ``points[-1]`` that Anderson mixing (type II) of the fixed-point map ``G(z) = z + s(z)`` takes,
    from the last ``depth + 1`` iterates ``points`` and their corrections ``corrections`` (``s``; sequences, the
    earlier entries ignored); None with fewer
    than two, with ``depth`` 0, or when the fit is not finite.

    With ``f_k = s(z_k)``, ``g_k = z_k + f_k`` and the differences ``dF = [f_{i+1} - f_i]``, ``dG = [g_{i+1} - g_i]``
    over the window, ``gamma = argmin |f_k - dF gamma|_2`` and the mixed point is ``g_k - dG gamma``: the step is
    ``f_k - dG gamma``.  For an affine map ``G`` with contraction ``A`` the mixed points are those of GMRES on
    ``(I - A) z = b`` (Walker and Ni 2011), so on a linear problem with ``depth`` at least its dimension the mixing
    lands on the fixed point."""
    if depth <= 0 or len(points) < 2:
        return None
    first = max(0, len(points) - 1 - depth)
    f = corrections[-1]
    dF = np.stack([corrections[i + 1] - corrections[i] for i in range(first, len(points) - 1)], axis=1)
    dG = np.stack(
        [points[i + 1] + corrections[i + 1] - points[i] - corrections[i] for i in range(first, len(points) - 1)],
        axis=1,
    )
    gamma = np.linalg.lstsq(dF, f, rcond=None)[0]
    step = f - dG @ gamma
    return step if np.all(np.isfinite(step)) else None


class _KKT:
    """The KKT matrix ``[[H + delta I, J^T], [J, 0]]`` on a fixed sparsity pattern, factorised by QDLDL.

    The pattern (every entry the Jacobian and Hessian builders can produce, and the diagonal) is
    fixed at the first factorisation, so later ones reuse QDLDL's ordering and symbolic analysis
    (``update``: 0.11 s instead of 0.15 s at 201 puppet knots).  Held variables (bounds in the active
    set, and ``x_0``, ``t_0``) get a unit diagonal and zero rows and columns, so ``d_i = 0``; constraint
    rows that are switched off (warp rows not held) get a zero row and a ``-1`` diagonal, so their
    multiplier is 0.

    The factorised matrix is ``K`` equilibrated, ``S K S`` with every row's largest entry 1 (one pass of Ruiz's
    scaling), carrying ``-REGULARISATION`` on the constraint block: with ``H + delta I`` positive definite that
    makes it quasi-definite, so ``L D L^T`` exists in any symmetric order and QDLDL may use its fill-reducing AMD
    order without pivoting; iterative refinement against the unregularised, unscaled matrix then removes the
    perturbation (to ~1e-12 here).
    """

    REGULARISATION = 1e-8

    def __init__(self, num_vars: int, num_constraints: int, deadline: float | None = None):
        self.nz, self.nc = num_vars, num_constraints
        self.size = num_vars + num_constraints
        self._factor: Any = None  # qdldl.Solver once factorised
        self._magnitudes: tuple | None = None  # (|H|, |J|) of the present factorisation, once _at_roundoff asked
        self.deadline = deadline
        self._lu: Any = None  # SuperLU's factors of this K, once the pivoted fallback has built them
        # The fallbacks' last measured costs (wall seconds): a GMRES solve, and building the pivoted LU.
        self._gmres_seconds: float | None = None
        self._lu_seconds: float | None = None
        self._factor_seconds = 0.0

    def check_deadline(self):
        """Raises the time limit (``_TimeUp``) once the wall clock is past :attr:`deadline`."""
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise _TimeUp

    def _pattern(self, H_entries, J_entries):
        """The fixed patterns of ``K``'s upper triangle (CSC), ``H`` and ``J`` (CSR), and each triplet's place in
        them (:mod:`workbench.optim.kkt_assembly`)."""
        nz, size = self.nz, self.size
        hr, hc, _ = H_entries
        jr, jc, _ = J_entries
        diagonal = np.arange(size)
        rows = np.concatenate([hr, jc, diagonal])  # J enters above the diagonal as J^T: (var, nz + row)
        cols = np.concatenate([hc, nz + jr, diagonal])
        upper = rows <= cols
        # The upper triangle in CSC, i.e. its transpose's CSR: every place kept, zeros too (QDLDL's update needs
        # the pattern it analysed).
        self._K_csc = _CsrPattern(cols[upper], rows[upper], size, size)
        places = np.full(rows.size, -1, np.int32)
        places[upper] = self._K_csc.places
        nh, nj = hr.size, jr.size
        self._k_h, self._k_j, self._k_diagonal = places[:nh], places[nh : nh + nj], places[nh + nj :]
        # H (with its diagonal) and J in CSR on the same fixed pattern, for the refinement's products (building them
        # from triplets sorted ~1M entries every time: 1.7 s of a 40 s puppet solve, measured).
        self._H_csr = _CsrPattern(np.concatenate([hr, diagonal[:nz]]), np.concatenate([hc, diagonal[:nz]]), nz, nz)
        self._h_h, self._h_diagonal = self._H_csr.places[:nh], self._H_csr.places[nh:]
        self._J_csr = _CsrPattern(jr, jc, self.nc, nz)
        self._k_values = np.empty(self._K_csc.indices.size)
        self._scale = np.ones(size)

    def factor(self, H_entries, J_entries, active, delta, rows_on=None):
        """Factorise with the variables ``active`` held and only the constraint rows ``rows_on`` (default all).

        The matrix factorised is ``K`` equilibrated and regularised (:func:`~workbench.optim.kkt_assembly.
        assemble_kkt`): one pass of Ruiz's symmetric scaling, ``K~ = S K S`` with ``s_i = 1 / sqrt(max_j |K_ij|)``,
        every row's largest entry then 1, and ``-REGULARISATION`` on ``K~``'s constraint diagonal.  Unscaled, the
        constraint block's -1e-8 is tiny against rows of 1e7 (the strings' stiffness) and large against rows that
        the barrier's 1e12 curvature starves: measured on a default-mesh KKT matrix of the puppet (75,584 rows),
        refinement needed 8 steps to 4e-12, scaled 2 (more passes: 2-3 steps); in the default-mesh stage of start
        0 a KKT solve took 10.3 factor solves on average and 3.8 scaled, the barrier model's 8.9 and 2.6, and none
        fell back to GMRES (5 before).  ``S`` is positive, so the inertia is ``K``'s.
        """
        import qdldl

        from workbench.optim.kkt_assembly import assemble_kkt

        hr, hc, hd = H_entries
        jr, jc, jd = J_entries
        # QDLDL's update silently gives wrong answers on another pattern: compare the index arrays.
        if self._factor is None or not (
            np.array_equal(hr, self._hr)
            and np.array_equal(hc, self._hc)
            and np.array_equal(jr, self._jr)
            and np.array_equal(jc, self._jc)
        ):
            self._pattern(H_entries, J_entries)
            self._hr, self._hc, self._jr, self._jc = hr.copy(), hc.copy(), jr.copy(), jc.copy()
            self._factor = None
        if rows_on is None or np.all(rows_on):
            self.off = None
            off_rows = np.zeros(self.nc, bool)
        else:
            self.off = np.where(rows_on, 0.0, -1.0)
            off_rows = ~rows_on
        K, H, J = self._K_csc, self._H_csr, self._J_csr
        h_values, j_values = np.empty(H.indices.size), np.empty(J.indices.size)
        assemble_kkt(
            hr,
            hc,
            np.asarray(hd, float),
            jr,
            jc,
            np.asarray(jd, float),
            np.asarray(active, bool),
            off_rows,
            float(delta),
            self.REGULARISATION,
            self._k_h,
            self._k_j,
            self._k_diagonal,
            K.indices,
            K.indptr,
            self._h_h,
            self._h_diagonal,
            J.places,
            self._k_values,
            h_values,
            j_values,
            self._scale,
        )
        regularised = sp.csc_matrix((self._k_values, K.indices, K.indptr), shape=(self.size, self.size))
        # H and J again, unregularised and unscaled, for the refinement; their magnitudes only if a stall asks.
        self.H = H.matrix_of(h_values)
        self.J = J.matrix_of(j_values)
        self._magnitudes = None
        self._lu = None  # the pivoted fallback's factors belong to the previous matrix
        started = time.perf_counter()
        if self._factor is None:
            self._factor = qdldl.Solver(regularised, upper=True)
        else:
            self._factor.update(regularised, upper=True)
        self._factor_seconds = time.perf_counter() - started

    def has_descent_inertia(self) -> bool:
        """Whether the factors' pivots ``D`` count ``num_vars`` positive and ``num_constraints`` negative
        (Sylvester: the inertia of ``L D L^T`` is that of ``D``); held variables' unit and switched-off rows'
        ``-1`` diagonals count as the right sign, so the test is the same whatever is held."""
        if self._factor is None:
            raise SolverError("has_descent_inertia asked before any factorisation")
        D = self._factor.factors()[1]
        return int(np.sum(D > 0)) == self.nz and int(np.sum(D < 0)) == self.nc

    def correct_inertia(self, H_entries, J_entries, active, delta, rows_on, last_shift):
        """``(delta_w, factorisations)``: factorise again with ``H + (delta + delta_w) I`` until the pivots
        have the inertia of a step that descends on the constraints' tangent space (``n`` positive, ``m``
        negative: the reduced Hessian positive definite), IPOPT's rule for ``delta_w``; 0 if the present
        factorisation already has it.  Raises ValueError if ``delta_w`` would pass 1e10 (no such shift)."""
        if self.has_descent_inertia():
            return 0.0, 0
        shift = max(1e-20, last_shift / 3) if last_shift > 0 else 1e-4
        growth = 8.0 if last_shift > 0 else 100.0
        tries = 0
        while True:
            self.factor(H_entries, J_entries, active, delta + shift, rows_on)
            tries += 1
            if self.has_descent_inertia():
                return shift, tries
            shift *= growth
            if shift > 1e10:
                raise ValueError(f"no inertia correction up to delta_w = {shift / growth:g} gives a descent step")

    def hessian_times(self, d):
        """``(H + delta I) d`` with held variables masked (their rows give ``d_i``)."""
        return self.H @ d

    def bound_multipliers(self, grad, d, lam, H_entries, J_entries):
        """``g + H d + J^T lambda`` with the unmasked ``H``, ``J``: for a held variable, the QP's bound multiplier."""
        (hr, hc, hd), (jr, jc, jd) = H_entries, J_entries
        H = sp.csr_matrix((hd, (hr, hc)), shape=(self.nz, self.nz))
        J = sp.csr_matrix((jd, (jr, jc)), shape=(self.nc, self.nz))
        return grad + H @ d + J.T @ lam

    def _times(self, x):
        top, bottom = x[: self.nz], x[self.nz :]
        lower = self.J @ top if self.off is None else self.J @ top + self.off * bottom
        return np.concatenate([self.H @ top + self.J.T @ bottom, lower])

    def solve(self, rhs, rtol: float = 0.0, fallbacks: bool = True):
        """``K^-1 rhs``, refined against the unregularised ``K``; raises ValueError if not finite.

        ``rtol``: the residual, relative to ``max |rhs|``, at which refinement may stop early (0: to roundoff).
        ``fallbacks``: False returns the refined solution as it is when refinement stalls, for a caller that
        judges the answer itself (a chord step, by the violation it leaves).

        Up to ten refinement steps (each one solve with the factors): on the puppet with the convexified
        curvature and the barrier's curvature the first solve can be off by 1e-3 relative, and refinement
        takes 6-9 steps to 1e-13 (measured).  A residual at its rows' roundoff (:meth:`_at_roundoff`) is
        accepted as it is: no solver in double precision does better.  When refinement stalls above it (the
        quasi-definite factorisation is inaccurate where ``H + delta I`` has pivots near ``delta``; measured: a
        0.84 residual on a Hermite-Simpson oscillator whose ``K`` has condition number 835), one of two fallbacks
        takes over: GMRES preconditioned by the factors, or sparse LU with partial pivoting on the unregularised ``K``
        (SuperLU), factorised once per ``K`` and then answering every later solve with it directly.  Which
        goes first is measured, not guessed: GMRES, until an LU has been built and took less time than the
        last GMRES solve.  On the puppet's default program (66,470 rows) one LU took 27 s and GMRES takes
        0.3-2.7 s (on the previous 60 ms mesh, 46,382 rows: 12 s against 0.5-1.3 s); on the quick
        Hermite-Simpson program (3,416 rows) the LU takes 0.07 s and GMRES 0.14 s, often failing there (97 of
        283 calls) before the LU anyway.  An LU expected to end past the deadline is not started
        (:meth:`_check_lu_ends_in_time`).  Past :attr:`deadline` (wall clock,
        ``time.perf_counter``; None for none) neither fallback starts: the solve raises the time limit instead
        (measured before the check: one infeasible-path iteration of the puppet's start 3 spent 51 s in its
        chord corrections' GMRES and SuperLU solves, ending the 135 s solve at 152 s).
        """
        if self._lu is not None:  # this K's refinement stalled before: its pivoted factors answer
            return self._finite(self._lu.solve(rhs))
        solution = self._factor_solve(rhs)
        size = float(np.max(np.abs(rhs)))
        scale = max(1e-12 * (1 + size), rtol * size)
        last = np.inf
        for _ in range(10):
            residual = rhs - self._times(solution)
            largest = float(np.max(np.abs(residual)))
            if largest <= scale:
                break
            # At a stall (a converging refinement gains 10-1000x a step), the residual may be the rows' roundoff.
            if largest > 0.1 * last and self._at_roundoff(residual, solution, rhs, scale):
                break
            last = largest
            solution = solution + self._factor_solve(residual)
        else:
            if not fallbacks:
                return self._finite(solution)
            tolerance = max(1e-9 * (1 + size), rtol * size)
            if not self._accurate(rhs, solution, tolerance):
                self.check_deadline()
                if self._lu_cheaper():
                    self._check_lu_ends_in_time()
                    return self._finite(self._pivoted_solve(rhs))
                solution = self._preconditioned_solve(rhs, solution, tolerance)
                if not self._accurate(rhs, solution, tolerance):
                    self.check_deadline()
                    self._check_lu_ends_in_time()
                    solution = self._pivoted_solve(rhs)
        return self._finite(solution)

    def _factor_solve(self, rhs):
        """``(S K~ S)^-1 rhs`` by the factors of the equilibrated ``K~`` (:meth:`factor`): unrefined."""
        return self._scale * self._factor.solve(self._scale * rhs)

    def _accurate(self, rhs, solution, tolerance) -> bool:
        """Whether ``solution``'s residual is within ``tolerance``, or at its rows' roundoff (:meth:`_at_roundoff`)."""
        residual = rhs - self._times(solution)
        return bool(np.max(np.abs(residual)) <= tolerance) or self._at_roundoff(residual, solution, rhs, tolerance)

    def _at_roundoff(self, residual, solution, rhs, scale) -> bool:
        """Whether every row of ``residual`` is within ``scale`` or within ``ROUNDOFF_RESIDUAL`` of the magnitudes
        that row sums, ``(|K| |x| + |b|)_i``: there the residual is the roundoff of its own computation, and no
        refinement or other solver in double precision does better (the componentwise backward error of Oettli and
        Prager, 1964, taken row by row where the absolute test fails)."""
        large = np.abs(residual) > scale
        if not np.any(large):
            return True
        if self._magnitudes is None:  # |H|, |J| of this factorisation, built at its first stall
            self._magnitudes = (abs(self.H), abs(self.J))
        abs_H, abs_J = self._magnitudes
        magnitude = np.abs(solution)
        top, bottom = magnitude[: self.nz], magnitude[self.nz :]
        lower = abs_J @ top if self.off is None else abs_J @ top + np.abs(self.off) * bottom
        row_sums = np.concatenate([abs_H @ top + abs_J.T @ bottom, lower]) + np.abs(rhs)
        return bool(np.all(np.abs(residual[large]) <= ROUNDOFF_RESIDUAL * row_sums[large]))

    def _check_lu_ends_in_time(self):
        """Raises ValueError (the caller then damps the step more, or ends its chord corrections) when the
        pivoted LU, not yet built for this matrix, is expected to end past :attr:`deadline`: SuperLU cannot be
        interrupted, and on the puppet's default program one LU took 27 s and ended its start at 125.7 s.  The
        expected time is the last LU's in this solve if one was measured, else ``LU_COST_FACTOR`` times this
        matrix's QDLDL factorisation.  The ratio grows with the size, measured: 4 on the quick Hermite-Simpson
        program (3,416 rows, 0.10 s against 0.025 s), about 160 on the default program (66,470 rows, 27 s
        against QDLDL's 0.17 s updates), and it must fit ``LU_TIME_MARGIN`` times in the time left.  Nor is it
        built, deadline or not, for a matrix of more than ``LU_MAX_ROWS`` rows."""
        if self._lu is not None:
            return
        if self.deadline is not None:
            expected = self._lu_seconds if self._lu_seconds is not None else LU_COST_FACTOR * self._factor_seconds
            left = self.deadline - time.perf_counter()
            if LU_TIME_MARGIN * expected > left:
                raise ValueError(
                    f"KKT solve not accurate and the pivoted LU (expected {expected:.1f} s) would end past the time "
                    f"limit ({left:.1f} s left)"
                )
        if self.size > LU_MAX_ROWS:
            raise ValueError(
                f"KKT solve not accurate, and the pivoted LU is not built on {self.size} rows (more than "
                f"LU_MAX_ROWS = {LU_MAX_ROWS})"
            )

    @staticmethod
    def _finite(solution):
        if not np.all(np.isfinite(solution)):
            raise ValueError("non-finite KKT solution")
        return solution

    def _lu_cheaper(self) -> bool:
        """Whether building the pivoted LU took less time, when last measured, than the last GMRES solve."""
        return (
            self._lu_seconds is not None and self._gmres_seconds is not None and self._lu_seconds < self._gmres_seconds
        )

    def _preconditioned_solve(self, rhs, start, tolerance: float = 0.0):
        """GMRES on the unregularised ``K`` preconditioned by the factors, to a residual of ``tolerance`` (the
        2-norm, so the largest entry is within it too), or if 0 to 1e-12 of ``rhs`` (measured on the puppet:
        1e-13 in 0.5-1.3 s where SuperLU took 13 s).  To 1e-12 GMRES had taken 25.6 s of start 3's 112 s (26
        calls, up to 2.7 s each) and 62.9 s of its refinement re-solve's 123 s; to the solve's own tolerance
        the start's 23 calls took 12.8 s (a different path: the iterates differ at roundoff)."""
        from scipy.sparse.linalg import LinearOperator, gmres

        started = time.perf_counter()
        size = rhs.size
        operator = LinearOperator((size, size), matvec=self._times)
        preconditioner = LinearOperator((size, size), matvec=self._factor_solve)
        accuracy = dict(rtol=0.0, atol=tolerance) if tolerance > 0 else dict(rtol=1e-12, atol=0.0)
        solution, _ = gmres(operator, rhs, x0=start, M=preconditioner, restart=50, maxiter=4, **accuracy)
        self._gmres_seconds = time.perf_counter() - started
        return solution if np.all(np.isfinite(solution)) else start

    def _pivoted_solve(self, rhs):
        """``K^-1 rhs`` by SuperLU on the unregularised ``K`` (factorised once per factorisation of ``K``)."""
        if self._lu is None:
            started = time.perf_counter()
            bottom = None if self.off is None else sp.diags(self.off)
            K = sp.bmat([[self.H, self.J.T], [self.J, bottom]], format="csc")
            try:
                self._lu = splu(K)
            except RuntimeError as error:  # exactly singular
                raise ValueError(f"singular KKT matrix: {error}") from error
            self._lu_seconds = time.perf_counter() - started
        return self._lu.solve(rhs)


class _CsrPattern:
    """A CSR sparsity pattern fixed by triplet indices ``(rows, cols)`` (duplicates summed): ``places[e]`` is triplet
    ``e``'s place in ``indices``; :meth:`matrix_of` turns values on the places into the matrix without sorting them
    again, its zeros dropped (the curvature's pattern reserves dense blocks per point: on the puppet 1.75 M places
    of which 0.36 M are nonzero, measured, and the refinement's products would run over all of them)."""

    def __init__(self, rows: np.ndarray, cols: np.ndarray, num_rows: int, num_cols: int):
        keys = rows.astype(np.int64) * num_cols + cols
        unique, places = np.unique(keys, return_inverse=True)
        self.places = places.astype(np.int32)
        self.indices = (unique % num_cols).astype(np.int32)
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(unique // num_cols, minlength=num_rows))]).astype(
            np.int32
        )
        self.shape = (num_rows, num_cols)

    def matrix_of(self, place_values: np.ndarray) -> sp.csr_matrix:
        """The matrix with ``place_values`` on the places, its zeros dropped."""
        matrix = sp.csr_matrix((place_values, self.indices.copy(), self.indptr.copy()), shape=self.shape)
        matrix.eliminate_zeros()  # in place, in the index arrays too: hence the copies
        return matrix


@dataclass
class GaussNewtonRun:
    """What :meth:`GaussNewtonSQP.solve` returns (the transcription turns it into a TrackingSolution).

    Fields: ``z`` the final decision vector; ``status`` a :class:`~workbench.optim.status.SolveStatus`
    (``converged``, ``max_iterations``, ``time_limit``, ``line_search_failed``; ``failed`` when a numerical
    error stopped the solve, ``z`` then the last iterate on record (or the best feasible one), or when
    :meth:`Transcription.solve` caught an exception; a string is converted); ``iterations`` accepted
    steps; ``cost_history``/``violation_history``/``seconds_history`` at the start and after each step
    (cost, largest constraint violation, wall seconds); ``factorisations`` KKT factorisations;
    ``damping`` the final ``delta``; ``num_active_bounds`` inequality bounds (and warp rows) held at the end;
    ``watched_steps`` the trials taken on watch (``GaussNewtonOptions.watchdog_violation``) and ``watched_undone``
    those that did not pay and were undone.
    """

    z: np.ndarray
    status: SolveStatus
    message: str
    iterations: int
    cost_history: list = field(default_factory=list)
    violation_history: list = field(default_factory=list)
    seconds_history: list = field(default_factory=list)
    seconds: float = 0.0
    factorisations: int = 0
    damping: float = 0.0
    num_active_bounds: int = 0
    watched_steps: int = 0
    watched_undone: int = 0

    def __post_init__(self):
        self.status = SolveStatus(self.status)
