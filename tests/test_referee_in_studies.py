"""The referee in the studies (issue 15, items 3 and 5): the summary keys, the warning rule, ``solution.npz``.

:func:`check_refereed` is what every study's quick-run test asserts of its summary (the study tests import
it, so that no quick run is made twice); this file tests the rule of :mod:`workbench.referee.report` for
systems other than the marionette (near-zero costs against the cost scale, drift against the output's
variation, the servo's input weight, the perturbed start) and the benchmark's summary.
"""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest

from workbench.errors import InputError
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.transcription import Transcription
from workbench.referee.report import (
    RELATIVE_THRESHOLDS,
    THRESHOLDS,
    cost_scale,
    faithfulness_warning,
    output_scale,
    referee_report,
    refereed,
    save_answers,
    servo_input_weight,
)
from workbench.referee.trajectory import INTERPOLATION
from workbench.systems.base import FunctionSystem
from workbench.systems.examples import DampedOscillator

RESIMULATIONS = ("resim_open_loop", "resim_windowed", "resim_closed_loop", "resim_closed_loop_perturbed")
ENTRY_NUMBERS = (
    "cost",
    "reported_cost",
    "cost_relative_error",
    "cost_absolute_error",
    "cost_scaled_error",
    "rms_drift",
    "max_drift",
    "rms_drift_relative",
    "max_drift_relative",
    "tracking_error",
    "accuracy",
)
ARRAYS = ("tau", "t", "x", "u", "v", "theta", "y", "target", "cost")


def check_entries(report: dict, where: str = "") -> None:
    """One answer's referee keys: the four re-simulations with finite numbers, growth, feedback, the verdict."""
    for key in RESIMULATIONS:
        entry = report[key]
        for field in ENTRY_NUMBERS:
            assert math.isfinite(entry[field]), (where, key, field, entry[field])
        assert entry["completed"] and not entry["message"], (where, key, entry["message"])
        assert entry["integrator"].startswith("scipy solve_ivp DOP853") and entry["accuracy"] == 1e-10, where
        assert entry["interpolation"] == INTERPOLATION
        assert entry["drift_unit"].startswith("output units")
    for key in ("growth_rate", "feedback_ratio", "cost_scale", "output_scale"):
        assert math.isfinite(report[key]), (where, key)
    assert report["cost_scale"] >= 0 and report["output_scale"] > 0
    assert math.isfinite(report["resim_closed_loop"]["feedback_ratio"])
    assert report["interpolation"] == INTERPOLATION
    warning = report["faithfulness_warning"]
    assert warning is None or (isinstance(warning, str) and "warning" in warning and "\n" not in warning)


def check_refereed(summary: dict, folder: Path, answers=()) -> None:
    """A study's summary: the main answer's referee keys at the top level, each of ``answers`` (dicts of the
    summary) with its own, every warning line collected, ``solution.npz`` with the arrays of every answer."""
    check_entries(summary, "top level")
    for i, report in enumerate(answers):
        check_entries(report, f"answer {i}")
    assert isinstance(summary["referee_warnings"], list)
    assert summary["solution_file"] == "solution.npz"
    labels = summary["solution_labels"]
    assert labels and len(set(labels)) == len(labels)
    with np.load(Path(folder) / "solution.npz") as data:
        assert str(data["interpolation"]) == INTERPOLATION
        for label in labels:
            arrays = {name: data[f"{label}/{name}"] for name in ARRAYS}
            N = arrays["tau"].size
            assert N >= 3 and arrays["x"].shape[0] == N and arrays["u"].shape[0] == N and arrays["v"].shape == (N,)
            assert arrays["t"].shape == (N,) and arrays["y"].shape == arrays["target"].shape
            assert all(np.all(np.isfinite(a)) for a in arrays.values()), label


# ---------------------------------------------------------------------- the rule
def _entry(**fields) -> dict:
    base = {
        "cost_relative_error": 0.0,
        "cost_scaled_error": 0.0,
        "rms_drift": 0.0,
        "max_drift": 0.0,
        "rms_drift_relative": 0.0,
        "max_drift_relative": 0.0,
        "feedback_ratio": 0.0,
    }
    return {**base, **fields}


