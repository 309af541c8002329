"""CasADi + IPOPT with exact Hessians on the puppet program, measured alone (issue 16, "Speed" b).

The program and the solve are the library's (:mod:`workbench.optim.casadi_ipopt`, the marionette's
symbolic residual :mod:`workbench.marionette.symbolic`); this is the one-off measurement of a scheme and
mesh: ``python -m benchmarks.casadi_program --scheme hermite_simpson --graded --time-limit 600``.
"""

from __future__ import annotations

from workbench.optim.casadi_ipopt import solve_casadi_ipopt
from workbench.optim.transcription import Transcription

__all__ = ["measure_puppet"]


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
