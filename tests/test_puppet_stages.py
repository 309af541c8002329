"""benchmarks.puppet_stages: a start's two stages run apart, and the replay's determinism the measurements rest on."""

from __future__ import annotations

import pickle

import pytest

from benchmarks import puppet_stages
from workbench.errors import InputError, SolverError

# The quick Hermite-Simpson program of tests/test_study_puppet.py: 37 points, its coarse stage on 21.
MESH, COARSE_MESH = "0.3:0.05,1.5:0.1", "1.5:0.15"


def small_config(**changes):
    return puppet_stages.stage_config(0.1, MESH, COARSE_MESH, seconds=1.5, **changes)


def test_a_fine_stage_replayed_from_one_coarse_answer_follows_the_same_iterates():
    # What the tool is for: a stage run again from the same answer must take the same steps (one thread, QDLDL's fixed
    # order), so that a change is judged iteration by iteration; bit for bit, since nothing in the solve is random.
    config = small_config(max_iterations=15)
    coarse, report = puppet_stages.solve_stage(config, "coarse", 60.0, start=1, verbose=False)
    assert report["stage"] == "coarse" and report["points"] == 21 and report["iterations"] > 0
    runs = [puppet_stages.solve_stage(config, "fine", 60.0, answer=coarse, verbose=False)[1] for _ in range(2)]
    assert runs[0]["points"] == 37 and runs[0]["iterations"] > 0
    assert (runs[0]["iterations"], runs[0]["cost"]) == (runs[1]["iterations"], runs[1]["cost"])
    assert runs[0]["cost"] < coarse.initial_cost


def test_the_options_reach_the_solver_and_an_unknown_one_is_refused():
    # GaussNewtonOptions fields given over the study's win: max_iterations 2 over the config's 15.
    config = small_config(max_iterations=15)
    _, report = puppet_stages.solve_stage(config, "coarse", 60.0, options={"max_iterations": 2}, verbose=False)
    assert report["iterations"] == 2 and report["status"] == "max_iterations", report
    with pytest.raises(SolverError, match="unknown gauss_newton option 'no_such_option'"):
        puppet_stages.solve_stage(config, "coarse", 60.0, options={"no_such_option": 1}, verbose=False)


def test_the_coarse_stage_does_not_overwrite_and_the_fine_stage_names_a_bad_answer_file(tmp_path):
    existing = tmp_path / "answer.pkl"
    existing.write_bytes(b"the user's")
    with pytest.raises(InputError, match="answer.pkl: exists"):
        puppet_stages.main(["coarse", "--answer", str(existing), "--quiet"])
    assert existing.read_bytes() == b"the user's"
    with pytest.raises(InputError, match="answer.pkl: not a coarse answer"):
        puppet_stages.main(["fine", "--answer", str(existing), "--quiet"])
    foreign = tmp_path / "foreign.pkl"
    foreign.write_bytes(pickle.dumps({"x": 1}))
    with pytest.raises(InputError, match="foreign.pkl: not a coarse answer of this tool \\(holds a dict\\)"):
        puppet_stages.load_answer(foreign)
    with pytest.raises(InputError, match="missing.pkl: no such coarse answer"):
        puppet_stages.load_answer(tmp_path / "missing.pkl")
    with pytest.raises(InputError, match="--options: a JSON object"):
        puppet_stages.main(["fine", "--answer", str(existing), "--options", "[1]"])
