"""Drake's SNOPT and IPOPT on a ``MathematicalProgram``: options, the time limit, the logs, and one status.

:func:`solve_with_drake` is the one place that knows these solvers' vocabularies:

* **options**: SNOPT's major-iteration limit, optimality and feasibility tolerances, superbasics
  limit and workspace (sized from the program and its free variables); IPOPT's ``max_iter``,
  ``tol`` and ``max_wall_time``; the log file each writes; the caller's own options by name
  after (and over) these;
* **the time limit**: IPOPT enforces ``max_wall_time`` itself.  SNOPT checks its own "Time
  limit" only between major iterations, and its first, cold-start QP can take minutes on a
  large problem, so the workbench enforces the limit at every function evaluation instead: the
  program's one :class:`EvaluationTap` raises inside the solver's callback and the iterate of
  the last completed major iteration (kept among the recent evaluation points) is returned;
* **the logs**: the iterations and the cost after each, with its time (:func:`parse_log`), and
  the solver's own words on how it ended (:func:`solver_message`);
* **the status**: Drake's ``SolutionResult`` by :meth:`SolveStatus.from_drake`, refined where
  the log says more (:func:`drake_status`):

  ========================================  ==========================  ==============================
  how the solve ended                       Drake's result              :class:`SolveStatus`
  ========================================  ==========================  ==============================
  SNOPT INFO 1-6 (EXIT 0, "finished          ``kSolutionFound``          ``converged``
  successfully", INFO 3 included)
  SNOPT INFO 34, time limit reached         ``kSolverSpecificError``    ``time_limit``
  SNOPT stopped by the workbench's limit    (no result)                 ``time_limit``
  IPOPT "Optimal Solution Found."           ``kSolutionFound``          ``converged``
  IPOPT "Solved To Acceptable Level."       ``kSolutionFound``          ``stalled``
  IPOPT "Maximum CPU/wallclock time         ``kSolverSpecificError``    ``time_limit``
  exceeded."
  anything else                             its name                    ``from_drake(name)``
  ========================================  ==========================  ==============================

  IPOPT's *acceptable level* is not convergence to ``tol``: after ``acceptable_iter`` (15)
  consecutive iterates within the looser ``acceptable_tol`` (1e-6 whatever ``tol`` is) IPOPT
  gives up on ``tol``; the point is usable but not certified, hence ``stalled``.  SNOPT's INFO
  3 ("requested accuracy could not be achieved") is declared only once SNOPT cannot make
  further progress at a point it calls optimal to the accuracy attainable, and SNOPT files it
  under "finished successfully"; it stays ``converged`` as Drake has it (ex31's 1e-10 solves
  rely on that).

The solver's own code (Drake's ``SolutionResult`` name, and SNOPT's EXIT/INFO lines or IPOPT's
EXIT line) goes in the report's ``message``.
"""

from __future__ import annotations

import collections
import os
import re
import tempfile
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import CommonSolverOption, IpoptSolver, MathematicalProgram, SnoptSolver, SolverOptions

from workbench.errors import SolverError
from workbench.optim.status import SolveStatus

__all__ = ["DRAKE_SOLVERS", "DrakeSolveReport", "EvaluationTap", "solve_with_drake"]

#: the Drake solvers :func:`solve_with_drake` drives.
DRAKE_SOLVERS = ("snopt", "ipopt")

#: how many recent evaluation points a time-limited SNOPT solve keeps, to return the last major iterate.
_RECENT_POINTS = 64

#: SNOPT's INFO code for its own "Time limit" (EXIT 30, resource limit error).
_SNOPT_TIME_LIMIT_INFO = 34


class _TimeLimitReached(Exception):
    """Raised inside a solver callback to stop a solve at the workbench's time limit."""


class EvaluationTap:
    """The program's one visualization callback, forwarding each evaluation point to the current solve.

    Drake cannot remove a callback once added, so a program gets one tap for its lifetime
    (:meth:`attach`) and each solve sets its listener for the duration of the solve
    (:meth:`listening`).  With no listener an evaluation costs one attribute test.
    """

    def __init__(self):
        self.listener: Callable[[np.ndarray], None] | None = None

    @classmethod
    def attach(cls, prog: MathematicalProgram) -> EvaluationTap:
        tap = cls()
        prog.AddVisualizationCallback(tap, prog.decision_variables())
        return tap

    def __call__(self, z):
        if self.listener is not None:
            self.listener(np.asarray(z))

    @contextmanager
    def listening(self, listener: Callable[[np.ndarray], None] | None):
        self.listener = listener
        try:
            yield
        finally:
            self.listener = None


