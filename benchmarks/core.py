"""Benchmark: ex24's tracking problem (nonparametric warp) at N = 100, 200, 400, 800 knots.

``python -m benchmarks.core`` (``make bench-core``) solves the problem of
:func:`studies.ex24.make_problem` from the identity warp with SNOPT, IPOPT, the workbench's
Gauss-Newton SQP (:mod:`workbench.gauss_newton`) and the
paper's steepest descent (:func:`workbench.descent.descend`, with a wall-time limit),
and prints, per N and solver, the solve time, the time per knot, the iterations and
the cost, so that the growth with N shows.  ``--out FILE`` also writes the rows as JSON.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from typing import Optional, Sequence

from studies.ex24 import Ex24Config, make_problem
from workbench.study_output import write_json
from workbench.time_warps import NonparametricWarp
from workbench.transcription import Transcription

SOLVERS = ("snopt", "ipopt", "gauss_newton", "descent")


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def bench_one(config: Ex24Config, N: int, solver: str, descent_time_limit: float) -> dict:
    problem = make_problem(config, NonparametricWarp(), num_knots=N)
    if solver == "descent":
        from workbench.descent import descend

        result = descend(problem, tolerance=1e-6, max_iterations=100000, time_limit=descent_time_limit)
        seconds, iterations, cost, status = result.seconds, result.iterations, result.cost, result.status
        build = 0.0
    else:
        start = time.perf_counter()
        transcription = Transcription(problem)
        build = time.perf_counter() - start
        solution = transcription.solve(solver=solver, tolerance=config.tolerance, max_iterations=config.max_iterations,
                                       record_history=False)
        seconds, iterations, cost = solution.solve_seconds, solution.iterations, solution.cost
        status = solution.status
    return {"N": N, "solver": solver, "build_seconds": build, "solve_seconds": seconds,
            "ms_per_knot": 1e3 * seconds / N, "iterations": iterations, "cost": cost, "status": status}


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ns", type=int, nargs="+", default=[100, 200, 400, 800], help="knot counts")
    parser.add_argument("--solvers", nargs="+", choices=SOLVERS, default=list(SOLVERS))
    parser.add_argument("--descent-time-limit", type=float, default=120.0, help="wall seconds per descent run")
    parser.add_argument("--out", default=None, help="optional JSON file for the rows")
    args = parser.parse_args(argv)
    config = Ex24Config()
    machine = _machine()
    print(f"ex24 problem, nonparametric warp; machine: {machine}")
    header = f"{'N':>5} {'solver':>8} {'build s':>8} {'solve s':>9} {'ms/knot':>8} {'iter':>6} {'cost':>10}  status"
    print(header)
    rows = []
    for N in args.ns:
        for solver in args.solvers:
            row = bench_one(config, N, solver, args.descent_time_limit)
            rows.append(row)
            print(f"{N:>5} {solver:>8} {row['build_seconds']:>8.2f} {row['solve_seconds']:>9.2f} {row['ms_per_knot']:>8.2f} "
                  f"{str(row['iterations']):>6} {row['cost']:>10.6f}  {row['status']}", flush=True)
    if args.out:
        write_json(args.out, {"machine": machine, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
