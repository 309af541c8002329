"""The fig2 study (--quick): writes its figures and summary; each kind of warping lowers the cost; the warp stays bijective."""

import json

import pytest
from test_referee_in_studies import check_refereed

from studies.fig2 import COMMON_TERMS, Fig2Config, main, run
from workbench.errors import InputError

#: "Lowers" means by more than the study's own min_relative_decrease (0.1 %), far above
#: the solvers' 1e-6 optimality tolerance, so a tie cannot pass as an improvement.
MIN_DECREASE = Fig2Config.min_relative_decrease


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig2") / "run"
    assert main(["--out", str(out), "--quick"]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_writes_figures_and_keys(quick_run):
    out, summary = quick_run
    assert {"summary.json", "fig2_signals.png", "fig2_plane.png", "solutions.npz"} <= {p.name for p in out.iterdir()}
    for key in (
        "cost_no_warp",
        "cost_time_warp",
        "cost_time_and_output_warp",
        "bijective",
        "bijectivity",
        "xi_time_warp",
        "solve_seconds",
    ):
        assert key in summary
    assert all(summary["checks"].values())


def test_every_answer_is_refereed_and_written(quick_run):
    out, summary = quick_run
    names = ["no_warp", "time_warp", "time_and_output_warp"]
    check_refereed(summary, out, [summary["solutions"][name] for name in names])
    assert summary["solution_labels"] == names and summary["referee_answer"] == "time_and_output_warp"
    assert summary["resim_windowed"] == summary["solutions"]["time_and_output_warp"]["resim_windowed"]
    # The pendulum's answers are faithful in 0.5 s windows (measured 0.2-0.6 % of the output's variation)
    # and under feedback; unwarped it is the most unstable (growth 0.56 /s) and drifts by 73 % open loop.
    for name in names:
        assert summary["solutions"][name]["faithfulness_warning"] is None, name
    no_warp = summary["solutions"]["no_warp"]
    assert no_warp["growth_rate"] > summary["growth_rate"] > 0
    assert no_warp["resim_open_loop"]["rms_drift_relative"] > 10 * no_warp["resim_windowed"]["rms_drift_relative"]


def test_each_warping_lowers_the_cost(quick_run):
    _, s = quick_run
    assert s["cost_time_warp"] < (1 - MIN_DECREASE) * s["cost_no_warp"]
    assert s["cost_time_and_output_warp"] < (1 - MIN_DECREASE) * s["cost_time_warp"]
    # also on the footing without the output-warp regulariser (which is >= 0)
    common = {k: v["cost_without_output_regulariser"] for k, v in s["solutions"].items()}
    assert common["time_and_output_warp"] <= s["cost_time_and_output_warp"]
    assert s["solutions"]["no_warp"]["cost_terms"]["output_warp"] == 0.0
    assert set(COMMON_TERMS) < set(s["solutions"]["no_warp"]["cost_terms"])


def test_no_warp_is_the_identity_and_warp_is_bijective(quick_run):
    _, s = quick_run
    # xi pinned by an equality constraint; the solver's feasibility tolerance is 1e-6
    assert s["xi_no_warp"] == pytest.approx(1.0, abs=1e-6)
    assert s["xi_time_warp"] != pytest.approx(1.0, abs=0.05)
    assert s["bijective"] is True
    assert s["bijectivity"]["num_flipped"] == 0 and s["bijectivity"]["num_collapsed"] == 0
    assert s["bijectivity"]["min_volume_ratio"] > 0
    for record in s["solutions"].values():
        assert record["success"] and record["max_constraint_violation"] < 1e-5


def error_lines(capsys) -> list[str]:
    return [line for line in capsys.readouterr().err.splitlines() if not line.startswith("INFO:drake:")]


def test_solver_failure_exits_2_with_one_line_and_writes_nothing(tmp_path, monkeypatch, capsys):
    """An iteration limit of 1 cannot solve the no-warp problem: exit 2 with the message, no folder."""
    import studies.fig2 as fig2

    monkeypatch.setattr(fig2.Fig2Config, "quick", classmethod(lambda cls: cls(knots=21, max_iterations=1)))
    out = tmp_path / "failed"
    assert main(["--out", str(out), "--quick"]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("fig2: error: the no-warp problem did not solve")
    assert not out.exists()


@pytest.mark.parametrize(
    "argv, named",
    [
        (["--knots", "2"], "--knots"),  # a transcription needs 3 knots
        (["--knots", "many"], "--knots"),
        (["--v-min", "1.5"], "--v-min"),  # the no-warp program pins xi = 1 inside [v_min, v_max]
        (["--v-min", "3", "--v-max", "2"], "--v-max"),
        (["--vdp-x0", "1", "2", "3"], "--vdp-x0"),
        (["--solver", "gurobi"], "--solver"),
        (["--tolerance", "nan"], "--tolerance"),
        (["--R_v", "-1"], "--R-v"),
        (["--duration", "0"], "--duration"),
        (["--min-relative-decrease", "1"], "--min-relative-decrease"),
    ],
)
def test_a_bad_option_exits_2_with_one_line_naming_it(tmp_path, capsys, argv, named):
    out = tmp_path / "never"
    assert main(["--quick", "--out", str(out), *argv]) == 2
    lines = error_lines(capsys)
    assert len(lines) == 1 and lines[0].startswith("fig2: error:") and named in lines[0]
    assert not out.exists()


def test_out_is_required(capsys):
    assert main(["--quick"]) == 2
    assert "--out" in capsys.readouterr().err


def test_run_checks_a_config_built_in_python(tmp_path):
    with pytest.raises(InputError, match="--knots must be >= 3"):
        run(Fig2Config(knots=1), tmp_path / "never")
    assert not (tmp_path / "never").exists()
