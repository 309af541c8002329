"""What a solve returns: trajectories on the knots, the cost split into its terms, and how the solver did."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from workbench.optim.status import SolveStatus

__all__ = ["TrackingSolution", "InitialGuess"]


@dataclass
class InitialGuess:
    """An initial guess; every field optional (None: the transcription's default).

    Fields: ``x`` (N, n) states, ``u`` (N, m) inputs, ``v`` (N,) warp rates or
    ``theta`` (nθ,) warp parameters (``xi`` for parametric warps), ``c`` (nc,)
    output-warp parameters.  Missing states are filled by simulating the system
    from ``x0`` under the guessed ``u`` and ``v``.
    """

    x: np.ndarray | None = None
    u: np.ndarray | None = None
    v: np.ndarray | None = None
    theta: np.ndarray | None = None
    c: np.ndarray | None = None


@dataclass
class TrackingSolution:
    """A solved (or failed) warped tracking problem.

    Fields:
        tau: (N,) knots of reference time [s].
        x: (N, n) states; u: (N, m) inputs; v: (N,) ``w'``; w: (N,) ``t = w(tau)`` [s].
        theta: time-warp parameters; c: output-warp parameters (None without one).
        y: (N, p) outputs; target: (N, p) the (warped) reference ``s(r_bar)`` on the knots.
        cost: total cost; cost_terms: ``{"tracking", "effort", "time_warp", "output_warp"}``.
        initial_cost: the cost of the initial guess.
        solver: ``"snopt"``, ``"ipopt"``, ``"gauss_newton"`` or ``"descent"``.
        status: how the solve ended, one :class:`~workbench.optim.status.SolveStatus` for every
            solver (a string is converted; its ``usable`` says whether the point is worth reporting).
        message: the solver's own code and words (for SNOPT and IPOPT, Drake's ``SolutionResult``
            name first).
        success (property): ``status.converged``, the solver certified a first-order point.
        iterations: major iterations (None if the solver did not report them).
        solve_seconds: wall time of the solver call.
        cost_history: the cost after each major iteration where the solver reports
            iterations (SNOPT, IPOPT; every step of Gauss-Newton and the descent); the first
            entry is the initial guess.
        cost_history_seconds: wall seconds since the solve started at each entry (SNOPT: measured;
            IPOPT: the iterations spread evenly over the solve, which it does not time one by one).
        violation_history: the largest constraint violation at each entry of ``cost_history``, where
            the solver reports it (``gauss_newton``); empty otherwise.
        max_constraint_violation: the largest violation of any constraint at the solution.
        fonc_residual: the costate-gradient norm at the solution over that at the
            initial guess (the paper's optimality conditions), if computed.
    """

    tau: np.ndarray
    x: np.ndarray
    u: np.ndarray
    v: np.ndarray
    w: np.ndarray
    theta: np.ndarray
    c: np.ndarray | None
    y: np.ndarray
    target: np.ndarray
    cost: float
    cost_terms: dict
    initial_cost: float
    solver: str
    status: SolveStatus
    message: str
    iterations: int | None
    solve_seconds: float
    cost_history: list = field(default_factory=list)
    cost_history_seconds: list = field(default_factory=list)
    max_constraint_violation: float = float("nan")
    fonc_residual: float | None = None
    F: np.ndarray | None = None
    violation_history: list = field(default_factory=list)

    def __post_init__(self):
        self.status = SolveStatus(self.status)

    @property
    def success(self) -> bool:
        """Whether the solver certified a first-order point of its program (``status.converged``)."""
        return self.status.converged

    def summary(self) -> dict:
        """The scalar facts, JSON-ready."""
        return {
            "solver": self.solver,
            "success": bool(self.success),
            "status": str(self.status),
            "message": self.message,
            "cost": float(self.cost),
            "cost_terms": {k: float(v) for k, v in self.cost_terms.items()},
            "initial_cost": float(self.initial_cost),
            "iterations": self.iterations,
            "solve_seconds": float(self.solve_seconds),
            "max_constraint_violation": float(self.max_constraint_violation),
            "fonc_residual": None if self.fonc_residual is None else float(self.fonc_residual),
        }
