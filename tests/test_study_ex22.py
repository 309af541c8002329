"""Example 2.2 study: the numerically optimal linear warp matches the derived closed form, not the paper's."""

import json
import math

import numpy as np
import pytest
from test_referee_in_studies import check_refereed

from studies import ex22
from workbench.errors import InputError

# The trapezoid (Tustin) correction is exact in steady state; what is left is the 1/T effect of the
# initial transient and of the free end, measured at 1.7e-4 for zeta=0.3 over 10 periods.
TRAPEZOID_TOLERANCE = 1e-3
# At 20 knots per period the trapezoid rule shifts the optimum by tan(pi/20)/(pi/20) - 1 = 0.83 %.
CONTINUOUS_TOLERANCE = 0.015


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ex22") / "run"
    assert ex22.main(["--quick", "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_every_answer_is_refereed_and_written(quick_run):
    out, summary = quick_run
    check_refereed(summary, out, summary["rows"])
    assert summary["solution_labels"] == [row["answer_label"] for row in summary["rows"]]
    assert summary["referee_answer"] in summary["solution_labels"]
    # 20 knots per period resolve the oscillation: faithful in windows and under feedback
    assert all(row["faithfulness_warning"] is None for row in summary["rows"])
    assert summary["resim_closed_loop"]["feedback_ratio"] < 0.05


def test_derived_closed_form_maximises_the_transfer_function_gain():
    for zeta in (0.1, 0.3, 0.5):
        xi = np.linspace(0.5, 3.0, 200001)
        w = 1.0 / xi
        gain_inverse = (1 - w**2) ** 2 + 4 * zeta**2 * w**2
        best = xi[np.argmin(gain_inverse)]
        # The grid step is 1.25e-5; the argmin is within one step of the closed form.
        assert best == pytest.approx(ex22.xi_closed_form_derived(zeta, 1.0, 1.0), abs=2e-5)


def test_joint_optimum_over_amplitude_keeps_the_same_xi():
    """min_a of (11) is monotone in |h|^-2, so the joint (a, xi) optimum is the |h| maximiser."""
    xi = np.linspace(0.8, 2.0, 120001)
    cost = [ex22.steady_state_cost(x, 0.3, 1.0, 1.0, Q=2.0, R_u=0.5) for x in xi]
    assert xi[int(np.argmin(cost))] == pytest.approx(ex22.xi_closed_form_derived(0.3, 1.0, 1.0), abs=2e-5)


def test_trapezoid_correction_vanishes_with_the_knot_spacing():
    exact = ex22.xi_closed_form_derived(0.3, 1.0, 1.0)
    assert ex22.xi_closed_form_trapezoid(0.3, 1.0, 1.0, 1e-4) == pytest.approx(exact, rel=1e-8)
    # tan(x)/x - 1 = x^2/3 + 2 x^4/15 + ... = 0.00831 at x = omega_r h / 2 = pi/20.
    assert ex22.xi_closed_form_trapezoid(0.3, 1.0, 1.0, 2 * math.pi / 20) / exact - 1 == pytest.approx(
        0.00831, abs=1e-5
    )


def test_closed_form_rejects_overdamped_zeta():
    with pytest.raises(ex22.InputError, match="zeta"):
        ex22.xi_closed_form_derived(0.8, 1.0, 1.0)


def test_numeric_xi_matches_derived_not_paper(quick_run):
    out, summary = quick_run
    assert (out / "ex22_xi.png").stat().st_size > 0
    rows = summary["rows"]
    assert {r["zeta"] for r in rows} == {0.3}
    for row in rows:
        assert set(row) >= {"zeta", "omega0", "omega_r", "xi", "xi_closed_form_paper", "xi_closed_form_derived"}
        assert abs(row["xi"] / row["xi_closed_form_trapezoid"] - 1) < TRAPEZOID_TOLERANCE
        assert abs(row["xi"] / row["xi_closed_form_derived"] - 1) < CONTINUOUS_TOLERANCE
        # The paper's form is 5.4 % below the derived one at zeta = 0.3: clearly farther away.
        assert abs(row["xi"] / row["xi_closed_form_paper"] - 1) > 4 * abs(row["xi"] / row["xi_closed_form_derived"] - 1)
    assert summary["matches"] == "derived"
    assert summary["solve_seconds"] > 0


def test_solver_failure_is_one_line_with_exit_status_2_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(
        ex22.Ex22Config,
        "quick",
        classmethod(
            lambda cls: cls(
                zetas=(0.3,), omega_rs=(1.0,), periods=10, knots_per_period=20, max_iterations=1, horizon_periods=None
            )
        ),
    )
    out = tmp_path / "run"
    assert ex22.main(["--quick", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ex22: error: snopt failed for zeta=0.3") and err.count("\n") == 1
    assert not out.exists() and not any(p.name.startswith(".run") for p in tmp_path.iterdir())


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--zetas", "0.8"], "--zetas must be < 0.707107 (got 0.8)"),  # no peak of |h|: no closed form
        (["--zetas", "0.3", "-0.1"], "--zetas must be >= 0 (got -0.1)"),
        (["--omega-rs", "0"], "--omega-rs must be > 0 rad/s"),
        (["--omega0", "-1"], "--omega0 must be > 0 rad/s"),
        (["--periods", "0"], "--periods must be >= 1"),
        (["--knots-per-period", "2"], "--knots-per-period must be >= 3"),
        (["--Q", "0"], "--Q must be > 0"),
        (["--R_u", "nan"], "--R-u"),
        (["--x0", "1", "0", "0"], "--x0 must be 2 numbers"),
        (["--solver", "newton"], "--solver"),
        (["--tolerance", "0"], "--tolerance must be > 0"),
        (["--max-iterations", "0"], "--max-iterations must be >= 1"),
        (["--horizon-periods", "10", "0"], "--horizon-periods must be >= 1"),
        (["--periods", "ten"], "--periods"),
    ],
)
def test_a_bad_option_is_one_line_naming_it_and_exit_status_2(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert ex22.main(["--quick", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("ex22: error:"), err
    assert not out.exists()


def test_an_out_folder_holding_a_users_file_is_refused_before_any_solve(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert ex22.main(["--quick", "--out", str(mine)]) == 2
    assert "--out" in capsys.readouterr().err
    assert [p.name for p in mine.iterdir()] == ["notes.txt"] and (mine / "notes.txt").read_text() == "keep"


def test_run_checks_a_config_built_in_python_too(tmp_path):
    with pytest.raises(InputError, match="--zetas"):
        ex22.run(ex22.Ex22Config(zetas=(0.8,)), tmp_path / "never", progress=None)
    assert not (tmp_path / "never").exists()


def test_help_lists_every_setting_with_its_default(capsys):
    assert ex22.main(["--help"]) == 0
    shown = " ".join(capsys.readouterr().out.split())  # argparse wraps the help lines
    for flag, default in (
        ("--zetas", "0.1 0.3 0.5"),
        ("--omega-rs", "0.5 1 2"),
        ("--omega0", "1"),
        ("--periods", "20"),
        ("--knots-per-period", "20"),
        ("--Q", "1"),
        ("--R-u", "1"),
        ("--x0", "1 0"),
        ("--solver", "snopt"),
        ("--tolerance", "1e-08"),
        ("--max-iterations", "500"),
        ("--horizon-periods", "10 20 40"),
    ):
        assert flag in shown and f"default: {default}" in shown, flag
    assert "{snopt,ipopt,gauss_newton}" in shown
