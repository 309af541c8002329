"""Benchmark of the main study: the default puppet run, and the paper's descent on the same problem.

``make bench-puppet OUT=DIR`` (``python -m benchmarks.puppet --out DIR``):

1. runs the default puppet study (built-in dancer, 6 s, 201 knots, 4 + 1 starts) into
   ``DIR/study`` and times it: ``total_seconds``, ``max_start_seconds`` (the solves: the referee's
   re-simulations of every start, which the study runs after them, are timed apart,
   ``referee_wall_seconds``, and ``study_wall_seconds`` is the study's whole wall time); with the best
   start's re-simulations on the referee (``referee``: open loop, windowed, closed loop, ...);
2. from start 0's initial guess, in the same run, solves the same problem once more with the
   transcription (alone on the machine) and with the paper's steepest descent
   (:func:`workbench.optim.descent.descend`, the same wall-time budget), and reports how much sooner
   the transcription reaches the descent's final cost:
   ``speedup_vs_gradient_descent = t_descent(final) / t_transcription(<= descent's final cost)``
   (``None`` if the transcription never gets there within its budget).

Everything goes to ``DIR/summary.json`` and is printed side by side.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

from benchmarks.core import _machine
from studies import puppet as study
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json

#: an iterate counts as reaching a cost only if it also satisfies the dynamics to this [state units,
#: residual forces]: the descent's iterates are trapezoid rollouts, feasible to ~1e-12, and 1e-6 changes
#: the cost by far less than the digits compared.
FEASIBLE = 1e-6


def first_time_at_or_below(costs, seconds, level, violations=None):
    """Seconds at the first entry with ``cost <= level`` (and violation <= FEASIBLE, if given); None if none."""
    violations = violations if violations else [0.0] * len(costs)
    for cost, elapsed, violation in zip(costs, seconds, violations):
        if cost <= level and violation <= FEASIBLE:
            return float(elapsed)
    return None


@dataclass
class PuppetBenchConfig:
    """Settings of the benchmark: the study's default run (``--quick``: its quick run), then the head to head."""

    budget: float = field(
        default=55.0, metadata=option("wall time of each of the two head-to-head solves", unit="s", above=0.0)
    )
    quick_study: bool = field(default=False, metadata=option("run the study's quick settings", command_line=False))

    @classmethod
    def quick(cls) -> PuppetBenchConfig:
        return cls(budget=5.0, quick_study=True)


def run(config: PuppetBenchConfig, out) -> dict:
    """The study into ``out/study``, then the head to head; ``out/summary.json`` holds both."""
    validate_config(config)
    check_output_folder(out)
    study_config = study.PuppetConfig.quick() if config.quick_study else study.PuppetConfig()
    with study_output_dir(out, "bench-puppet") as folder:
        started = time.perf_counter()
        summary = study.run(study_config, folder / "study")
        study_seconds = time.perf_counter() - started
        rows = head_to_head(study_config, config.budget, summary, study_seconds)
        write_json(folder / "summary.json", rows)
    return rows


def head_to_head(config, budget: float, summary: dict, study_seconds: float) -> dict:
    """From start 0's guess: the study's solver and the paper's descent, ``budget`` seconds each, printed side by side."""
    from workbench.optim.descent import descend
    from workbench.optim.transcription import Transcription
    from workbench.puppet.problem import random_start

    setup = study.build_setup(config)
    guess = random_start(setup, config.seed * 1000 + 0)
    transcription = Transcription(setup.problem, rollout="discrete")
    # The transcription gets the same budget as the descent, not the study's iteration count.
    solution = transcription.solve(
        guess,
        solver=config.solver,
        tolerance=config.tolerance,
        max_iterations=100000,
        time_limit=budget,
        solver_options=study.solver_options(config.solver),
    )
    descent = descend(setup.problem, guess, max_iterations=100000, tolerance=1e-8, time_limit=budget)
    descent_final = float(descent.cost_history[-1])
    descent_seconds = float(descent.cost_history_seconds[-1])
    reach = first_time_at_or_below(
        solution.cost_history, solution.cost_history_seconds, descent_final, solution.violation_history
    )
    speedup = None if reach is None or reach <= 0 else descent_seconds / reach
    referee_wall = float(summary.get("referee_wall_seconds", 0.0))
    referee = None
    if "resim_open_loop" in summary:  # the best start's verdict (the study's top-level entries)
        keep = (*study.REFEREE_KEYS, "cost_scale", "output_scale", "faithfulness_warning", "referee_seconds")
        referee = {"start": summary["best_start"], **{k: summary[k] for k in keep if k in summary}}
    rows = {
        "machine": _machine(),
        # The study's time without the wall its referee added after the last solve: like with like against
        # runs before the referee (the solves are queued first, so the referee never delays one).
        "total_seconds": summary["total_seconds"] - referee_wall,
        "referee_wall_seconds": referee_wall,
        "study_wall_seconds": study_seconds,
        "max_start_seconds": summary["max_start_seconds"],
        "starts": [
            {k: s.get(k) for k in ("index", "kind", "initial_cost", "final_cost", "seconds", "status")}
            for s in summary["starts"]
        ],
        "head_to_head": {
            "budget_seconds": budget,
            "initial_cost": solution.initial_cost,
            "transcription": {
                "final_cost": solution.cost,
                "seconds": solution.solve_seconds,
                "iterations": solution.iterations,
                "status": solution.status,
                "seconds_to_descent_final_cost": reach,
                "max_constraint_violation": solution.max_constraint_violation,
            },
            "descent": {
                "final_cost": descent_final,
                "seconds": descent_seconds,
                "iterations": descent.iterations,
                "status": descent.status,
            },
        },
        "speedup_vs_gradient_descent": speedup,
        "referee": referee,
    }
    print(f"machine: {rows['machine']}")
    print(
        f"default study: total {rows['total_seconds']:.1f} s without the referee's {referee_wall:.1f} s, "
        f"slowest start {rows['max_start_seconds']:.1f} s"
    )
    if referee is not None:
        print(f"referee, best start {summary['best_start']}: {study.referee_numbers(summary)}")
    print(f"{'':24s}{'transcription':>16s}{'descent':>16s}")
    print(f"{'final cost':24s}{solution.cost:16.4f}{descent_final:16.4f}")
    print(f"{'seconds':24s}{solution.solve_seconds:16.1f}{descent_seconds:16.1f}")
    print(f"{'iterations':24s}{str(solution.iterations):>16s}{descent.iterations:16d}")
    print(
        f"time for the transcription to reach the descent's final cost: "
        f"{'not reached' if reach is None else f'{reach:.1f} s'}; speedup "
        f"{'n/a' if speedup is None else f'{speedup:.1f}x'}"
    )
    return rows


def main(argv=None) -> int:
    return study_main(
        "benchmarks.puppet",
        PuppetBenchConfig,
        run,
        argv,
        description=__doc__,
        report=lambda rows, out: f"bench-puppet: -> {out}/summary.json",
    )


if __name__ == "__main__":
    sys.exit(main())