def test_a_near_zero_cost_is_judged_against_the_cost_scale_not_against_itself():
    # ex21's numbers: reported 2.1e-6, windowed 2.19e-6 (3.8 % of itself), cost scale 2.4.
    near_zero = {
        "resim_windowed": _entry(cost_relative_error=0.038, cost_scaled_error=3.3e-8),
        "resim_closed_loop": _entry(cost_relative_error=0.24, cost_scaled_error=2.1e-7),
    }
    assert faithfulness_warning(near_zero, "ex21", marionette=False) is None
    # The marionette keeps the faithful-marionette issue's relative cost (and metres).
    line = faithfulness_warning(near_zero, "puppet", marionette=True)
    assert line.startswith("puppet: warning:") and "windowed cost_relative_error 0.038 > 0.02" in line
    assert "closed_loop cost_relative_error 0.24 > 0.02" in line
    # A cost error that is a fair part of the scale is a miss for every system.
    large = {"resim_windowed": _entry(cost_relative_error=0.5, cost_scaled_error=0.05)}
    assert "windowed cost_scaled_error 0.05 > 0.02" in faithfulness_warning(large, marionette=False)


def test_drift_is_judged_relative_to_the_output_for_other_systems_and_in_metres_for_the_marionette():
    drifting = {"resim_windowed": _entry(rms_drift=0.3, max_drift=0.5, rms_drift_relative=0.02)}
    line = faithfulness_warning(drifting, marionette=False)
    assert line.count(";") == 0 and "windowed rms_drift_relative 0.02 > 0.01" in line
    assert "rms_drift 0.3" not in line  # output units are no metres
    assert "windowed rms_drift 0.3 > 0.001" in faithfulness_warning(drifting, marionette=True)
    # missing entries are skipped, a missing or non-finite value is a miss
    assert faithfulness_warning({}, marionette=False) is None
    broken = {"resim_closed_loop": _entry(rms_drift_relative=float("inf"))}
    assert "closed_loop rms_drift_relative inf > 0.05" in faithfulness_warning(broken, marionette=False)
    del broken["resim_closed_loop"]["feedback_ratio"]
    assert "closed_loop feedback_ratio n/a > 0.1" in faithfulness_warning(broken, marionette=False)
    # every field the bars name is one each entry carries
    fields = {field for _, field, _ in THRESHOLDS + RELATIVE_THRESHOLDS}
    assert fields <= set(_entry()) and all(key.startswith("resim_") for key, _, _ in RELATIVE_THRESHOLDS)


def _scalar_problem(offset=0.0, N=41, R_u=0.1, Q=2.0):
    """``x' = -x + u``, ``y = x`` tracking ``offset + sin 2 tau`` over 4 s."""
    system = FunctionSystem(
        1,
        1,
        1,
        f_fn=lambda x, u, t: -x + u,
        f_jac=lambda x, u, t: (np.array([[-1.0]]), np.array([[1.0]]), np.zeros(1)),
        C=np.array([[1.0]]),
        name="x' = -x + u",
    )
    system.f_symbolic = lambda x, u, t: -x + u
    reference = Reference.from_function(lambda t: offset + np.sin(2 * t), 4.0, 401)
    return TrackingProblem(
        system, reference, x0=np.array([offset]), Q=Q, R_u=R_u, R_v=0.1, num_knots=N, v_min=0.5, v_max=2.0
    )


@pytest.fixture(scope="module")
def scalar_answer():
    problem = _scalar_problem()
    solution = Transcription(problem).solve(solver="snopt")
    assert solution.success
    return problem, solution


