"""One status for every solve (workbench/optim/status.py): SNOPT, IPOPT, Gauss-Newton and the paper's descent
all end with a SolveStatus, refined from the solver's own log where Drake's result says less."""

import json
from types import SimpleNamespace

import numpy as np
import pytest

from workbench.optim.descent import descend
from workbench.optim.drake_solvers import drake_status
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import TrackingSolution
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription
from workbench.systems.examples import DampedOscillator


def oscillator_problem(num_knots=41):
    reference = Reference.from_function(lambda tau: np.cos(1.5 * tau), 4.0, 81)
    return TrackingProblem(
        DampedOscillator(omega0=2.0, zeta=0.3), reference, x0=[1.0, 0.0], Q=10.0, R_u=0.1, R_v=1.0, num_knots=num_knots
    )


def drake_result(name: str, info: int = 0, status: int = 0):
    """A stand-in for Drake's MathematicalProgramResult: its result name and solver details."""
    return SimpleNamespace(
        get_solution_result=lambda: SimpleNamespace(name=name),
        get_solver_details=lambda: SimpleNamespace(info=info, status=status),
    )


@pytest.mark.parametrize(
    "name, info, expected",
    [
        ("kSolutionFound", 1, SolveStatus.CONVERGED),
        # INFO 3 ("requested accuracy could not be achieved") is SNOPT's EXIT 0, "finished successfully".
        ("kSolutionFound", 3, SolveStatus.CONVERGED),
        ("kIterationLimit", 32, SolveStatus.MAX_ITERATIONS),
        ("kSolverSpecificError", 34, SolveStatus.TIME_LIMIT),  # SNOPT's own "Time limit"
        ("kInfeasibleConstraints", 13, SolveStatus.INFEASIBLE),
        ("kSolverSpecificError", 41, SolveStatus.FAILED),
    ],
)
def test_snopt_status_from_drake_and_its_info(name, info, expected):
    assert drake_status("snopt", drake_result(name, info=info), "") is expected


@pytest.mark.parametrize(
    "name, exit_line, expected",
    [
        ("kSolutionFound", "Optimal Solution Found.", SolveStatus.CONVERGED),
        # Acceptable is not tol: 15 iterates within the looser acceptable_tol, then IPOPT stops.
        ("kSolutionFound", "Solved To Acceptable Level.", SolveStatus.STALLED),
        ("kSolverSpecificError", "Maximum wallclock time exceeded.", SolveStatus.TIME_LIMIT),
        ("kSolverSpecificError", "Maximum CPU time exceeded.", SolveStatus.TIME_LIMIT),
        ("kIterationLimit", "Maximum Number of Iterations Exceeded.", SolveStatus.MAX_ITERATIONS),
        ("kSolverSpecificError", "Restoration Failed!", SolveStatus.FAILED),
        ("kInfeasibleConstraints", "Converged to a point of local infeasibility.", SolveStatus.INFEASIBLE),
    ],
)
def test_ipopt_status_from_drake_and_its_exit_line(name, exit_line, expected):
    log = f"iter    objective\n   0  1.0e+00 ...\n\nEXIT: {exit_line}\n"
    assert drake_status("ipopt", drake_result(name), log) is expected


def test_ipopt_limits_are_read_from_its_log():
    """Real IPOPT solves: the wall-time limit is time_limit (Drake: kSolverSpecificError), an acceptable stop
    is stalled (Drake: kSolutionFound); both usable, neither a success; Drake's code heads the message."""
    transcription = Transcription(oscillator_problem(num_knots=201))
    timed = transcription.solve(solver="ipopt", time_limit=0.05, tolerance=1e-12)
    assert timed.status is SolveStatus.TIME_LIMIT and timed.status.usable and not timed.success
    assert timed.message == "kSolverSpecificError: Maximum wallclock time exceeded."
    small = Transcription(oscillator_problem())
    acceptable = small.solve(
        solver="ipopt", tolerance=1e-14, solver_options={"acceptable_iter": 1, "acceptable_tol": 1e-1}
    )
    assert acceptable.status is SolveStatus.STALLED and not acceptable.success
    assert acceptable.message == "kSolutionFound: Solved To Acceptable Level."
    optimal = small.solve(solver="ipopt")
    assert optimal.status is SolveStatus.CONVERGED and optimal.success
    assert optimal.message == "kSolutionFound: Optimal Solution Found."


@pytest.mark.parametrize("solver", ["snopt", "ipopt", "gauss_newton", "descent"])
def test_every_solver_returns_a_tracking_solution_with_a_solve_status(solver):
    problem = oscillator_problem(num_knots=21)
    if solver == "descent":
        solution = descend(problem, max_iterations=2000)
    else:
        solution = Transcription(problem).solve(solver=solver, max_iterations=200)
    assert isinstance(solution, TrackingSolution) and solution.solver == solver
    assert isinstance(solution.status, SolveStatus)
    assert solution.status is SolveStatus.CONVERGED, solution.message
    assert solution.success and solution.message
    # Written to JSON as its value, as the summaries were with Drake's names.
    summary = json.loads(json.dumps(solution.summary()))
    assert summary["status"] == "converged" and summary["success"] is True


def test_tracking_solution_reads_a_status_string_and_refuses_others():
    problem = oscillator_problem(num_knots=21)
    solution = Transcription(problem).solve(max_iterations=1)
    fields = {**solution.__dict__, "status": "time_limit"}
    again = TrackingSolution(**fields)
    assert again.status is SolveStatus.TIME_LIMIT and not again.success
    with pytest.raises(ValueError):
        TrackingSolution(**{**fields, "status": "kSolutionFound"})
