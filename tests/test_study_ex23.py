"""Example 2.3 study: the warped signal generator and discrete DTW align two signals alike."""

import json

import numpy as np
import pytest
from test_referee_in_studies import check_refereed

from studies import ex23

# DTW's staircase path departs from the true distortion by ~2 samples (measured 2.0 at 100 samples),
# so the two alignments can disagree by about that much; 3 samples leaves room for the noise.
DISAGREEMENT_TOLERANCE_SAMPLES = 3.0
# The continuous warp recovers the true distortion phi to within a sample (measured 0.66).
TRUTH_TOLERANCE_SAMPLES = 1.0


def test_dtw_integral_cost_by_hand():
    y = np.array([0.0, 1.0, 2.0])
    r = np.array([0.0, 2.0, 2.0])
    path = np.array([[0, 0], [1, 1], [2, 1], [2, 2]])
    weights = np.array([0.5, 1.0, 0.5])
    # j=1 holds two pairs, (1-2)^2 and (2-2)^2, sharing weight 1: 0.5*1 + 0.5*0.
    assert ex23.dtw_integral_cost(y, r, path, weights) == pytest.approx(0.5)


def test_alignment_disagreement_is_distance_to_matched_interval():
    path = np.array([[0, 0], [1, 1], [2, 1], [3, 2]])
    indices = np.array([0.0, 2.5, 1.0])
    assert ex23.alignment_disagreement(path, indices).tolist() == [0.0, 0.5, 2.0]


def test_bad_distortion_is_rejected():
    with pytest.raises(ex23.InputError, match="beta"):
        ex23.make_signals(ex23.Ex23Config(beta=1.2))


def test_quick_study_alignments_agree(tmp_path):
    out = tmp_path / "run"
    assert ex23.main(["--quick", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "ex23_alignment.png").stat().st_size > 0
    N = summary["config"]["samples"]
    assert len(summary["warp_alignment_indices"]) == N
    path = np.array(summary["dtw_alignment"])
    assert path[0].tolist() == [0, 0] and path[-1].tolist() == [N - 1, N - 1]
    assert summary["max_alignment_disagreement_samples"] <= DISAGREEMENT_TOLERANCE_SAMPLES
    assert summary["max_warp_error_vs_truth_samples"] <= TRUTH_TOLERANCE_SAMPLES
    # Both distances are integrals of squared error over reference time; a good alignment leaves
    # no more than the noise (the warp may absorb some of it, hence below, not equal).
    assert 0 < summary["warp_tracking_cost"] <= summary["noise_energy"]
    assert summary["dtw_cost_integral"] > 0
    assert summary["dtw_cost_path_sum"] == pytest.approx(summary["dtw_distance"] ** 2 * summary["dt_seconds"])
    # The referee: the signal generator has no input (the closed loop is the open loop); solution.npz.
    check_refereed(summary, out)
    assert summary["solution_labels"] == ["warp"] and summary["feedback_ratio"] == 0.0
    assert summary["faithfulness_warning"] is None


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--beta", "1.2"], "--beta must be < 1 (got 1.2)"),  # phi would not be increasing
        (["--beta", "-0.1"], "--beta must be >= 0"),
        (["--samples", "5"], "--samples must be >= 10 (got 5)"),
        (["--duration", "0"], "--duration must be > 0 s"),
        (["--noise", "-1"], "--noise must be >= 0"),
        (["--seed", "-1"], "--seed must be >= 0"),
        (["--R_v", "inf"], "--R-v"),
        (["--v-min", "0"], "--v-min must be > 0"),
        (["--solver", "newton"], "--solver"),
        (["--max-iterations", "0"], "--max-iterations must be >= 1"),
        (["--samples", "1.5"], "--samples"),
    ],
)
def test_a_bad_option_is_one_line_naming_it_and_exit_status_2(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert ex23.main(["--quick", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("ex23: error:"), err
    assert not out.exists()


def test_an_out_folder_holding_a_users_file_is_refused_before_any_solve(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert ex23.main(["--quick", "--out", str(mine)]) == 2
    assert "--out" in capsys.readouterr().err
    assert [p.name for p in mine.iterdir()] == ["notes.txt"] and (mine / "notes.txt").read_text() == "keep"


def test_run_checks_a_config_built_in_python_too(tmp_path):
    with pytest.raises(ex23.InputError, match="--beta"):
        ex23.run(ex23.Ex23Config(beta=1.2), tmp_path / "never")
    assert not (tmp_path / "never").exists()


def test_help_lists_every_setting_with_its_default(capsys):
    assert ex23.main(["--help"]) == 0
    shown = " ".join(capsys.readouterr().out.split())  # argparse wraps the help lines
    for flag, default in (
        ("--samples", "200"),
        ("--duration", "12.5664"),
        ("--a2", "0.4"),
        ("--omega2", "2.7"),
        ("--beta", "0.4"),
        ("--noise", "0.02"),
        ("--seed", "0"),
        ("--R-v", "0.001"),
        ("--v-min", "0.05"),
        ("--solver", "ipopt"),
        ("--tolerance", "1e-08"),
        ("--max-iterations", "1000"),
    ):
        assert flag in shown and f"default: {default}" in shown, flag
    assert "{snopt,ipopt,gauss_newton}" in shown
