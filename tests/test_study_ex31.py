"""The ex31 study (--quick): recovers a known affine map within the issue's 1e-3, writes its figure and summary."""

import json

import numpy as np
import pytest
from test_referee_in_studies import check_refereed

from studies.ex31 import Ex31Config, main, run, true_map
from workbench.errors import InputError
from workbench.study.cli import build_parser, config_from_args
from workbench.warps.affine import AffineWarp

#: the issue's bar: "ex31 recovers the map within 1e-3"
TARGET = 1e-3


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ex31") / "run"
    assert main(["--out", str(out), "--quick"]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_writes_outputs_and_recovers_the_map(quick_run):
    out, s = quick_run
    assert {"summary.json", "ex31_recovery.png"} <= {p.name for p in out.iterdir()}
    assert s["max_abs_M_error"] <= TARGET
    assert s["max_abs_z_error"] <= TARGET
    assert all(s["checks"].values())
    M_true, z_true = true_map(Ex31Config())
    # the summary's errors are what its matrices say
    assert s["max_abs_M_error"] == pytest.approx(np.abs(np.array(s["M"]) - M_true).max(), rel=1e-12)
    assert s["max_abs_z_error"] == pytest.approx(np.abs(np.array(s["z"]) - z_true).max(), rel=1e-12)
    assert s["bijectivity"]["bijective"] and s["bijectivity"]["min_volume_ratio"] > 0


def test_the_answer_is_refereed_and_written(quick_run):
    out, s = quick_run
    check_refereed(s, out)
    assert s["solution_labels"] == ["fixed_input"]
    with np.load(out / "solution.npz") as data:
        M, z = AffineWarp(2).split(data["fixed_input/c"])
    np.testing.assert_allclose(M, s["M"], rtol=1e-12)
    np.testing.assert_allclose(z, s["z"], rtol=1e-12)
    # The input is pinned to u0: no feedback acts, the closed loop is the open loop.
    assert s["feedback_ratio"] == 0.0 and "pinned" in s["resim_closed_loop"]["note"]
    assert s["resim_closed_loop"]["rms_drift"] == pytest.approx(s["resim_open_loop"]["rms_drift"], rel=1e-9)
    # The reported cost is ~1e-7 (the map is exact): its relative errors are large, its scaled ones tiny.
    assert s["resim_windowed"]["cost_relative_error"] > 1e-2 > 1e-6 > s["resim_windowed"]["cost_scaled_error"]
    assert s["faithfulness_warning"] is None


def test_error_left_is_the_discretisation(quick_run):
    """The map error is of the order of the trapezoid error in y (both O(h^2)), not of the tiny regulariser."""
    _, s = quick_run
    assert s["max_abs_M_error"] < 10 * s["max_abs_y_discretisation_error"]
    assert s["max_abs_y_discretisation_error"] > 0


def test_finer_grid_recovers_better(tmp_path, quick_run):
    """Halving h cuts the error about 4x (second order): from 201 to 401 knots at least 3x.

    At 201 knots the error (~1.2e-3) is above the bar, so that run's own check is relaxed.
    """
    _, quick = quick_run
    coarse = run(Ex31Config(knots=201, contrast=False, target_error=1.0), tmp_path / "coarse")
    assert coarse["max_abs_M_error"] > 3 * quick["max_abs_M_error"]


def error_lines(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if not line.startswith("INFO:drake:")]


def test_solver_failure_exits_2_with_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys):
    """One major iteration cannot solve the problem: exit 2 with the solver's message, no folder."""
    import studies.ex31 as ex31

    monkeypatch.setattr(
        ex31.Ex31Config, "quick", classmethod(lambda cls: cls(knots=51, contrast=False, max_iterations=1))
    )
    out = tmp_path / "failed"
    assert main(["--out", str(out), "--quick"]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("ex31: error: the fixed-input problem did not solve")
    assert not out.exists()


@pytest.mark.parametrize(
    "argv, named",
    [
        (["--num-knots", "1"], "--knots"),  # the case (was AttributeError: 'list' object has no attribute 'T')
        (["--knots", "2"], "--knots"),
        (["--knots", "0"], "--knots"),
        (["--num-knots", "abc"], "--knots"),
        (["--contrast-knots", "2"], "--contrast-knots"),
        (["--scale", "1", "0"], "--scale"),
        (["--x0", "1"], "--x0"),
        (["--shift", "nan", "0"], "--shift"),
        (["--duration", "-1"], "--duration"),
        (["--solver", "gurobi"], "--solver"),
        (["--target-error", "0"], "--target-error"),
    ],
)
def test_a_bad_option_exits_2_with_one_line_naming_it(tmp_path, capsys, argv, named):
    out = tmp_path / "never"
    assert main(["--quick", "--out", str(out), *argv]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("ex31: error:") and named in lines[0]
    assert not out.exists()


def test_num_knots_is_an_alias_of_knots():
    parser = build_parser(Ex31Config, "ex31")
    assert config_from_args(Ex31Config, parser.parse_args(["--out", "x", "--num-knots", "51"])).knots == 51
    assert config_from_args(Ex31Config, parser.parse_args(["--out", "x", "--knots", "51"])).knots == 51


def test_three_knots_the_least_a_transcription_takes_runs(tmp_path):
    """3 knots solve (the map is far off, so the bar is lifted); 2 are refused up front."""
    summary = run(Ex31Config(knots=3, contrast=False, target_error=1e3), tmp_path / "three")
    assert summary["solution"]["success"] and summary["config"]["knots"] == 3
    with pytest.raises(InputError, match="--knots must be >= 3"):
        run(Ex31Config(knots=2), tmp_path / "two")
    assert not (tmp_path / "two").exists()


def test_out_is_required(capsys):
    assert main(["--quick"]) == 2
    assert "--out" in capsys.readouterr().err
