"""How a solve ended: one status enum for every solver (SNOPT, IPOPT, Gauss-Newton, the paper's descent).

After toppra's return codes: each member's value says in words what happened, and two
properties answer what callers ask of it, so that no caller needs a solver's own vocabulary:

* :attr:`SolveStatus.converged`: the solver certified a first-order point of its program to
  its tolerance;
* :attr:`SolveStatus.usable`: the solver ended at an iterate it stands by (converged, or
  stopped by a limit or a stall while descending), so its cost is an upper bound worth
  reporting with the status.  Whether that iterate also satisfies the constraints is the
  solution's ``max_constraint_violation``, which a caller checks beside it.

The solver's own code (Drake's ``SolutionResult``, SNOPT's info, IPOPT's status) stays in the
solution's ``message``.

>>> SolveStatus.from_drake("kSolutionFound").converged
True
>>> SolveStatus.from_drake("kIterationLimit"), SolveStatus.MAX_ITERATIONS.usable
(<SolveStatus.MAX_ITERATIONS: 'max_iterations'>, True)
>>> SolveStatus.FAILED.usable, SolveStatus("time_limit") is SolveStatus.TIME_LIMIT
(False, True)
"""

from __future__ import annotations

from enum import Enum

__all__ = ["SolveStatus"]


class SolveStatus(str, Enum):
    """How a solve ended (a ``str``: it compares equal to its value and is written to JSON as it)."""

    #: a first-order (KKT) point of the program to the solver's tolerance
    CONVERGED = "converged"
    #: stopped at the iteration limit while still descending
    MAX_ITERATIONS = "max_iterations"
    #: stopped at the wall-time limit while still descending
    TIME_LIMIT = "time_limit"
    #: no further decrease was found (the cost change fell below its tolerance)
    STALLED = "stalled"
    #: the line search found no acceptable step from the current iterate
    LINE_SEARCH_FAILED = "line_search_failed"
    #: the solver judged the constraints infeasible
    INFEASIBLE = "infeasible"
    #: the cost is unbounded below on the constraints
    UNBOUNDED = "unbounded"
    #: the program or an option was refused by the solver
    INVALID_INPUT = "invalid_input"
    #: any other failure (numerical difficulties, a singular system, an exception in a callback)
    FAILED = "failed"

    def __str__(self) -> str:
        return self.value

    @property
    def converged(self) -> bool:
        return self is SolveStatus.CONVERGED

    @property
    def usable(self) -> bool:
        return self in _USABLE

    @classmethod
    def from_drake(cls, result_name: str) -> SolveStatus:
        """The status of a Drake ``SolutionResult`` by its name (``"kSolutionFound"``, ...)."""
        return _DRAKE.get(str(result_name), cls.FAILED)


_USABLE = frozenset(
    {
        SolveStatus.CONVERGED,
        SolveStatus.MAX_ITERATIONS,
        SolveStatus.TIME_LIMIT,
        SolveStatus.STALLED,
        SolveStatus.LINE_SEARCH_FAILED,
    }
)

_DRAKE = {
    "kSolutionFound": SolveStatus.CONVERGED,
    "kIterationLimit": SolveStatus.MAX_ITERATIONS,
    "kInfeasibleConstraints": SolveStatus.INFEASIBLE,
    "kInfeasibleOrUnbounded": SolveStatus.INFEASIBLE,
    "kDualInfeasible": SolveStatus.UNBOUNDED,
    "kUnbounded": SolveStatus.UNBOUNDED,
    "kInvalidInput": SolveStatus.INVALID_INPUT,
    "kSolverSpecificError": SolveStatus.FAILED,
    "kSolutionResultNotSet": SolveStatus.FAILED,
}
