"""Benchmark: ex24's tracking problem (nonparametric warp) at N = 100, 200, 400, 800 knots.

``python -m benchmarks.core`` (``make bench-core``) solves the problem of
:func:`studies.ex24.make_problem` from the identity warp with SNOPT, IPOPT, the workbench's
Gauss-Newton SQP (:mod:`workbench.optim.gauss_newton`) and the
paper's steepest descent (:func:`workbench.optim.descent.descend`, with a wall-time limit),
and prints, per N and solver, the solve time, the time per knot, the iterations and
the cost, so that the growth with N shows, and writes the rows to ``--out DIR``/summary.json.

After every timed solve is done (so no timing column contains it), each row's answer is re-simulated
by the referee (:mod:`workbench.referee`, issue 15: open loop, 0.5 s windows, TVLQR closed loop and
from a perturbed start, DOP853): the row gets ``resim_*``, ``growth_rate``, ``feedback_ratio``
and ``referee_seconds``, a second table shows them, a warning line is printed for a row that misses
the bars (``--no-referee``: none of this), and ``solution.npz`` holds the answers (label ``N{N}_{solver}``).
"""

from __future__ import annotations

import os
import platform
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

from studies.ex24 import Ex24Config, make_problem
from workbench.errors import WorkbenchError
from workbench.optim.problem import TrackingProblem
from workbench.optim.solution import TrackingSolution
from workbench.optim.transcription import Transcription
from workbench.referee.report import refereed, save_answers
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
    """One timed solve: its row (timings, iterations, cost, status)."""
    return _bench_one(config, N, solver, descent_time_limit)[0]


def _bench_one(
    config: Ex24Config, N: int, solver: str, descent_time_limit: float
) -> tuple[dict, TrackingProblem, TrackingSolution]:
    problem = make_problem(config, NonparametricWarp(), num_knots=N)
    solution: TrackingSolution
    if solver == "descent":
        from workbench.optim.descent import descend

        solution = descend(problem, tolerance=1e-6, max_iterations=100000, time_limit=descent_time_limit)
        seconds, iterations, cost, status = solution.solve_seconds, solution.iterations, solution.cost, solution.status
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
    row = {
        "N": N,
        "solver": solver,
        "build_seconds": build,
        "solve_seconds": seconds,
        "ms_per_knot": 1e3 * seconds / N,
        "iterations": iterations,
        "cost": cost,
        "status": status,
    }
    return row, problem, solution


@dataclass
class CoreBenchConfig:
    """Settings of the benchmark (``--quick``: one small N, for the tests)."""

    ns: tuple[int, ...] = field(default=(100, 200, 400, 800), metadata=option("knot counts", minimum=2))
    solvers: tuple[str, ...] = field(default=SOLVERS, metadata=option("solvers compared", choices=SOLVERS))
    descent_time_limit: float = field(default=120.0, metadata=option("wall time per descent run", unit="s", above=0.0))
    referee: bool = field(
        default=True,
        metadata=option("re-simulate every row's answer after the timed solves (not in the timing columns)"),
    )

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
    answers = []
    for N in config.ns:
        for solver in config.solvers:
            row, problem, solution = _bench_one(problem_config, N, solver, config.descent_time_limit)
            rows.append(row)
            answers.append((problem, solution))
            print(
                f"{N:>5} {solver:>8} {row['build_seconds']:>8.2f} {row['solve_seconds']:>9.2f} {row['ms_per_knot']:>8.2f} "
                f"{str(row['iterations']):>6} {row['cost']:>10.6f}  {row['status']}",
                flush=True,
            )
    summary = {"machine": machine, "rows": rows, "settings": asdict(config)}
    labels = [f"N{row['N']}_{row['solver']}" for row in rows]
    if config.referee:
        summary.update(_referee(rows, answers, labels))
    with study_output_dir(out, "bench-core") as folder:
        if config.referee:
            save_answers(folder / "solution.npz", [solution for _, solution in answers], labels)
        write_json(folder / "summary.json", summary)
    return summary


def _referee(rows: list, answers: list, labels: list) -> dict:
    """The referee on every row's answer, after all timed solves; adds its entries to the rows and prints them."""
    print("the referee (after the timed solves; its time is not in the columns above):")
    print(
        f"{'N':>5} {'solver':>8} {'windowed rms':>12} {'closed rms':>10} {'closed cost rel':>15} "
        f"{'(scaled)':>9} {'growth /s':>9} {'feedback':>8} {'referee s':>9}"
    )
    warnings: list[str] = []
    for row, (problem, solution), label in zip(rows, answers, labels):
        row["answer_label"] = label
        try:
            row.update(refereed(problem, solution, f"bench-core {label}", warnings))
        except WorkbenchError as error:  # an answer the referee cannot take (a failed solve's non-finite states)
            row["referee_error"] = str(error)
            print(f"{row['N']:>5} {row['solver']:>8} the referee refused the answer: {error}", flush=True)
            continue
        windowed, closed = row["resim_windowed"], row["resim_closed_loop"]
        print(
            f"{row['N']:>5} {row['solver']:>8} {windowed['rms_drift']:>12.2e} {closed['rms_drift']:>10.2e} "
            f"{closed['cost_relative_error']:>15.2e} {closed['cost_scaled_error']:>9.2e} "
            f"{row['growth_rate']:>9.3f} {row['feedback_ratio']:>8.3f} "
            f"{row['referee_seconds']:>9.2f}",
            flush=True,
        )
    # At the top level, the first solver's refereed answer at the largest N.
    refereed_rows = [i for i, row in enumerate(rows) if "resim_windowed" in row]
    if not refereed_rows:
        return {"referee_warnings": warnings, "solution_file": "solution.npz", "solution_labels": labels}
    index = max(refereed_rows, key=lambda i: (rows[i]["N"], -i))
    main = rows[index]
    keys = [key for key in main if key.startswith("resim_")]
    keys += ["growth_rate", "feedback_ratio", "cost_scale", "output_scale", "interpolation", "faithfulness_warning"]
    return {
        **{key: main[key] for key in keys},
        "referee_answer": labels[index],
        "referee_note": "run after every timed solve: no timing column contains it (referee_seconds per row)",
        "referee_warnings": warnings,
        "solution_file": "solution.npz",
        "solution_labels": labels,
    }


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
