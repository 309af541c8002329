"""The transcription's program in CasADi, solved by IPOPT with exact Hessians (issue 16's solver choice).

* :func:`casadi_program`: the same NLP as :class:`~workbench.optim.transcription.Transcription`
  (same decision vector ``z`` in the order of ``transcription.layout``; the same constraints in the
  order of :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.constraints`: the scheme's defects
  ``(num_rows n,)``, the residuals ``(N nF,)``, the time recursion ``(N-1,)``, then the time warp's
  rate rows when they are not a box, then the input-rate rows (``transcription.linear_rows``); the same
  simple bounds ``transcription.bounds()``; the same cost (5)/(34)/(7) by the scheme's quadrature plus the
  affine output warp's regulariser (37)), for any collocation scheme through
  ``problem.scheme.defect_terms(problem.tau)``.  The system's residual and output come as CasADi functions
  from the system itself (``system.casadi_residual()``, ``system.casadi_output()``; the marionette's are
  :mod:`workbench.marionette.symbolic`) or as arguments; the solver never asks the system's type.
* :func:`solve_casadi_ipopt`: ``casadi.nlpsol("ipopt")`` with MUMPS and the exact Hessian of the
  Lagrangian, a time limit over the whole call (set-up included); the cost and constraint violation of every iterate
  with wall-clock stamps (for "seconds to within 1 % of the best cost").
  :meth:`Transcription.solve(solver="casadi_ipopt") <workbench.optim.transcription.Transcription.solve>`
  calls it.

Graph: one SX function per point (the residual, the output ``h``) mapped over the ``N`` points
inside an MX graph, so that CasADi differentiates one point's expressions once and evaluates them
``N`` times (an SX graph of the whole program would repeat them ``N`` times).

Why IPOPT through CasADi and not Drake's ``IpoptSolver``: Drake passes IPOPT no Hessian (quasi-Newton,
measured slow on the puppet: 1.5-3 s per iteration and no progress); CasADi differentiates the
program twice and ships IPOPT with MUMPS in its PyPI wheel.  ``import workbench.optim`` does not
import casadi: this module is loaded when a CasADi solve is asked for.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import scipy.sparse as sp

from workbench.errors import InputError
from workbench.optim.status import SolveStatus
from workbench.warps.affine import AffineWarp

if TYPE_CHECKING:
    from workbench.optim.transcription import Transcription

__all__ = [
    "CasadiProgram",
    "casadi_program",
    "CasadiIpoptRun",
    "solve_casadi_ipopt",
    "IPOPT_STATUS",
]

#: IPOPT's return status (CasADi's ``stats()["return_status"]``) as the workbench's one status.
#: "Solved_To_Acceptable_Level" is not convergence to ``tol`` (as in :mod:`workbench.optim.drake_solvers`).
IPOPT_STATUS = {
    "Solve_Succeeded": SolveStatus.CONVERGED,
    "Solved_To_Acceptable_Level": SolveStatus.STALLED,
    "Maximum_Iterations_Exceeded": SolveStatus.MAX_ITERATIONS,
    "Maximum_WallTime_Exceeded": SolveStatus.TIME_LIMIT,
    "Maximum_CpuTime_Exceeded": SolveStatus.TIME_LIMIT,
    "Infeasible_Problem_Detected": SolveStatus.INFEASIBLE,
    "Diverging_Iterates": SolveStatus.UNBOUNDED,
    "Invalid_Option": SolveStatus.INVALID_INPUT,
    "Invalid_Problem_Definition": SolveStatus.INVALID_INPUT,
}


def _sparse(matrix) -> ca.DM:
    """A numpy or scipy.sparse matrix as a sparse CasADi constant (its structural nonzeros only)."""
    coo = sp.coo_matrix(matrix if sp.issparse(matrix) else np.asarray(matrix, float))
    rows, cols = coo.shape
    return ca.DM.triplet(coo.row.tolist(), coo.col.tolist(), coo.data.tolist(), rows, cols)


def _affine_regularizer(warp: AffineWarp, c):
    """(37) symbolically: ``alpha tr(M^T M)^d / det(M)^2 + (beta / d) |M - I|_F^2 + gamma |z|^2``, ``c = (M row-major, z)``."""
    d = warp.dimension
    M = ca.reshape(c[: d * d], d, d).T  # CasADi reshapes column-major; c holds M row-major
    z = c[d * d :]
    value = 0
    if warp.alpha > 0:
        value = warp.alpha * ca.sumsqr(M) ** d / ca.det(M) ** 2
    return value + warp.beta / d * ca.sumsqr(M - ca.DM.eye(d)) + warp.gamma * ca.sumsqr(z)


@dataclass
class CasadiProgram:
    """The transcription's NLP in CasADi: ``min f(z)`` s.t. ``lbg <= g(z) <= ubg``, ``lbx <= z <= ubx``.

    Fields: ``nlp`` the ``{"x", "f", "g"}`` MX expressions for :func:`casadi.nlpsol`; ``lbx``, ``ubx``
    (num_vars,) the simple bounds; ``lbg``, ``ubg`` (num_constraints,) the constraint bounds (zero for the
    equality rows); ``num_equalities`` the rows compared with
    :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.constraints` (defects, residuals, time
    recursion, in its order), the rest being the time warp's rate rows when they are not a box and the
    input-rate rows; ``cost`` and ``constraints`` CasADi functions of ``z`` (``constraints`` returns all ``g``);
    ``build_seconds`` [s] to build the graph.
    """

    nlp: dict
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    num_equalities: int
    cost: ca.Function
    constraints: ca.Function
    build_seconds: float

    @property
    def num_vars(self) -> int:
        return int(self.lbx.size)

    @property
    def num_constraints(self) -> int:
        return int(self.lbg.size)

    def evaluate(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """``(f(z), g(z) (num_constraints,))`` at a decision vector ``z`` (num_vars,) of the transcription."""
        z = np.asarray(z, float).reshape(-1)
        return float(self.cost(z)), np.asarray(self.constraints(z)).reshape(-1)

    def violation(self, z: np.ndarray) -> float:
        """The largest violation of any constraint or simple bound at ``z``, in the constraints' own units."""
        z = np.asarray(z, float).reshape(-1)
        g = self.evaluate(z)[1]
        worst_g = np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0)
        worst_x = np.max(np.maximum(self.lbx - z, z - self.ubx), initial=0.0)
        return float(max(worst_g, worst_x, 0.0))


def casadi_program(
    transcription: Transcription, residual: ca.Function | None = None, output: ca.Function | None = None
) -> CasadiProgram:
    """The NLP of ``transcription`` (see the module docstring) with CasADi expressions throughout.

    ``residual(x_sub, u, t, F) -> R (nF,)`` is the system's transcription-form residual as a CasADi
    function and ``output(x) -> y (p,)`` its output; both default to the system's own
    ``casadi_residual()`` and ``casadi_output()`` (the marionette's: :mod:`workbench.marionette.symbolic`),
    and a system with a linear ``output_matrix`` needs no ``output``.  The output warp must be None or an
    :class:`~workbench.warps.affine.AffineWarp` (its regulariser (37) is written here symbolically).
    """
    started = time.perf_counter()
    pb = transcription.problem
    system = pb.system
    form = transcription.form
    if residual is None or (output is None and system.output_matrix is None):
        if not (hasattr(system, "casadi_residual") and hasattr(system, "casadi_output")):
            raise InputError(
                f"casadi_program: {system.name} has no casadi_residual() and casadi_output(); pass residual= and "
                "output= CasADi functions"
            )
        residual = residual if residual is not None else system.casadi_residual()
        output = output if output is not None else system.casadi_output()
    warp = pb.output_warp
    if warp is not None and not isinstance(warp, AffineWarp):
        raise InputError(f"casadi_program: the output warp must be an AffineWarp or None, got {type(warp).__name__}")
    L = transcription.layout
    N, n, m, nF = pb.num_points, system.num_states, system.num_inputs, form.num_auxiliary
    num_vars = transcription.prog.num_vars()
    z = ca.MX.sym("z", num_vars)

    def block(index: np.ndarray, rows: int, cols: int):
        """``z[index]`` for an (cols, rows) index array as a (rows, cols) matrix: column k is point k."""
        return ca.reshape(z[np.asarray(index).ravel().tolist()], rows, cols)

    X = block(L.x, n, N)
    U = block(L.u, m, N) if m else ca.MX(0, N)
    F = block(L.F, nF, N)
    t = z[L.t.tolist()]
    theta = z[L.theta.tolist()]
    c = None if L.c is None else z[L.c.tolist()]
    v = ca.mtimes(_sparse(transcription.B), theta)  # (N, 1)

    # defects d_r = sum_p alpha_rp x_p + sum_p beta_rp v_p g_p, as (n, num_rows): column r is row r's n defects
    terms = pb.scheme.defect_terms(transcription.tau)
    S_x, S_g = terms.matrices(N)
    G = ca.mtimes(_sparse(form.A_x), X) + ca.mtimes(_sparse(form.A_F), F)
    if m:
        G = G + ca.mtimes(_sparse(form.A_u), U)
    VG = G * ca.repmat(v.T, n, 1)
    defects = ca.mtimes(X, _sparse(S_x.T)) + ca.mtimes(VG, _sparse(S_g.T))
    # residuals R(x_k, u_k, t_k, F_k) = 0, one mapped call over the N points: (nF, N)
    idx = np.asarray(form.state_indices)
    X_sub = X[idx.tolist(), :] if idx.size != n or np.any(idx != np.arange(n)) else X
    U_in = U if m else ca.MX.zeros(max(residual.size1_in(1), 0), N)
    residuals = residual.map(N)(X_sub, U_in, t.T, F)
    times = t[1:] - t[:-1] - ca.mtimes(_sparse(transcription.D), theta)
    equalities = [ca.vec(defects), ca.vec(residuals), times]
    num_equalities = terms.num_rows * n + N * nF + (N - 1)
    rates = transcription.warp_bounds
    lbg = [np.zeros(num_equalities)]
    ubg = [np.zeros(num_equalities)]
    if not rates.box:
        equalities.append(ca.mtimes(_sparse(rates.A), theta))
        lbg.append(np.asarray(rates.lower, float))
        ubg.append(np.asarray(rates.upper, float))
    linear = transcription.linear_rows  # the input-rate rows over z (workbench.optim.linear_rows)
    if linear.num_rows:
        equalities.append(ca.mtimes(_sparse(linear.A), z))
        lbg.append(np.asarray(linear.lower, float))
        ubg.append(np.asarray(linear.upper, float))
    g = ca.vertcat(*equalities)

    # cost (5)/(34)/(7) by the scheme's quadrature, plus (37)
    weights = np.asarray(transcription.weights, float)
    if system.output_matrix is not None:
        Y = ca.mtimes(_sparse(system.output_matrix), X)
    else:
        assert output is not None  # given, or the system's (checked above)
        Y = output.map(N)(X)
    p = system.num_outputs
    target: ca.DM | ca.MX
    if c is None or warp is None:
        target = ca.DM(np.asarray(transcription.b_out, float).T)
    else:
        A_out = np.asarray(transcription.A_out, float).reshape(N * p, -1)
        target = ca.reshape(ca.mtimes(_sparse(A_out), c) + np.asarray(transcription.b_out, float).ravel(), p, N)
    E = Y - target
    per_point = ca.sum1(E * ca.mtimes(_sparse(pb.Q), E))  # (1, N)
    cost = pb.tracking_scale * ca.mtimes(per_point, weights)
    if m and np.any(pb.R_u != 0):
        uRu = ca.sum1(U * ca.mtimes(_sparse(pb.R_u), U)).T  # (N, 1)
        if pb.effort == "system_time_average":
            cost = cost + ca.dot(weights / pb.duration, uRu)
        else:
            cost = cost + ca.dot(weights * v, uRu)
    if pb.effort != "system_time_average" and pb.R_v > 0:
        cost = cost + pb.R_v * ca.dot(weights, (v - 1) ** 2)
    if c is not None and warp is not None:
        cost = cost + _affine_regularizer(warp, c)

    lbx, ubx = transcription.bounds()
    return CasadiProgram(
        nlp={"x": z, "f": cost, "g": g},
        lbx=np.asarray(lbx, float),
        ubx=np.asarray(ubx, float),
        lbg=np.concatenate(lbg),
        ubg=np.concatenate(ubg),
        num_equalities=num_equalities,
        cost=ca.Function("cost", [z], [cost]),
        constraints=ca.Function("constraints", [z], [g]),
        build_seconds=time.perf_counter() - started,
    )


class _IterationRecorder(ca.Callback):
    """IPOPT's iteration callback: records each iterate's cost, constraint violation and wall-clock stamp."""

    def __init__(
        self, program: CasadiProgram, started: float, progress=None, progress_seconds: float = 10.0, deadline=None
    ):
        ca.Callback.__init__(self)
        self.program = program
        self.started = started
        #: perf_counter() past which the callback asks IPOPT to stop (its max_wall_time starts after the set-up)
        self.deadline = deadline
        self.stopped_at_deadline = False
        #: the iterate of lowest cost among those within NEARLY_FEASIBLE of the constraints (None if none was)
        self.best_z: np.ndarray | None = None
        self.best_index: int | None = None
        self.progress = progress
        self.progress_seconds = float(progress_seconds)
        self._last_report = 0.0
        self.cost: list[float] = []
        self.violation: list[float] = []
        self.seconds: list[float] = []
        #: what interrupted the solve from inside this callback (a signal's KeyboardInterrupt arrives here,
        #: where CasADi would turn it into IPOPT's "NonIpopt_Exception_Thrown" and return)
        self.interrupted: BaseException | None = None
        self.construct("iteration_recorder", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name in ("f",):
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.program.num_vars)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.program.num_constraints)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        try:
            return self._record(arg)
        except KeyboardInterrupt as error:  # the study's Interrupted too: kept, so that solve_casadi_ipopt re-raises it
            self.interrupted = error
            raise

    def _record(self, arg):
        stamp = time.perf_counter() - self.started
        values = dict(zip((ca.nlpsol_out(i) for i in range(ca.nlpsol_n_out())), arg))
        g = np.asarray(values["g"]).reshape(-1)
        z = np.asarray(values["x"]).reshape(-1)
        program = self.program
        worst_g = np.max(np.maximum(program.lbg - g, g - program.ubg), initial=0.0)
        worst_x = np.max(np.maximum(program.lbx - z, z - program.ubx), initial=0.0)
        self.cost.append(float(values["f"]))
        self.violation.append(float(max(worst_g, worst_x, 0.0)))
        self.seconds.append(stamp)
        if self.violation[-1] <= NEARLY_FEASIBLE and (
            self.best_index is None or self.cost[-1] < self.cost[self.best_index]
        ):
            self.best_index, self.best_z = len(self.cost) - 1, z.copy()
        if self.progress is not None and stamp - self._last_report >= self.progress_seconds:
            self._last_report = stamp
            self.progress(len(self.cost) - 1, self.cost[-1], stamp)
        if self.deadline is not None and time.perf_counter() >= self.deadline:
            self.stopped_at_deadline = True
            return [1]  # nonzero: IPOPT stops (User_Requested_Stop)
        return [0]


#: an iterate this close to the constraints (their own units) is kept as a candidate answer
#: (``CasadiIpoptRun.best_z``): an interior-point path from a warm start is not monotone, and a time limit can
#: stop it at a worse, farther iterate than one it passed (measured on the puppet: 15.9 after 47 iterations,
#: where an earlier run of the same start had 3.3).
NEARLY_FEASIBLE = 1e-3


@dataclass
class CasadiIpoptRun:
    """One CasADi + IPOPT solve.

    Fields: ``cost`` the final cost (the program's, at ``z``); ``status`` the workbench's
    :class:`~workbench.optim.status.SolveStatus` and ``ipopt_status`` IPOPT's own return status
    (e.g. ``"Solve_Succeeded"``, ``"Maximum_WallTime_Exceeded"``); ``seconds`` [s] wall time of the
    solve (``nlpsol`` call, Hessian set-up included) and ``build_seconds`` [s] of building the graph;
    ``iterations`` IPOPT's iteration count; ``cost_history``, ``violation_history`` and
    ``seconds_history`` per iterate (IPOPT's iteration callback; iterate 0 is the start); ``z``
    (num_vars,) the final decision vector; ``violation`` its largest constraint or bound violation;
    ``ipopt_seconds`` the solver's wall time as CasADi reports it (``t_wall_total``); ``evaluation_seconds``
    [s] of it spent evaluating the cost, constraints and their first and second derivatives (the rest is
    IPOPT's own work, mostly MUMPS on the KKT system); ``best_z`` the iterate of lowest cost within
    :data:`NEARLY_FEASIBLE` of the constraints (None if none was), ``best_index`` its place in the histories.
    """

    cost: float
    status: SolveStatus
    ipopt_status: str
    seconds: float
    build_seconds: float
    iterations: int
    z: np.ndarray
    violation: float
    ipopt_seconds: float
    evaluation_seconds: float
    cost_history: list[float] = field(default_factory=list)
    violation_history: list[float] = field(default_factory=list)
    seconds_history: list[float] = field(default_factory=list)
    best_z: np.ndarray | None = None
    best_index: int | None = None

    def seconds_to_within(self, best_cost: float, fraction: float = 0.01, feasibility: float = 1e-6) -> float | None:
        """[s] to the first iterate with cost ``<= best_cost (1 + fraction)`` and violation ``<= feasibility``; None if never."""
        threshold = best_cost + fraction * abs(best_cost)
        for cost, violation, stamp in zip(self.cost_history, self.violation_history, self.seconds_history):
            if cost <= threshold and violation <= feasibility:
                return stamp
        return None


def solve_casadi_ipopt(
    transcription: Transcription,
    z0: np.ndarray,
    time_limit: float | None = 300.0,
    max_iterations: int = 3000,
    tolerance: float = 1e-6,
    program: CasadiProgram | None = None,
    options: dict | None = None,
    progress=None,
    progress_seconds: float = 10.0,
) -> CasadiIpoptRun:
    """Solve ``transcription``'s program from ``z0`` (num_vars,) by CasADi + IPOPT (MUMPS, exact Hessian).

    ``time_limit`` [s] bounds the whole call, set-up included (the iteration callback stops IPOPT at it;
    building the exact Hessian's graph takes ~5 s on the puppet, before IPOPT's own ``max_wall_time``
    clock starts), None for none; ``max_iterations`` is IPOPT's
    ``max_iter``, ``tolerance`` its ``tol``; ``program`` a prebuilt :func:`casadi_program` of this
    transcription (else built here, its time in ``build_seconds``); ``options`` further
    :func:`casadi.nlpsol` options (e.g. ``{"ipopt.print_level": 5}``), set over the defaults;
    ``progress(iteration, cost, elapsed_seconds)`` is called from IPOPT's iteration callback every
    ``progress_seconds`` at most.
    """
    program = program if program is not None else casadi_program(transcription)
    z0 = np.asarray(z0, float).reshape(-1)
    if z0.size != program.num_vars:
        raise InputError(f"z0 has {z0.size} entries, the program {program.num_vars}")
    started = time.perf_counter()
    deadline = None if time_limit is None else started + float(time_limit)
    recorder = _IterationRecorder(program, started, progress, progress_seconds, deadline)
    settings: dict[str, Any] = {
        "ipopt.linear_solver": "mumps",
        "ipopt.hessian_approximation": "exact",
        "ipopt.max_iter": int(max_iterations),
        "ipopt.tol": float(tolerance),
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",  # no banner
        "print_time": False,
        "iteration_callback": recorder,
    }
    if time_limit is not None:
        settings["ipopt.max_wall_time"] = float(time_limit)
    settings.update(options or {})
    solver = ca.nlpsol("ipopt_casadi", "ipopt", program.nlp, settings)
    try:
        result = solver(x0=z0, lbx=program.lbx, ubx=program.ubx, lbg=program.lbg, ubg=program.ubg)
    except RuntimeError:
        if recorder.interrupted is not None:
            raise recorder.interrupted from None
        raise
    if recorder.interrupted is not None:  # a signal during the solve: end the benchmark, not just this solve
        raise recorder.interrupted
    seconds = time.perf_counter() - started
    stats = solver.stats()
    ipopt_status = str(stats.get("return_status", "unknown"))
    if recorder.stopped_at_deadline and ipopt_status == "User_Requested_Stop":
        ipopt_status = "Maximum_WallTime_Exceeded"  # stopped by this call's time limit, set-up included
    z = np.asarray(result["x"]).reshape(-1)
    return CasadiIpoptRun(
        cost=float(result["f"]),
        status=IPOPT_STATUS.get(ipopt_status, SolveStatus.FAILED),
        ipopt_status=ipopt_status,
        seconds=seconds,
        build_seconds=program.build_seconds,
        iterations=int(stats.get("iter_count", len(recorder.cost) - 1)),
        z=z,
        violation=program.violation(z),
        ipopt_seconds=float(stats.get("t_wall_total", seconds)),
        evaluation_seconds=float(sum(value for key, value in stats.items() if key.startswith("t_wall_nlp_"))),
        cost_history=list(recorder.cost),
        violation_history=list(recorder.violation),
        seconds_history=list(recorder.seconds),
        best_z=recorder.best_z,
        best_index=recorder.best_index,
    )
