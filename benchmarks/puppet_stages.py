"""The two Gauss-Newton stages of one puppet start, measured apart (issue 16's speed, docs/gauss_newton.md).

A start of the study (:func:`studies.puppet.solve_start`) descends first on ``--coarse-mesh`` and then finishes on
its own mesh from that answer.  This tool runs either stage alone with the study's program and settings:

- ``coarse``: the coarse mesh's solve from start ``--start``'s guess (``random``, or ``dtw`` for the last start as
  in the study), its answer saved to ``--answer``;
- ``fine``: the default mesh's solve from a saved coarse answer, read on its points as the study reads it
  (:func:`workbench.referee.refinement.warm_start`).

The solver is deterministic (one thread, QDLDL's fixed order), so a stage run again from the same answer follows
the same iterates: a change to the solver is judged iteration by iteration (the counts are the firm figures), and
its wall time only against a baseline run beside it (paired runs on this 2-core machine vary by +-20 % and more
over a day).  ``--options`` sets fields of :class:`workbench.optim.gauss_newton.GaussNewtonOptions` over the
study's (a JSON object; ``"tolerance"`` is the solve's).  The program defaults to the study's (since 2026-12-24
the converging one of issue 16: ``R_u`` 0.1, the 813-point mesh)::

    python -m benchmarks.puppet_stages coarse --start 2 --answer /tmp/c2.pkl
    python -m benchmarks.puppet_stages fine --answer /tmp/c2.pkl --options '{"barrier_model_cut": 1.0}'

Each prints the solver's log (``--quiet``: not) and, last, one JSON line: ``stage``, ``status``, ``cost``,
``iterations``, ``seconds``, ``kkt_scaled`` (:func:`studies.puppet.kkt_residual`), ``message``.
"""

from __future__ import annotations

import dataclasses
import json
import pickle
import time
from pathlib import Path

from workbench.errors import InputError

__all__ = ["load_answer", "solve_stage", "stage_config"]


def stage_config(R_u: float | None = None, mesh: str | None = None, coarse_mesh: str | None = None, **changes):
    """The study's :class:`~studies.puppet.PuppetConfig` with the handles' weight ``R_u``, ``mesh`` and ``coarse_mesh``
    (each None: the study's), and any other field in ``changes``."""
    from studies.puppet import DEFAULT_COARSE_MESH, DEFAULT_MESH, PuppetConfig

    config = PuppetConfig(mesh=mesh or DEFAULT_MESH, coarse_mesh=coarse_mesh or DEFAULT_COARSE_MESH, **changes)
    if R_u is None:
        return config
    return dataclasses.replace(config, weights=dataclasses.replace(config.weights, R_u=float(R_u)))


def load_answer(path: str | Path):
    """The coarse answer this tool saved at ``path`` (a pickled :class:`~workbench.optim.solution.TrackingSolution`:
    load only files written here); InputError naming the file otherwise."""
    from workbench.optim.solution import TrackingSolution

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such coarse answer (write one with: python -m benchmarks.puppet_stages coarse)")
    try:
        with path.open("rb") as handle:
            answer = pickle.load(handle)
    except Exception as error:  # a truncated or foreign file: say which
        raise InputError(f"{path}: not a coarse answer of this tool ({type(error).__name__}: {error})") from error
    if not isinstance(answer, TrackingSolution):
        raise InputError(f"{path}: not a coarse answer of this tool (holds a {type(answer).__name__})")
    return answer


