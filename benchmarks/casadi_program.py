"""The Drake transcription's program rebuilt in CasADi and solved by IPOPT with exact Hessians (issue 16, "Speed" b).

A benchmark peer, not part of the library (``workbench/`` never imports casadi; casadi comes from
the ``bench`` extra).  Three pieces:

* :func:`marionette_residual_symbolic`: a symbolic port of the marionette's implicit residual
  ``R(x, u, t, F) = M(q) a + C(q, nu) nu - tau_g(q) + dU_spring/dq(q, p) + mu nu`` (eq. 53, ``F = a``),
  written from the model's parameters and body plan exactly as the numba kernel
  (:func:`workbench.marionette.kernel.residual_kernel`) computes it, so that CasADi's algorithmic
  differentiation gives the exact ``R_x``, ``R_F = M`` and every second derivative the Lagrangian's
  Hessian needs.  ``tests/test_casadi_program.py`` checks value and Jacobians against the kernel.
* :func:`casadi_program`: the same NLP as :class:`~workbench.optim.transcription.Transcription`
  (same decision vector ``z`` in the order of ``transcription.layout``; the same constraints in the
  order of :meth:`~workbench.optim.gauss_newton.GaussNewtonSQP.constraints`: the scheme's defects
  ``(num_rows n,)``, the residuals ``(N nF,)``, the time recursion ``(N-1,)``, then the time warp's
  rate rows when they are not a box, then the input-rate rows (``transcription.linear_rows``); the same simple bounds ``transcription.bounds()``; the same
  cost (5)/(34)/(7) by the scheme's quadrature plus the affine output warp's regulariser (37)), for
  any collocation scheme through ``problem.scheme.defect_terms(problem.tau)``.
* :func:`solve_casadi_ipopt`: ``casadi.nlpsol("ipopt")`` with MUMPS and the exact Hessian of the
  Lagrangian, IPOPT's own ``max_wall_time``; the cost and constraint violation of every iterate
  with wall-clock stamps (for "seconds to within 1 % of the best cost").

Graph: one SX function per point (the residual, the output ``h``) mapped over the ``N`` points
inside an MX graph, so that CasADi differentiates one point's expressions once and evaluates them
``N`` times (an SX graph of the whole program would repeat them ``N`` times).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.sparse as sp

from workbench.errors import InputError
from workbench.marionette.body_plan import NUM_POINTS, RODS, STRINGS
from workbench.marionette.system import NUM_Q, Marionette
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription
from workbench.warps.affine import AffineWarp

__all__ = [
    "marionette_residual_symbolic",
    "marionette_output_symbolic",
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
        phi = sum(q[2 + s] for s in np.flatnonzero(T[r]))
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
    om = [sum(nu[2 + s] for s in np.flatnonzero(T[r])) for r in range(nr)]
    al = [sum(a[2 + s] for s in np.flatnonzero(T[r])) for r in range(nr)]
    masses = np.asarray(par.masses, float)
    g = (0.0, -float(par.gravity))
    w, rho = [], []
    for k in range(NUM_POINTS):
        ax, az, px, pz = a[0], a[1], q[0], q[1]
        for r in np.flatnonzero(A[k]):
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
        below = np.flatnonzero(A[:, r])
        sx = sum(w[k][0] for k in below)
        sz = sum(w[k][1] for k in below)
        rod_force.append(JE[r][0] * sx + JE[r][1] * sz)
    mu = float(par.mu)
    R = [sum(w[k][0] for k in range(NUM_POINTS)) + mu * nu[0], sum(w[k][1] for k in range(NUM_POINTS)) + mu * nu[1]]
    for s in range(nr):
        R.append(sum(rod_force[r] for r in np.flatnonzero(T[:, s])) + mu * nu[2 + s])
    return ca.Function("marionette_residual", [x, u, t, a], [ca.vertcat(*R)], ["x", "u", "t", "F"], ["R"])


def marionette_output_symbolic(system: Marionette) -> ca.Function:
    """``h(x (30,)) -> y (20,)``: the ten point positions ``(rho_1x, rho_1z, ..., rho_10z)`` [m] as an SX function."""
    x = ca.SX.sym("x", system.num_states)
    q = x[:NUM_Q]
    A, _, E, _ = _kinematics(system, q)
    y = []
    for k in range(NUM_POINTS):
        rods = np.flatnonzero(A[k])
        y.append(q[0] + sum(E[r][0] for r in rods))
        y.append(q[1] + sum(E[r][1] for r in rods))
    return ca.Function("marionette_output", [x], [ca.vertcat(*y)], ["x"], ["y"])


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
    function and ``output(x) -> y (p,)`` its output; both default to the marionette's
    (:func:`marionette_residual_symbolic`, :func:`marionette_output_symbolic`), and a system with a
    linear ``output_matrix`` needs no ``output``.  The output warp must be None or an
    :class:`~workbench.warps.affine.AffineWarp` (its regulariser (37) is written here symbolically).
    """
    started = time.perf_counter()
    pb = transcription.problem
    system = pb.system
    form = transcription.form
    if residual is None or (output is None and system.output_matrix is None):
        if not isinstance(system, Marionette):
            raise InputError(f"casadi_program: pass residual= and output= CasADi functions for {system.name}")
        residual = residual if residual is not None else marionette_residual_symbolic(system)
        output = output if output is not None else marionette_output_symbolic(system)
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
        Y = output.map(N)(X)
    p = system.num_outputs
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

    def __init__(self, program: CasadiProgram, started: float):
        ca.Callback.__init__(self)
        self.program = program
        self.started = started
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
        return [0]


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
    IPOPT's own work, mostly MUMPS on the KKT system).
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
) -> CasadiIpoptRun:
    """Solve ``transcription``'s program from ``z0`` (num_vars,) by CasADi + IPOPT (MUMPS, exact Hessian).

    ``time_limit`` [s] is IPOPT's ``max_wall_time`` (None for none), ``max_iterations`` its
    ``max_iter``, ``tolerance`` its ``tol``; ``program`` a prebuilt :func:`casadi_program` of this
    transcription (else built here, its time in ``build_seconds``); ``options`` further
    :func:`casadi.nlpsol` options (e.g. ``{"ipopt.print_level": 5}``), set over the defaults.
    """
    program = program if program is not None else casadi_program(transcription)
    z0 = np.asarray(z0, float).reshape(-1)
    if z0.size != program.num_vars:
        raise InputError(f"z0 has {z0.size} entries, the program {program.num_vars}")
    started = time.perf_counter()
    recorder = _IterationRecorder(program, started)
    settings = {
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
    )


