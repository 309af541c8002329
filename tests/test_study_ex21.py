"""Example 2.1 (`--quick`): the warp found through the signal generator is w*(tau) = tau^2 / 2 pi."""

import json

import pytest
from test_referee_in_studies import check_refereed

from studies import ex21
from workbench.errors import InputError


def test_quick_run_recovers_the_warp(tmp_path):
    """The default solver (DP + projected Newton on 2001 reference and 4001 signal samples) meets the issue's
    target, max |w - w*| <= 1e-3 (5.4e-4 measured, at tau = 2 pi, where w(T) is free and the R_v term alone
    holds it)."""
    out = tmp_path / "ex21"
    assert ex21.main(["--quick", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["solver"] == "dp" and summary["nonparametric"]["converged"]
    assert summary["max_abs_warp_error"] < 1e-3
    assert (out / "ex21.png").stat().st_size > 1000
    assert json.loads((out / "manifest.json").read_text())["study"] == "ex21"
    # The polynomial family (26) contains w*; the bias comes from v_min = 1e-4 at tau = 0.
    assert summary["polynomial"]["max_abs_warp_error"] < 1e-3
    assert summary["nonparametric"]["success"]
    assert summary["fonc_residual"] < 1e-3
    assert summary["settings"]["knots"] == 121
    # The referee (issue 15): both answers, solution.npz.  The cost is near zero (2.1e-6), so the
    # re-simulations' relative cost errors are large (open loop 8 % for the DP answer carried to 121 knots,
    # 24 % for the transcription's) and mean nothing: judged against the cost scale (2.4) they are 2e-7,
    # and the answer draws no warning.
    check_refereed(summary, out, [summary["polynomial"]])
    assert summary["solution_labels"] == ["nonparametric", "polynomial"]
    assert summary["cost"] < 1e-5 and summary["resim_open_loop"]["cost_relative_error"] > 0.01
    assert summary["resim_open_loop"]["cost_scaled_error"] < 1e-5 and summary["faithfulness_warning"] is None
    assert summary["feedback_ratio"] == 0.0 and "no inputs" in summary["resim_closed_loop"]["note"]
    assert summary["resim_windowed"]["rms_drift_relative"] < 1e-3


def test_the_transcription_stays_selectable(tmp_path):
    """``--solver transcription``: IPOPT then SNOPT on 121 knots (quick); the warp is weakly determined only at
    the peaks of sin (the tracking error is quartic there): 1e-2 at 121 knots, 1e-3 at the default 401."""
    out = tmp_path / "ex21"
    assert ex21.main(["--quick", "--solver", "transcription", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["solver"] == "transcription" and summary["nonparametric"]["success"]
    assert summary["max_abs_warp_error"] < 1e-2 and summary["fonc_residual"] < 1e-3


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--knots", "0"], "--knots must be >= 3 (got 0)"),  # issue 12: 0 silently became the default 121
        (["--knots", "2"], "--knots must be >= 3 (got 2)"),
        (["--knots", "abc"], "--knots"),
        (["--R_v", "-1"], "--R-v must be >= 0"),
        (["--R-v", "nan"], "--R-v"),
        (["--v-min", "0"], "--v-min must be > 0"),
        (["--tolerance=-1e-9"], "--tolerance must be > 0"),  # "--tolerance -1e-9": argparse takes it for an option
        (["--reference-samples", "1"], "--reference-samples must be >= 2"),
        (["--solver", "snopt"], "--solver"),  # dp or transcription (IPOPT, then SNOPT)
    ],
)
def test_a_bad_option_is_one_line_naming_it_and_exit_status_2(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert ex21.main(["--quick", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("ex21: error:"), err
    assert not out.exists() and not any(p.name.startswith(".never") for p in tmp_path.iterdir())


def test_an_out_folder_holding_a_users_file_is_refused_before_any_solve(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert ex21.main(["--quick", "--out", str(mine)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and err.count("\n") == 1
    assert [p.name for p in mine.iterdir()] == ["notes.txt"] and (mine / "notes.txt").read_text() == "keep"


def test_run_checks_a_config_built_in_python_too(tmp_path):
    with pytest.raises(InputError, match="--knots must be >= 3"):
        ex21.run(ex21.Ex21Config(knots=0), tmp_path / "never")
    assert not (tmp_path / "never").exists()


def test_help_lists_every_setting_with_its_default(capsys):
    assert ex21.main(["--help"]) == 0
    shown = " ".join(capsys.readouterr().out.split())  # argparse wraps the help lines
    for flag, default in (
        ("--knots", "401"),
        ("--R-v", "1e-06"),
        ("--v-min", "0.0001"),
        ("--tolerance", "1e-10"),
        ("--reference-samples", "2001"),
    ):
        assert flag in shown and f"default: {default}" in shown, flag
