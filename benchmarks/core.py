"""Benchmark: ex24's tracking problem (nonparametric warp) at N = 100, 200, 400, 800 knots.

``python -m benchmarks.core`` (``make bench-core``) solves the problem of
:func:`studies.ex24.make_problem` from the identity warp with SNOPT, IPOPT, the workbench's
Gauss-Newton SQP (:mod:`workbench.optim.gauss_newton`) and the
paper's steepest descent (:func:`workbench.optim.descent.descend`, with a wall-time limit),
and prints, per N and solver, the solve time, the time per knot, the iterations and
the cost, so that the growth with N shows, and writes the rows to ``--out DIR``/summary.json.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

from studies.ex24 import Ex24Config, make_problem
from workbench.optim.transcription import Transcription
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json
from workbench.warps.time import NonparametricWarp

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
        from workbench.optim.descent import descend

        result = descend(problem, tolerance=1e-6, max_iterations=100000, time_limit=descent_time_limit)
        seconds, iterations, cost, status = result.solve_seconds, result.iterations, result.cost, result.status
        build = 0.0
    else:
        start = time.perf_counter()
        transcription = Transcription(problem)
        build = time.perf_counter() - start
        solution = transcription.solve(
            solver=solver, tolerance=config.tolerance, max_iterations=config.max_iterations, record_history=False
        )
        seconds, iterations, cost = solution.solve_seconds, solution.iterations, solution.cost
        status = solution.status
    return {
        "N": N,
        "solver": solver,
        "build_seconds": build,
        "solve_seconds": seconds,
        "ms_per_knot": 1e3 * seconds / N,
        "iterations": iterations,
        "cost": cost,
        "status": status,
    }


@dataclass
class CoreBenchConfig:
    """Settings of the benchmark (``--quick``: one small N, for the tests)."""

    ns: tuple[int, ...] = field(default=(100, 200, 400, 800), metadata=option("knot counts", minimum=2))
    solvers: tuple[str, ...] = field(default=SOLVERS, metadata=option("solvers compared", choices=SOLVERS))
    descent_time_limit: float = field(default=120.0, metadata=option("wall time per descent run", unit="s", above=0.0))

    @classmethod
    def quick(cls) -> CoreBenchConfig:
        return cls(ns=(40,), descent_time_limit=5.0)


def run(config: CoreBenchConfig, out) -> dict:
    """Every (N, solver) of ``config``, printed as it finishes; ``out/summary.json`` holds the rows."""
    validate_config(config)
    check_output_folder(out)
    problem_config = Ex24Config()
    machine = _machine()
    print(f"ex24 problem, nonparametric warp; machine: {machine}")
    header = f"{'N':>5} {'solver':>8} {'build s':>8} {'solve s':>9} {'ms/knot':>8} {'iter':>6} {'cost':>10}  status"
    print(header)
    rows = []
    for N in config.ns:
        for solver in config.solvers:
            row = bench_one(problem_config, N, solver, config.descent_time_limit)
            rows.append(row)
            print(
                f"{N:>5} {solver:>8} {row['build_seconds']:>8.2f} {row['solve_seconds']:>9.2f} {row['ms_per_knot']:>8.2f} "
                f"{str(row['iterations']):>6} {row['cost']:>10.6f}  {row['status']}",
                flush=True,
            )
    summary = {"machine": machine, "rows": rows, "settings": asdict(config)}
    with study_output_dir(out, "bench-core") as folder:
        write_json(folder / "summary.json", summary)
    return summary


def main(argv: Sequence[str] | None = None) -> int:
    return study_main(
        "benchmarks.core",
        CoreBenchConfig,
        run,
        argv,
        description=__doc__,
        report=lambda summary, out: f"bench-core: {len(summary['rows'])} rows -> {out}/summary.json",
    )


if __name__ == "__main__":
    sys.exit(main())