def measure_puppet(
    scheme: str = "trapezoid",
    seconds: float = 6.0,
    knots: int = 201,
    graded: bool = False,
    start: int = 0,
    time_limit: float = 300.0,
    max_iterations: int = 3000,
) -> dict:
    """CasADi + IPOPT on the built-in dancer's puppet program from ``random_start(setup, start)``; a JSON-ready dict.

    ``scheme`` ``"trapezoid"`` or ``"hermite_simpson"``; ``graded`` uses the mesh
    ``graded_knots(seconds, [(0.3, 0.0025), (seconds, 0.06)])`` (2.5 ms steps over the first 0.3 s,
    then 60 ms) instead of ``knots`` uniform knots.  The guess's states are the scheme's own discrete
    rollout (``Transcription(..., rollout="discrete")``).
    """
    from workbench.mocap.builtin import builtin_dancer
    from workbench.optim.schemes import graded_knots, scheme_named
    from workbench.puppet.problem import build_puppet_problem, random_start

    mesh = graded_knots(seconds, [(0.3, 0.0025), (seconds, 0.06)]) if graded else None
    setup = build_puppet_problem(builtin_dancer(), seconds, knots, scheme=scheme_named(scheme), mesh=mesh)
    transcription = Transcription(setup.problem, rollout="discrete")
    z0 = transcription.initial_vector(random_start(setup, start))
    run = solve_casadi_ipopt(transcription, z0, time_limit=time_limit, max_iterations=max_iterations)
    return {
        "scheme": scheme,
        "knots": int(setup.problem.num_knots),
        "points": int(setup.problem.num_points),
        "variables": run.z.size,
        "initial_cost": transcription.cost(z0),
        "cost": run.cost,
        "status": str(run.status),
        "ipopt_status": run.ipopt_status,
        "iterations": run.iterations,
        "seconds": run.seconds,
        "build_seconds": run.build_seconds,
        "evaluation_seconds": run.evaluation_seconds,
        "seconds_to_first_iterate": run.seconds_history[0] if run.seconds_history else None,
        "violation": run.violation,
        "drake_violation": transcription.constraint_violation(run.z),
        "seconds_to_within_1pct_of_own_final": run.seconds_to_within(run.cost),
    }


if __name__ == "__main__":
    import argparse
    import json

    parser = argparse.ArgumentParser(description="CasADi + IPOPT (exact Hessians) on the puppet program")
    parser.add_argument("--scheme", default="trapezoid", choices=["trapezoid", "hermite_simpson"])
    parser.add_argument("--seconds", type=float, default=6.0)
    parser.add_argument("--knots", type=int, default=201)
    parser.add_argument("--graded", action="store_true")
    parser.add_argument("--start", type=int, default=0)
    parser.add_argument("--time-limit", type=float, default=300.0)
    parser.add_argument("--max-iterations", type=int, default=3000)
    arguments = parser.parse_args()
    result = measure_puppet(
        arguments.scheme,
        arguments.seconds,
        arguments.knots,
        arguments.graded,
        arguments.start,
        arguments.time_limit,
        arguments.max_iterations,
    )
    print(json.dumps(result, indent=2))
