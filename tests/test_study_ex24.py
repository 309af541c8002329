"""Example 2.4 study: b-spline warps approach the nonparametric optimum from above as K grows."""

import json

import pytest
from test_referee_in_studies import check_refereed

from studies import ex24

# The K = 4, 8, 16, 32 spaces are not nested, and the b-spline w is integrated exactly where the
# nonparametric one uses the trapezoid rule: allow 1e-3 of the cost (measured steps are >= 2.5e-3).
RELATIVE_TOLERANCE = 1e-3


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ex24") / "run"
    assert ex24.main(["--quick", "--out", str(out)]) == 0
    assert (out / "ex24_cost.png").stat().st_size > 0
    return out, json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def summary(quick_run):
    return quick_run[1]


def test_every_answer_is_refereed_and_written(quick_run):
    out, summary = quick_run
    check_refereed(summary, out, summary["rows"])
    assert summary["solution_labels"] == ["nonparametric", "K4", "K8", "K16", "K32"]
    assert [row["answer_label"] for row in summary["rows"]] == summary["solution_labels"][1:]
    # the damped oscillator is stable, and the answers need little feedback
    assert summary["growth_rate"] < 0 and summary["feedback_ratio"] < 0.05


def test_cost_non_increasing_in_K(summary):
    rows = summary["rows"]
    assert [r["K"] for r in rows] == [4, 8, 16, 32]
    for coarse, fine in zip(rows, rows[1:]):
        assert fine["cost"] <= coarse["cost"] * (1 + RELATIVE_TOLERANCE)


def test_b_spline_never_beats_nonparametric(summary):
    J = summary["nonparametric_cost"]
    for row in summary["rows"]:
        assert row["cost"] >= J * (1 - RELATIVE_TOLERANCE)
        assert row["solve_seconds"] > 0


def test_warping_pays_on_this_problem(summary):
    # The identity warp (the initial guess, zero input) is far worse than the optimum.
    assert summary["nonparametric_cost"] < 0.9 * summary["identity_warp_cost"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--knots", "2"], "--knots must be >= 3 (got 2)"),
        (["--num-knots", "0"], "--knots must be >= 3 (got 0)"),  # the old spelling is kept as an alias
        (["--Ks", "4", "1"], "--Ks must be >= 2 (got 1)"),
        (["--duration", "0"], "--duration must be > 0 s"),
        (["--omega-a", "-0.6"], "--omega-a must be > 0 rad/s"),
        (["--omega-b", "0"], "--omega-b must be > 0 rad/s"),
        (["--zeta", "-1"], "--zeta must be >= 0"),
        (["--R_u", "-1"], "--R-u must be >= 0"),
        (["--u-bound", "0"], "--u-bound must be > 0 N"),
        (["--v-max", "0.01"], "--v-max must be > 0.05"),
        (["--solver", "newton"], "--solver"),
        (["--tolerance", "nan"], "--tolerance"),
    ],
)
def test_a_bad_option_is_one_line_naming_it_and_exit_status_2(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert ex24.main(["--quick", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("ex24: error:"), err
    assert not out.exists()


def test_the_old_knots_spelling_still_sets_the_knots():
    from workbench.study.cli import build_parser, config_from_args

    args = build_parser(ex24.Ex24Config, "ex24").parse_args(["--out", "x", "--num-knots", "51"])
    assert config_from_args(ex24.Ex24Config, args).knots == 51


def test_an_out_folder_holding_a_users_file_is_refused_before_any_solve(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert ex24.main(["--quick", "--out", str(mine)]) == 2
    assert "--out" in capsys.readouterr().err
    assert [p.name for p in mine.iterdir()] == ["notes.txt"] and (mine / "notes.txt").read_text() == "keep"


def test_run_checks_a_config_built_in_python_too(tmp_path):
    from workbench.errors import InputError

    with pytest.raises(InputError, match="--Ks"):
        ex24.run(ex24.Ex24Config(Ks=(1,)), tmp_path / "never", progress=None)
    assert not (tmp_path / "never").exists()


def test_help_lists_every_setting_with_its_default(capsys):
    assert ex24.main(["--help"]) == 0
    shown = " ".join(capsys.readouterr().out.split())  # argparse wraps the help lines
    for flag, default in (
        ("--Ks", "4 8 16 32"),
        ("--knots", "201"),
        ("--duration", "20"),
        ("--omega-a", "0.6"),
        ("--omega-b", "2"),
        ("--omega0", "1"),
        ("--zeta", "0.3"),
        ("--Q", "1"),
        ("--R-u", "0.1"),
        ("--R-v", "0.5"),
        ("--u-bound", "1"),
        ("--v-max", "3"),
        ("--solver", "ipopt"),
        ("--tolerance", "1e-07"),
        ("--max-iterations", "1000"),
    ):
        assert flag in shown and f"default: {default}" in shown, flag
    assert "--num-knots" in shown and "{snopt,ipopt,gauss_newton}" in shown