@dataclass
class DrakeSolveReport:
    """What :func:`solve_with_drake` returns.

    Fields:
        z: (num_vars,) the decision vector the solve ended at.
        status: how it ended; message: the solver's own code and words.
        iterations: major iterations (None if the log did not report them).
        seconds: wall time of the solver call.
        cost_history, cost_history_seconds: the cost after each major iteration (first entry: the
            initial guess) and wall seconds since the solve started at each (see :func:`parse_log`).
    """

    z: np.ndarray
    status: SolveStatus
    message: str
    iterations: int | None
    seconds: float
    cost_history: list = field(default_factory=list)
    cost_history_seconds: list = field(default_factory=list)


def _engine(name: str):
    engine = SnoptSolver() if name == "snopt" else IpoptSolver()
    if not engine.available() or not engine.enabled():
        raise SolverError(f"solver {name} is not available in this Drake build")
    return engine


def _options(
    name: str,
    engine,
    prog: MathematicalProgram,
    log_path: str,
    max_iterations: int,
    tolerance: float,
    time_limit: float | None,
    free_variables: int,
    solver_options: dict | None,
) -> SolverOptions:
    options = SolverOptions()
    sid = engine.solver_id()
    if name == "snopt":
        options.SetOption(CommonSolverOption.kPrintFileName, log_path)
        options.SetOption(sid, "Major iterations limit", int(max_iterations))
        options.SetOption(sid, "Iterations limit", int(max(10000, 50 * max_iterations)))
        options.SetOption(sid, "Major optimality tolerance", float(tolerance))
        options.SetOption(sid, "Major feasibility tolerance", float(tolerance))
        # Free degrees of freedom all become superbasic; SNOPT's default limit (500) is too small for
        # long horizons, and so is its default workspace.
        options.SetOption(sid, "Superbasics limit", int(max(500, free_variables + 100)))
        options.SetOption(sid, "Total integer workspace", int(max(5_000_000, 200 * prog.num_vars())))
        options.SetOption(sid, "Total real workspace", int(max(5_000_000, 200 * prog.num_vars())))
    else:
        options.SetOption(sid, "print_level", 0)
        options.SetOption(sid, "output_file", log_path)
        options.SetOption(sid, "file_print_level", 5)
        options.SetOption(sid, "max_iter", int(max_iterations))
        options.SetOption(sid, "tol", float(tolerance))
        if time_limit is not None:
            options.SetOption(sid, "max_wall_time", float(time_limit))
    for key, value in (solver_options or {}).items():
        options.SetOption(sid, key, value)
    return options


