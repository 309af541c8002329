"""Benchmark of the main study: the default puppet run, and three solvers on the same program (issue 16, "Speed").

``make bench-puppet OUT=DIR`` (``python -m benchmarks.puppet --out DIR``):

1. runs the default puppet study (``studies.puppet.PuppetConfig()``: built-in dancer, 6 s, its default
   scheme and mesh, 4 + 1 starts; ``--quick``: its quick run) into ``DIR/study`` and times it:
   ``total_seconds``, ``max_start_seconds`` (the solves: the referee's re-simulations of every start,
   which the study runs after them, are timed apart, ``referee_wall_seconds``, and ``study_wall_seconds``
   is the study's whole wall time); with the best start's re-simulations on the referee (``referee``:
   open loop, windowed, closed loop, ...);
2. the head to head (``head_to_head``): from start 0's initial guess (``random_start(setup, seed * 1000)``)
   the same program (the study's, on its scheme) solved, one after the other (each alone on the machine),
   each with the same wall-time budget (``--budget``, default 600 s; ``--quick`` 5 s), by

   * ``transcription``: the study's default solve (:func:`studies.puppet.solve_program`: the Gauss-Newton
     SQP, then IPOPT with exact Hessians from its answer for the last ``ipopt_seconds``);
   * ``casadi_ipopt``: CasADi + IPOPT with exact Hessians alone (:mod:`workbench.optim.casadi_ipopt`, from
     ``Transcription(problem, rollout="discrete").initial_vector(guess)``; the graph's build time is
     reported apart, ``build_seconds``, outside the budget);
   * ``descent``: the paper's steepest descent (:func:`workbench.optim.descent.descend`, on the
     program's own scheme);

   and, beside them (not one of the three: it solves another program first), ``pipeline``: the study's own
   path from the same guess in the same budget, its coarse-mesh stage (:func:`studies.puppet.solve_coarse`)
   and then the default solver on this program from that answer, its costs on this program at their times
   from the start of the whole (absent with ``--coarse-mesh none``).

   Each reports ``final_cost``, ``status``, ``seconds``, ``iterations`` and
   ``seconds_to_within_1pct_of_best``: the first time an iterate has cost ``<= best (1 + 0.01)`` and
   satisfies the dynamics to :data:`FEASIBLE`, where ``best_final_cost`` is the lowest final cost of
   the three whose final point satisfies them (None if that solver never gets there).

The speedups (top level), for ``X`` = CasADi + IPOPT or the descent::

    level_X   = max(J_X, best (1 + 0.01))      J_X: X's lowest cost at a point feasible to FEASIBLE
                                               (its final cost, for a monotone feasible run)
    speedup_vs_X = t_X(level_X) / t_default(level_X)

with ``t_S(level)`` the first time solver ``S``'s iterates reach cost ``<= level`` feasibly: the time
``X`` needs to get within 1 % of the best final cost (or, if it never does, to its own final cost),
over the time the default solver needs to reach that same level.  ``speedup_vs_casadi_ipopt`` and
``speedup_vs_gradient_descent`` are None when the default never reaches the level within its budget
(or at time 0), when ``X`` has no feasible iterate below its start's cost (IPOPT off the dynamics
all along); ``head_to_head["speedups"]`` gives each one's level, both times
and, when None, the reason and the bound the budgets give: ``speedup_below`` when the default never
gets there, ``speedup_above`` when ``X`` never makes feasible progress.

Everything goes to ``DIR/summary.json`` and is printed side by side.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field

from benchmarks.core import _machine
from studies import puppet as study
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json

#: an iterate counts as reaching a cost only if it also satisfies the dynamics to this [state units,
#: residual forces]: the descent's iterates are the scheme's rollouts, feasible to ~1e-9, IPOPT's are
#: not until it nears the end, and 1e-6 changes the cost by far less than the digits compared.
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

    # 600 s, not the study's 120 s a start (until 2026-12-24): in 120 s CasADi + IPOPT had no iterate on the
    # dynamics below its start's cost (its iterates are feasible only in the limit), so the speedup over it was
    # undefined; given 600 s alone it reached 2.5605 on them, and a speedup needs the other's own lowest level.
    # The default's converged solves stop at their convergence, the descent at its failed line search (~64 s).
    budget: float = field(
        default=600.0, metadata=option("wall time of each of the three head-to-head solves", unit="s", above=0.0)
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


def lowest_feasible(costs, violations=None) -> float | None:
    """The lowest entry of ``costs`` whose violation is <= FEASIBLE (every entry, if none given); None if none."""
    violations = violations if violations else [0.0] * len(costs)
    feasible = [float(c) for c, v in zip(costs, violations) if v <= FEASIBLE and c == c]
    return min(feasible) if feasible else None


def speedup(default_run: dict, other_run: dict, best: float | None) -> dict:
    """``t_other(level) / t_default(level)``, ``level = max(other's lowest feasible cost, best (1 + 0.01))``
    (see the module docstring); each run a dict of ``costs``, ``seconds``, ``violations`` per iterate.

    Returns ``{"speedup", "level", "other_seconds", "default_seconds"}`` and, when ``speedup`` is None,
    ``"reason"``; when the default never reaches the level, also ``"speedup_below"``, ``t_other`` over the
    default's last iterate's time (the speedup is less than that); when the other has no feasible iterate
    below its start's cost, ``"speedup_above"``, the other's whole run over the default's time to within
    1 % of the best (the speedup at any level from there to the start's cost is more than that).
    """
    own = lowest_feasible(other_run["costs"], other_run["violations"])
    if best is None:
        return {"speedup": None, "reason": "no solver's final point satisfies the dynamics"}
    if own is None:
        return {"speedup": None, "reason": "the other solver has no iterate that satisfies the dynamics"}
    within = best + 0.01 * abs(best)
    if other_run["costs"] and own >= float(other_run["costs"][0]):
        # No feasible progress: every iterate below the start's cost misses the dynamics (IPOPT's, far off).
        detail = {"speedup": None, "level": None, "other_seconds": None, "default_seconds": None}
        detail["reason"] = "the other solver has no iterate below its start's cost that satisfies the dynamics"
        t_default = first_time_at_or_below(
            default_run["costs"], default_run["seconds"], within, default_run["violations"]
        )
        if t_default is not None and t_default > 0 and other_run["seconds"]:
            # any level in [best (1 + 0.01), start) takes the other longer than its whole run
            detail["speedup_above"] = float(other_run["seconds"][-1]) / t_default
        return detail
    level = max(own, within)
    t_other = first_time_at_or_below(other_run["costs"], other_run["seconds"], level, other_run["violations"])
    t_default = first_time_at_or_below(default_run["costs"], default_run["seconds"], level, default_run["violations"])
    detail = {"speedup": None, "level": level, "other_seconds": t_other, "default_seconds": t_default}
    if t_default is None:
        detail["reason"] = "the default solver does not reach the level within its budget"
        if t_other is not None and default_run["seconds"]:
            # the default was still above the level at its last iterate: the speedup is below this
            detail["speedup_below"] = t_other / float(default_run["seconds"][-1])
        return detail
    if t_other is None or not t_other > 0 or not t_default > 0:
        return {**detail, "reason": "a time to the level is 0 (the level is a start's cost)"}
    return {**detail, "speedup": t_other / t_default}


def _casadi_ipopt(transcription, guess, budget: float):
    """CasADi + IPOPT (exact Hessians) alone, from the guess's discrete rollout."""
    from workbench.optim.casadi_ipopt import casadi_program, solve_casadi_ipopt

    z0 = transcription.initial_vector(guess)
    program = casadi_program(transcription)
    return solve_casadi_ipopt(transcription, z0, time_limit=budget, max_iterations=100000, program=program)


def _pipeline(config, transcription, guess, budget: float) -> dict | None:
    """The study's own path to an answer of this program from ``guess`` in ``budget`` seconds: its coarse-mesh
    stage (:func:`studies.puppet.solve_coarse`), then the default solver on this program from that answer; None
    without a coarse stage.  ``run``: this program's costs only (the coarse mesh's are another program's), at
    their times from the start of the whole; ``row``: the table's entries."""
    if config.coarse_mesh == "none":
        return None
    default = dataclasses.replace(config, max_iterations=100000, time_limit=budget)
    started = time.perf_counter()
    coarse, fine_guess = study.solve_coarse(default, transcription, guess, "random", 0, started, None, "head to head")
    if coarse is None:
        return None
    coarse_seconds = time.perf_counter() - started
    solution, _ = study.solve_program(
        default, transcription, fine_guess, max(1.0, budget - coarse_seconds), feasible_path=coarse["feasible_path"]
    )
    run = {
        "costs": list(solution.cost_history),
        "seconds": [coarse_seconds + stamp for stamp in solution.cost_history_seconds],
        "violations": list(solution.violation_history),
    }
    row = {
        "solver": f"{solution.solver}, after {coarse['points']} points",
        "final_cost": solution.cost,
        "status": str(solution.status),
        "seconds": coarse_seconds + solution.solve_seconds,
        "iterations": solution.iterations + coarse["solution"].iterations,
        "max_constraint_violation": solution.max_constraint_violation,
        "coarse_mesh": {
            "points": coarse["points"],
            "iterations": coarse["solution"].iterations,
            "seconds": coarse_seconds,
            "final_cost": coarse["solution"].cost,
        },
    }
    return {"run": run, "row": row}


def start_zero_program(config):
    """``(setup, guess, transcription)``: the study's program under ``config`` and start 0's guess, the head to
    head's common ground (also :func:`benchmarks.casadi_program.measure_study_program`'s)."""
    from workbench.optim.transcription import Transcription

    setup = study.build_setup(config)
    guess = study.start_guess(config, setup, "random", 0)
    return setup, guess, Transcription(setup.problem, rollout="discrete")


def head_to_head(config, budget: float, summary: dict, study_seconds: float) -> dict:
    """From start 0's guess: the study's solver, CasADi + IPOPT and the paper's descent, ``budget`` seconds each."""
    from workbench.optim.descent import descend

    setup, guess, transcription = start_zero_program(config)
    # Every solver gets the same budget, not the study's iteration count; the default is the study's own solve
    # (Gauss-Newton, then IPOPT from its answer: studies.puppet.solve_program).
    solution, _ = study.solve_program(dataclasses.replace(config, max_iterations=100000), transcription, guess, budget)
    ipopt = _casadi_ipopt(transcription, guess, budget)
    pipeline = _pipeline(config, transcription, guess, budget)
    descent = descend(setup.problem, guess, max_iterations=100000, tolerance=1e-8, time_limit=budget)

    runs = {
        "transcription": {
            "costs": list(solution.cost_history),
            "seconds": list(solution.cost_history_seconds),
            "violations": list(solution.violation_history),
        },
        "descent": {
            "costs": list(descent.cost_history),
            "seconds": list(descent.cost_history_seconds),
            "violations": list(descent.violation_history),
        },
    }
    finals = {
        "transcription": (solution.cost, solution.max_constraint_violation),
        "descent": (descent.cost, descent.max_constraint_violation),
    }
    runs["casadi_ipopt"] = {
        "costs": list(ipopt.cost_history),
        "seconds": list(ipopt.seconds_history),
        "violations": list(ipopt.violation_history),
    }
    finals["casadi_ipopt"] = (ipopt.cost, ipopt.violation)
    feasible_finals = [cost for cost, violation in finals.values() if violation <= FEASIBLE]
    best = min(feasible_finals) if feasible_finals else None

    def within(name):
        if best is None:
            return None
        run = runs[name]
        return first_time_at_or_below(run["costs"], run["seconds"], best + 0.01 * abs(best), run["violations"])

    descent_final = float(descent.cost)
    if pipeline is not None:
        runs["pipeline"] = pipeline["run"]
    reach = first_time_at_or_below(
        solution.cost_history, solution.cost_history_seconds, descent_final, solution.violation_history
    )
    head = {
        "budget_seconds": budget,
        "scheme": setup.problem.scheme.name,
        "points": int(setup.problem.num_points),
        "variables": int(transcription.prog.num_vars()),
        "initial_cost": solution.initial_cost,
        "best_final_cost": best,
        "transcription": {
            "solver": solution.solver,
            "final_cost": solution.cost,
            "status": str(solution.status),
            "seconds": solution.solve_seconds,
            "iterations": solution.iterations,
            "seconds_to_within_1pct_of_best": within("transcription"),
            "seconds_to_descent_final_cost": reach,
            "max_constraint_violation": solution.max_constraint_violation,
        },
        "casadi_ipopt": {
            "final_cost": ipopt.cost,
            "status": str(ipopt.status),
            "ipopt_status": ipopt.ipopt_status,
            "seconds": ipopt.seconds,
            "iterations": ipopt.iterations,
            "seconds_to_within_1pct_of_best": within("casadi_ipopt"),
            "max_constraint_violation": ipopt.violation,
            "build_seconds": ipopt.build_seconds,
        },
        "descent": {
            "final_cost": descent_final,
            "status": str(descent.status),
            "seconds": descent.solve_seconds,
            "iterations": descent.iterations,
            "seconds_to_within_1pct_of_best": within("descent"),
            "max_constraint_violation": descent.max_constraint_violation,
            "fonc_residual": descent.fonc_residual,
        },
    }
    if pipeline is not None:
        run = pipeline["run"]
        head["pipeline"] = {
            **pipeline["row"],
            "seconds_to_within_1pct_of_best": within("pipeline"),
            "seconds_to_descent_final_cost": first_time_at_or_below(
                run["costs"], run["seconds"], descent_final, run["violations"]
            ),
        }
    speedups = {
        "descent": speedup(runs["transcription"], runs["descent"], best),
        "casadi_ipopt": speedup(runs["transcription"], runs["casadi_ipopt"], best),
    }
    head["speedups"] = speedups
    speedup_ipopt = speedups["casadi_ipopt"]["speedup"]
    speedup_descent = speedups["descent"]["speedup"]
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
        "head_to_head": head,
        "speedup_vs_casadi_ipopt": speedup_ipopt,
        "speedup_vs_gradient_descent": speedup_descent,
        "referee": referee,
    }
    print(f"machine: {rows['machine']}")
    print(
        f"default study: total {rows['total_seconds']:.1f} s without the referee's {referee_wall:.1f} s, "
        f"slowest start {rows['max_start_seconds']:.1f} s"
    )
    if referee is not None:
        print(f"referee, best start {summary['best_start']}: {study.referee_numbers(summary)}")
    print(head_to_head_table(head))
    print(
        "speedup (the other's time to within 1 % of the best final cost, or to its own lowest feasible cost, "
        "over the default's time to the same level):"
    )
    for key, name in (("casadi_ipopt", "CasADi + IPOPT"), ("descent", "steepest descent")):
        detail = speedups[key]
        if detail["speedup"] is None:
            bound = ""
            if "speedup_below" in detail:
                bound = f"; below {detail['speedup_below']:.2f}x"
            elif "speedup_above" in detail:
                bound = f"; above {detail['speedup_above']:.2f}x"
            print(f"  vs {name}: n/a ({detail['reason']}{bound})")
        else:
            print(
                f"  vs {name}: {detail['speedup']:.1f}x (cost {detail['level']:.4f}: {detail['other_seconds']:.1f} s "
                f"against {detail['default_seconds']:.1f} s)"
            )
    return rows


def head_to_head_table(head: dict) -> str:
    """The side-by-side table: solver, final cost, status, seconds, iterations, seconds to within 1 % of the best."""

    def number(value, form):
        return "-" if value is None else format(value, form)

    best = head["best_final_cost"]
    lines = [
        f"head to head: {head['scheme']}, {head['points']} points, {head['variables']} variables, from start 0's "
        f"guess (cost {head['initial_cost']:.4f}), {head['budget_seconds']:g} s each; best final cost "
        f"{number(best, '.4f')}",
        f"{'solver':24s}{'final cost':>12s}{'status':>20s}{'seconds':>10s}{'iterations':>12s}{'s to 1 % of best':>18s}",
    ]
    names = {
        "transcription": f"default ({head['transcription']['solver']})",
        "casadi_ipopt": "CasADi + IPOPT (exact)",
        "descent": "steepest descent",
        "pipeline": "the study's (coarse first)",
    }
    for key, name in names.items():
        if key not in head:
            continue
        row = head[key]
        lines.append(
            f"{name:24s}{row['final_cost']:12.4f}{row['status']:>20s}{row['seconds']:10.1f}"
            f"{str(row['iterations']):>12s}{number(row['seconds_to_within_1pct_of_best'], '.1f'):>18s}"
        )
    return "\n".join(lines)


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