def test_cost_scale_is_the_cost_of_the_best_constant_output_wherever_the_origin_is(scalar_answer):
    problem, solution = scalar_answer
    w = problem.quadrature_weights
    target = solution.target[:, 0]
    mean = w @ target / w.sum()
    assert cost_scale(problem, solution) == pytest.approx(2.0 * np.sum(w * (target - mean) ** 2), rel=1e-12)
    # Q int (r - mean r)^2 over 4 s, r = sin 2 tau: the reference's variation, whatever the answer
    integral, mean_integral = 2.0 - np.sin(16.0) / 8.0, (1.0 - np.cos(8.0)) / 2.0
    assert cost_scale(problem, solution) == pytest.approx(2.0 * (integral - mean_integral**2 / 4.0), rel=1e-3)
    shifted = _scalar_problem(offset=5.0)
    moved = Transcription(shifted).solve(solver="snopt")
    assert cost_scale(shifted, moved) == pytest.approx(cost_scale(problem, solution), rel=1e-9)
    raised = dataclasses.replace(solution, y=solution.y + 5.0)
    assert output_scale(problem, raised) == pytest.approx(output_scale(problem, solution), rel=1e-12)
    y = solution.y[:, 0]
    assert output_scale(problem, solution) == pytest.approx(np.sqrt(np.mean((y - y.mean()) ** 2)), rel=1e-12)


def test_the_scaled_cost_error_is_the_relative_error_where_the_cost_exceeds_the_scale(scalar_answer):
    problem, solution = scalar_answer
    report = referee_report(problem, solution)
    for key in ("resim_open_loop", "resim_windowed", "resim_closed_loop", "resim_closed_loop_perturbed"):
        entry = report[key]
        assert entry["cost_absolute_error"] == pytest.approx(abs(entry["cost"] - entry["reported_cost"]), rel=1e-12)
        denominator = max(entry["reported_cost"], report["cost_scale"])
        assert entry["cost_scaled_error"] == pytest.approx(entry["cost_absolute_error"] / denominator, rel=1e-12)
        assert entry["rms_drift_relative"] == pytest.approx(entry["rms_drift"] / report["output_scale"], rel=1e-12)
        if entry["reported_cost"] >= report["cost_scale"]:
            assert entry["cost_scaled_error"] == pytest.approx(entry["cost_relative_error"], rel=1e-12)
    # the perturbed start: 1 % of the state's largest magnitude, seeded, stated in the entry
    offset = np.asarray(report["resim_closed_loop_perturbed"]["start_offset"])
    assert np.abs(offset) == pytest.approx(0.01 * np.abs(solution.x).max(axis=0), rel=1e-12)
    again = referee_report(problem, solution, plant_checks=True)["resim_closed_loop_perturbed"]["start_offset"]
    assert again == offset.tolist()
    assert "resim_closed_loop_perturbed" not in referee_report(problem, solution, plant_checks=False)


def test_an_answer_on_too_few_knots_is_flagged_and_a_converged_one_passes():
    """The damped oscillator of tests/test_referee_resimulation.py on 9 and on 121 knots over 4 s."""
    system = DampedOscillator(omega0=2.0, zeta=0.2)
    reference = Reference.from_function(lambda t: np.sin(1.5 * t) * (1 - np.exp(-2 * t)), 4.0, 201)
    verdicts, printed = {}, io.StringIO()
    for N in (9, 121):
        problem = TrackingProblem(
            system, reference, x0=np.zeros(2), Q=1.0, R_u=1e-3, R_v=0.1, num_knots=N, v_min=0.5, v_max=2.0
        )
        solution = Transcription(problem).solve(solver="snopt")
        assert solution.success
        verdicts[N] = refereed(problem, solution, f"{N} knots", stream=printed)
    coarse, fine = verdicts[9], verdicts[121]
    assert coarse["resim_windowed"]["rms_drift_relative"] > 5 * 0.01  # measured 0.08
    assert coarse["faithfulness_warning"].startswith("9 knots: warning:")
    assert "windowed rms_drift_relative" in coarse["faithfulness_warning"]
    assert printed.getvalue() == coarse["faithfulness_warning"] + "\n"  # one line, the coarse answer's only
    assert fine["faithfulness_warning"] is None, fine["faithfulness_warning"]
    assert fine["resim_windowed"]["rms_drift_relative"] < 0.01 / 10
    assert fine["referee_seconds"] > 0


