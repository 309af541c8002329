"""The main study, `--quick`: it must lower the cost, keep the warps valid and write every output."""

import json

import numpy as np
import pytest

from studies import puppet

# The quick run's starts stop at 60 major iterations; the best must have lowered the cost by this factor at least
# (measured: 5.8 -> 2.4 on the built-in dancer), so that a regression that stops descending is caught.
COST_REDUCTION = 0.8


def run_quick(tmp_path, *extra):
    out = tmp_path / "puppet"
    assert puppet.main(["--quick", "--out", str(out), *extra]) == 0
    return out, json.loads((out / "summary.json").read_text())


def check_outputs(out, summary):
    for name in ("fig6.png", "fig7.png", "fig8.png", "puppet.html", "summary.json"):
        assert (out / name).is_file() and (out / name).stat().st_size > 1000, name
    html = (out / "puppet.html").read_text()
    assert '<script src="http' not in html  # self-contained: plays offline
    starts = summary["starts"]
    assert len(starts) == 3  # two random sinusoid starts and the DTW warm start
    best = starts[summary["best_start"]]
    solved = [s for s in starts if s.get("final_cost") is not None]
    assert len(solved) >= 2, [s["message"] for s in starts]  # a failed start is reported, the others go on
    assert best["final_cost"] < COST_REDUCTION * min(s["initial_cost"] for s in solved)
    assert summary["time_warp_strictly_increasing"]
    assert summary["affine_map_nonsingular"]
    assert abs(np.linalg.det(np.array(best["M"]))) > 0.1
    assert summary["tracking_error"]["rms"] >= 0 and "worst_point" in summary["tracking_error"]
    for key in ("initial_cost", "final_cost", "cost_terms", "iterations", "seconds", "status", "M", "z"):
        assert key in best
    return html


def test_quick_run_on_the_builtin_dancer_is_reproducible(tmp_path):
    out, summary = run_quick(tmp_path)
    check_outputs(out, summary)
    again_out, again = run_quick(tmp_path / "again")
    # Same seed, same machine: the solver is deterministic, so the numbers agree exactly.
    assert [s["final_cost"] for s in again["starts"]] == [s["final_cost"] for s in summary["starts"]]


def test_quick_run_on_the_shared_bvh_clip_carries_the_acknowledgement(tmp_path, shared_mocap_dir):
    clip = shared_mocap_dir / "cmu_94_05_indian_dance_30fps.bvh"
    out, summary = run_quick(tmp_path, "--reference", str(clip), "--offset", "5")
    html = check_outputs(out, summary)
    assert "mocap.cs.cmu.edu" in html and "mocap.cs.cmu.edu" in summary["acknowledgement"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--seconds", "20"], "shorter than"),
        (["--seconds", "0"], "--seconds must be > 0 s"),
        (["--knots", "5"], "--knots must be >= 10"),
        (["--starts", "0"], "--starts must be >= 1"),
        (["--time-limit", "0"], "--time-limit must be > 0 s"),
        (["--time-limit", "-3"], "--time-limit must be > 0 s"),
        (["--Q", "-1"], "--Q must be > 0"),
        (["--v-min", "6"], "--v-min (6) must be below --v-max (5)"),
        (["--asf", "some.asf"], "--asf given without --reference"),
        (["--reference", "no/such/clip.bvh"], "no/such/clip.bvh"),
    ],
)
def test_bad_settings_fail_with_one_line_and_write_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert puppet.main(["--quick", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists() and not any(p.name.startswith(".never") for p in tmp_path.iterdir())


@pytest.mark.parametrize(
    "argv, option",
    [
        (["--knots", "abc"], "--knots"),
        (["--R_v", "nan"], "--R-v"),
        (["--seconds", "inf"], "--seconds"),
        (["--solver", "newton"], "--solver"),
    ],
)
def test_malformed_options_are_one_usage_line_with_exit_status_2(tmp_path, capsys, argv, option):
    assert puppet.main(["--quick", "--out", str(tmp_path / "never"), *argv]) == 2
    err = capsys.readouterr().err
    assert option in err and err.count("\n") == 1 and err.startswith("puppet: error:")


def test_a_dancer_the_puppet_does_not_follow_is_reported_with_how_far_off_it_ends(tmp_path, capsys):
    # With Q ~ 0 nothing pays the puppet to move: it hangs still, 0.195 m RMS (40 % of its height) from the
    # dancer, beyond the 25 % the reach check allows.  The study still writes its outputs and says how far.
    out, summary = run_quick(tmp_path, "--Q", "1e-6")
    error = summary["tracking_error"]
    assert not error["reachable"] and error["relative_rms"] > 0.25
    printed = capsys.readouterr().out
    assert "does not reach the dancer" in printed and f"{error['rms']:.3f} m RMS" in printed