def solve_with_drake(
    prog: MathematicalProgram,
    z0: np.ndarray,
    solver: str,
    *,
    tap: EvaluationTap,
    cost: Callable[[np.ndarray], float],
    initial_cost: float,
    max_iterations: int = 3000,
    tolerance: float = 1e-6,
    time_limit: float | None = None,
    solver_options: dict | None = None,
    free_variables: int = 0,
    progress: Callable[[int, float, float], None] | None = None,
    progress_seconds: float = 10.0,
    record_history: bool = True,
) -> DrakeSolveReport:
    """Solve ``prog`` from ``z0`` with ``solver`` (``"snopt"`` or ``"ipopt"``); see the module docstring.

    ``tap``: the program's :class:`EvaluationTap` (every function evaluation passes through it);
    ``cost(z)``: the program's cost, recorded at each evaluation for the history and ``progress``;
    ``initial_cost``: the cost at ``z0`` (the history's first entry).  ``free_variables``: the
    program's free degrees of freedom (sizes SNOPT's superbasics limit).  ``time_limit`` [s]:
    see the module docstring.  ``progress(evaluations, cost, elapsed_seconds)`` is called every
    ``progress_seconds`` of wall time at most (at the next function evaluation).
    A solver's failure is in the report's status; an exception of the solver other than the
    workbench's own time limit is raised.
    """
    name = str(solver).lower()
    if name not in DRAKE_SOLVERS:
        raise SolverError(f"unknown Drake solver {solver!r}; choose one of {list(DRAKE_SOLVERS)}")
    engine = _engine(name)
    records = []  # (cost, seconds) of every function evaluation, in order
    recent = collections.OrderedDict()  # evaluation count -> point, for the time-limited SNOPT solve
    enforce_limit = name == "snopt" and time_limit is not None
    clock = [time.perf_counter(), 0.0]  # [start of the solve, time of the last progress report]

    def listener(z):
        value = cost(z)
        elapsed = time.perf_counter() - clock[0]
        records.append((value, elapsed))
        if enforce_limit:
            recent[len(records)] = z.copy()
            while len(recent) > _RECENT_POINTS:
                recent.popitem(last=False)
            if elapsed > time_limit:
                raise _TimeLimitReached(f"{elapsed:.1f} s")
        if progress is not None and elapsed - clock[1] >= progress_seconds:
            clock[1] = elapsed
            progress(len(records), value, elapsed)

    listen = record_history or progress is not None or enforce_limit
    fd, log_path = tempfile.mkstemp(prefix=f"workbench_{name}_", suffix=".log")
    os.close(fd)
    try:
        options = _options(
            name, engine, prog, log_path, max_iterations, tolerance, time_limit, free_variables, solver_options
        )
        clock[0] = time.perf_counter()
        result = None
        with tap.listening(listener if listen else None):
            try:
                result = engine.Solve(prog, z0, options)
            except RuntimeError as error:
                if _TimeLimitReached.__name__ not in str(error):
                    raise
        seconds = time.perf_counter() - clock[0]
        with open(log_path, errors="replace") as handle:
            log = handle.read()
    finally:
        os.unlink(log_path)
    iterations, history, history_seconds = parse_log(name, log, records, initial_cost)
    if result is not None:
        z = np.asarray(result.GetSolution(prog.decision_variables()), float)
        status = drake_status(name, result, log)
        message = f"{result.get_solution_result().name}: {solver_message(name, result, log)}"
    else:
        # Stopped by the time limit: return the iterate of the last completed major iteration.
        majors = snopt_majors(log)
        last_major = majors[-1][1] if majors else 0
        z = recent.get(last_major, next(reversed(recent.values())) if recent else z0)
        status = SolveStatus.TIME_LIMIT
        message = (
            f"stopped by the {time_limit:g} s time limit after {iterations or 0} major iterations; "
            "the last major iterate is returned"
        )
    return DrakeSolveReport(
        z=z,
        status=status,
        message=message,
        iterations=iterations,
        seconds=seconds,
        cost_history=history,
        cost_history_seconds=history_seconds,
    )


_IPOPT_EXIT = re.compile(r"^EXIT: (.*)$", flags=re.M)
_IPOPT_TIME = re.compile(r"maximum\s+(cpu|wall\s*clock|wall)\s*time\s+exceeded", flags=re.I)


def drake_status(name: str, result, log: str) -> SolveStatus:
    """The :class:`SolveStatus` of a finished Drake solve: Drake's result, refined by the solver's own report."""
    status = SolveStatus.from_drake(result.get_solution_result().name)
    if name == "snopt":
        if int(result.get_solver_details().info) == _SNOPT_TIME_LIMIT_INFO:
            return SolveStatus.TIME_LIMIT
        return status
    found = _IPOPT_EXIT.findall(log)
    exit_line = found[-1] if found else ""
    if _IPOPT_TIME.search(exit_line):
        return SolveStatus.TIME_LIMIT
    if "acceptable level" in exit_line.lower():
        return SolveStatus.STALLED
    return status


_SNOPT_ROW = re.compile(r"^\s*(\d+)\s+(\d+)\s+(\d+)\s+(?:[0-9.E+-]+\s+)?(\d+)\s+[\(]?[0-9.E+-]+")


def snopt_majors(log: str) -> list:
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


def parse_log(name: str, log: str, records: list, initial_cost: float):
    """Iterations, and the cost after each major iteration with its time, from the solver's own log.

    ``records`` holds ``(cost, seconds)`` of every function evaluation, in order.  SNOPT's log gives
    each major iteration's evaluation count (``nCon``): its iterate is that evaluation.  IPOPT's log
    gives the objective per iteration directly; its times are the iterations spread evenly over the
    evaluation records' span, as IPOPT does not time them one by one.
    """
    if name == "snopt":
        majors = snopt_majors(log)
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


def solver_message(name: str, result, log: str) -> str:
    """The solver's own words on how it ended: SNOPT's last EXIT and INFO lines, IPOPT's EXIT line."""
    if name == "snopt":
        lines = [line.strip() for line in log.splitlines() if "SNOPTA INFO" in line or "SNOPTA EXIT" in line]
        info = result.get_solver_details().info
        return "; ".join(lines[-2:]) if lines else f"SNOPT info {info}"
    found = _IPOPT_EXIT.findall(log)
    return found[-1] if found else f"IPOPT status {result.get_solver_details().status}"