def solve_stage(
    config,
    stage: str,
    time_limit: float,
    start: int = 0,
    answer=None,
    options: dict | None = None,
    verbose: bool = True,
):
    """``(solution, report)``: the ``"coarse"`` stage of start ``start`` or the ``"fine"`` stage from ``answer`` (a
    coarse answer of the same config), ``time_limit`` seconds, the study's Gauss-Newton options with ``options``
    over them (``"tolerance"``: the solve's, else ``config.tolerance``).  ``report`` is the JSON line's dict."""
    from studies.puppet import (
        build_setup,
        coarse_stage_config,
        coarse_warm_start,
        config_solver_options,
        kkt_residual,
        start_guess,
    )
    from workbench.optim.transcription import Transcription

    if stage not in ("coarse", "fine"):
        raise InputError(f"stage must be 'coarse' or 'fine', got {stage!r}")
    options = dict(options or {})
    tolerance = float(options.pop("tolerance", config.tolerance))
    coarse_config = coarse_stage_config(config)
    coarse_setup = build_setup(coarse_config)
    if stage == "coarse":
        stage_config, setup = coarse_config, coarse_setup
        transcription = Transcription(setup.problem, rollout="discrete")
        kind = "dtw" if start == config.starts else "random"  # the study's last start is the DTW one
        guess, feasible_path = start_guess(config, setup, kind, start), config.feasible_path
    else:
        if answer is None:
            raise InputError("the fine stage needs a coarse answer (--answer)")
        stage_config, setup = config, build_setup(config)
        transcription = Transcription(setup.problem, rollout="discrete")
        guess, _, _, feasible_path = coarse_warm_start(answer, coarse_setup.problem, transcription)
    settings = config_solver_options(stage_config, feasible_path, "gauss_newton")
    settings.update(options)
    settings["verbose"] = bool(verbose)
    started = time.perf_counter()
    solution = transcription.solve(
        guess,
        solver="gauss_newton",
        tolerance=tolerance,
        max_iterations=config.max_iterations,
        time_limit=time_limit,
        solver_options=settings,
    )
    seconds = time.perf_counter() - started
    report = {
        "stage": stage,
        "points": int(setup.problem.num_points),
        "status": str(solution.status),
        "cost": float(solution.cost),
        "iterations": int(solution.iterations),
        "seconds": seconds,
        "kkt_scaled": float(kkt_residual(transcription, solution)["scaled"]),
        "message": solution.message,
    }
    return solution, report


def main(argv: list[str] | None = None) -> dict:
    import argparse

    from studies.puppet import compile_kernels

    parser = argparse.ArgumentParser(prog="python -m benchmarks.puppet_stages", description=__doc__.splitlines()[0])
    parser.add_argument("stage", choices=["coarse", "fine"])
    parser.add_argument("--answer", required=True, help="the coarse answer: written by coarse, read by fine")
    parser.add_argument("--start", type=int, default=0, help="the start (coarse; the last one is the DTW start)")
    parser.add_argument("--time-limit", type=float, default=200.0, help="seconds")
    parser.add_argument("--R-u", type=float, default=None, help="the handles' weight (default: the study's)")
    parser.add_argument("--mesh", default=None, help="default: the study's")
    parser.add_argument("--coarse-mesh", default=None, help="default: the study's")
    parser.add_argument("--options", default="{}", help="GaussNewtonOptions fields over the study's, a JSON object")
    parser.add_argument("--quiet", action="store_true", help="no per-iteration log")
    arguments = parser.parse_args(argv)
    try:
        options = json.loads(arguments.options)
    except json.JSONDecodeError as error:
        raise InputError(f"--options: not JSON ({error})") from error
    if not isinstance(options, dict):
        raise InputError(f"--options: a JSON object of option names and values, got {arguments.options!r}")
    answer_path = Path(arguments.answer)
    if arguments.stage == "coarse" and answer_path.exists():
        raise InputError(f"{answer_path}: exists; the coarse stage does not overwrite a file")
    config = stage_config(arguments.R_u, arguments.mesh, arguments.coarse_mesh)
    answer = load_answer(answer_path) if arguments.stage == "fine" else None
    compile_kernels()
    solution, report = solve_stage(
        config, arguments.stage, arguments.time_limit, arguments.start, answer, options, not arguments.quiet
    )
    if arguments.stage == "coarse":
        with answer_path.open("xb") as handle:
            pickle.dump(solution, handle)
    print(json.dumps(report), flush=True)
    return report


if __name__ == "__main__":
    import sys

    try:
        main()
    except InputError as error:
        sys.exit(f"puppet_stages: {error}")
