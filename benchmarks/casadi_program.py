"""CasADi + IPOPT with exact Hessians on the puppet program, measured alone (issue 16, "Speed" b).

The program and the solve are the library's (:mod:`workbench.optim.casadi_ipopt`, the marionette's
symbolic residual :mod:`workbench.marionette.symbolic`); this is the one-off measurement of a scheme and
mesh: ``python -m benchmarks.casadi_program --scheme hermite_simpson --graded --time-limit 600``; and
``python -m benchmarks.casadi_program --study-program --time-limit 600 --level 1.4375`` the study's own program
from start 0's guess, the bench's head to head given IPOPT more time.
"""

from __future__ import annotations

from workbench.optim.casadi_ipopt import solve_casadi_ipopt
from workbench.optim.transcription import Transcription

__all__ = ["measure_puppet", "measure_study_program"]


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


def measure_study_program(time_limit: float = 600.0, level: float | None = None) -> dict:
    """CasADi + IPOPT on the puppet study's default program from start 0's guess, as ``make bench-puppet``'s head
    to head solves it (:func:`benchmarks.puppet._casadi_ipopt`), but with its own ``time_limit``: the bench gives
    every solver the same budget, and in its 120 s IPOPT had no iterate on the dynamics below its start's cost.

    Reports the final and the lowest feasible cost (violation <= :data:`benchmarks.puppet.FEASIBLE`), with its
    time, and, for a ``level`` (e.g. the study's optimum times 1.01), the first time a feasible iterate reaches it
    (None if never): the numerator of a speedup whose denominator is another run's time to the same level.
    """
    from benchmarks import puppet as bench
    from studies import puppet as study

    setup, guess, transcription = bench.start_zero_program(study.PuppetConfig())
    run = bench._casadi_ipopt(transcription, guess, time_limit)
    costs, seconds, violations = list(run.cost_history), list(run.seconds_history), list(run.violation_history)
    lowest = bench.lowest_feasible(costs, violations)
    return {
        "points": int(setup.problem.num_points),
        "variables": run.z.size,
        "time_limit": time_limit,
        "cost": run.cost,
        "status": str(run.status),
        "ipopt_status": run.ipopt_status,
        "iterations": run.iterations,
        "seconds": run.seconds,
        "violation": run.violation,
        "lowest_feasible_cost": lowest,
        "seconds_to_lowest_feasible_cost": (
            None if lowest is None else bench.first_time_at_or_below(costs, seconds, lowest, violations)
        ),
        "level": level,
        "seconds_to_level": (
            None if level is None else bench.first_time_at_or_below(costs, seconds, level, violations)
        ),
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
    parser.add_argument(
        "--study-program",
        action="store_true",
        help="the study's default program from start 0's guess instead (the bench's head to head; --time-limit only)",
    )
    parser.add_argument("--level", type=float, default=None, help="with --study-program: report the time to this cost")
    arguments = parser.parse_args()
    if arguments.study_program:
        print(json.dumps(measure_study_program(arguments.time_limit, arguments.level), indent=2))
        raise SystemExit(0)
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
