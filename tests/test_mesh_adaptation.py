"""The puppet study's mesh adapted to its answer (``--adapt-tolerance``): the answer's intervals whose local error
is above the tolerance are split, the solve goes on there from the answer, and everything after it (the referee,
the saved answers) reads the answer on its own mesh."""

import dataclasses
import json

import numpy as np
import pytest

from studies import puppet
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription
from workbench.puppet.problem import random_start
from workbench.referee.marionette_referee import MarionetteReferee
from workbench.referee.refinement import local_errors


@pytest.fixture(scope="module")
def first_answer():
    # The quick program (trapezoid, 31 knots over 1.5 s) after 10 iterations: local errors of 2-14 mm on its
    # 50 ms steps (measured), so a tolerance of 1 mm splits most intervals and one of 1 m none.
    config = dataclasses.replace(puppet.PuppetConfig.quick(), max_iterations=20, adapt_tolerance=1e-3)
    setup = puppet.build_setup(config)
    transcription = Transcription(setup.problem, rollout="discrete")
    solution = transcription.solve(random_start(setup, 0), solver="gauss_newton", max_iterations=10)
    return config, setup, solution


def test_the_solve_goes_on_from_the_answer_on_the_mesh_split_where_its_local_error_is_above_the_tolerance(
    first_answer,
):
    config, setup, solution = first_answer
    errors = local_errors(solution, setup.problem, referee=MarionetteReferee(accuracy=puppet.ADAPT_ACCURACY))
    merged, finer, transcription, record = puppet.adapt_and_resolve(config, setup, solution, seconds=120.0)
    assert record["intervals_above"] == errors.above(config.adapt_tolerance) > 0
    assert record["largest_local_error"] == pytest.approx(errors.largest, rel=1e-3)
    knots = puppet.answer_mesh(config, merged)
    assert knots.size == record["num_knots_after"] > record["num_knots_before"] == setup.problem.num_knots
    assert set(setup.problem.tau.tolist()) <= set(knots.tolist())  # split, not moved
    assert transcription.problem is finer.problem and np.array_equal(merged.tau, finer.problem.tau)
    # On the finer dynamics, and the one solve's story: both meshes' iterations and histories end to end, the
    # iteration cap shared between them (the quick runs end at theirs).
    assert record["kept"] and merged.max_constraint_violation <= puppet.ADAPT_FEASIBLE
    assert solution.iterations < merged.iterations <= config.max_iterations
    assert merged.status in (SolveStatus.MAX_ITERATIONS, SolveStatus.CONVERGED)
    assert len(merged.cost_history) == len(merged.cost_history_seconds) == len(merged.violation_history)
    assert merged.cost_history[: len(solution.cost_history)] == list(solution.cost_history)
    assert np.all(np.diff(merged.cost_history_seconds) >= 0)
    assert "adapted mesh" in merged.message and "re-solved" in puppet.adaptation_line(record)


def test_an_answer_below_the_tolerance_everywhere_is_returned_as_it_is(first_answer):
    config, setup, solution = first_answer
    loose = dataclasses.replace(config, adapt_tolerance=1.0)
    same, same_setup, transcription, record = puppet.adapt_and_resolve(loose, setup, solution, seconds=60.0)
    assert same is solution and same_setup is setup and transcription is None
    assert record["intervals_above"] == 0 and record["num_knots_after"] == record["num_knots_before"]
    assert puppet.adaptation_line(record).endswith("none split: not re-solved")


def test_the_study_referees_and_saves_each_answer_on_its_adapted_mesh(tmp_path):
    out = tmp_path / "puppet"
    argv = ["--quick", "--out", str(out), "--starts", "1", "--adapt-tolerance", "1e-3", "--no-refine"]
    assert puppet.main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    answers = np.load(out / "solution.npz")
    for start, label in zip(summary["starts"], summary["solution_labels"]):
        adaptation = start["mesh_adaptation"]
        assert adaptation["num_knots_after"] > adaptation["num_knots_before"] == summary["num_knots"]
        assert start["num_points"] == adaptation["num_knots_after"] == answers[f"{label}/tau"].size  # trapezoid
        # refereed on its own mesh: a referee on the first mesh's problem refuses the answer's points
        assert "referee_error" not in start and np.isfinite(start["resim_windowed"]["max_drift"])