def test_the_servo_raises_a_regulariser_sized_input_weight_and_keeps_a_real_one(scalar_answer):
    problem, solution = scalar_answer
    u_rms = float(np.sqrt(np.mean(solution.u**2)))
    floor = 2.0 * (0.1 * output_scale(problem, solution) / u_rms) ** 2
    assert floor < 0.1
    np.testing.assert_array_equal(servo_input_weight(problem, solution), problem.R_u)  # R_u = 0.1 kept
    tiny = _scalar_problem(R_u=1e-8)
    answer = Transcription(tiny).solve(solver="snopt")
    u_rms = float(np.sqrt(np.mean(answer.u**2)))
    expected = 2.0 * (0.1 * output_scale(tiny, answer) / u_rms) ** 2
    assert servo_input_weight(tiny, answer)[0, 0] == pytest.approx(expected, rel=1e-9)
    report = referee_report(tiny, answer)
    assert report["lqr_input_weight"] == [[pytest.approx(expected, rel=1e-9)]]
    assert report["feedback_ratio"] < 0.1


def test_save_answers_writes_each_answer_under_its_label(tmp_path, scalar_answer):
    problem, solution = scalar_answer
    path = save_answers(tmp_path / "solution.npz", [solution, solution], ["a", "b"])
    with np.load(path) as data:
        assert str(data["interpolation"]) == INTERPOLATION
        np.testing.assert_array_equal(data["b/x"], solution.x)
        np.testing.assert_array_equal(data["a/t"], solution.w)
        assert float(data["a/cost"]) == solution.cost and "a/c" not in data


# ---------------------------------------------------------------------- the benchmark
def test_the_benchmark_referees_every_row_after_its_timed_solves(tmp_path, monkeypatch, capsys):
    from benchmarks import core

    real_referee, real_bench = core.refereed, core._bench_one
    events = []

    def logged_referee(*args, **kwargs):
        events.append("referee")
        return real_referee(*args, **kwargs)

    def logged_bench(*args, **kwargs):
        events.append("solve")
        return real_bench(*args, **kwargs)

    # The order of events, not a clock, shows that no referee work falls inside the timed solves.
    monkeypatch.setattr(core, "refereed", logged_referee)
    monkeypatch.setattr(core, "_bench_one", logged_bench)
    config = core.CoreBenchConfig(ns=(40,), solvers=("snopt", "gauss_newton"), descent_time_limit=5.0)
    summary = core.run(config, tmp_path / "core")
    rows = summary["rows"]
    assert events == ["solve", "solve", "referee", "referee"]
    for row in rows:
        assert row["referee_seconds"] > 0 and row["answer_label"] == f"N40_{row['solver']}"
    check_refereed(summary, tmp_path / "core", rows)
    assert summary["referee_answer"] == "N40_snopt"
    # 40 knots over the 20 s chirp (h = 0.5 s at up to 2 rad/s) is too coarse: the referee says so
    assert all("windowed rms_drift_relative" in (row["faithfulness_warning"] or "") for row in rows)
    out = capsys.readouterr()
    assert "the referee (after the timed solves" in out.out and out.err.count("warning:") == 2
    assert core.run(core.CoreBenchConfig(ns=(40,), solvers=("snopt",), referee=False), tmp_path / "none")
    assert not (tmp_path / "none" / "solution.npz").exists()
    # an answer the referee refuses (a failed solve's non-finite states) is reported in its row, not raised

    def refusing(*args, **kwargs):
        raise InputError("x must be finite")

    monkeypatch.setattr(core, "refereed", refusing)
    refused = core.run(core.CoreBenchConfig(ns=(40,), solvers=("snopt",)), tmp_path / "refused")
    assert refused["rows"][0]["referee_error"] == "x must be finite" and "resim_windowed" not in refused
