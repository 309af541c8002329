"""The puppet benchmark runs end to end (quick settings) and reports the keys the issue names."""

import json

from benchmarks import puppet as bench


def test_first_time_at_or_below_needs_the_cost_and_the_dynamics():
    costs, seconds = [5.0, 3.0, 2.0, 1.0], [0.0, 1.0, 2.0, 3.0]
    assert bench.first_time_at_or_below(costs, seconds, 2.5) == 2.0
    # The iterate at 2 s misses the dynamics by 1e-3: only the one at 3 s counts.
    assert bench.first_time_at_or_below(costs, seconds, 2.5, [0.0, 0.0, 1e-3, 0.0]) == 3.0
    assert bench.first_time_at_or_below(costs, seconds, 0.5) is None


def test_quick_benchmark_writes_the_issues_keys(tmp_path):
    out = tmp_path / "bench"
    assert bench.main(["--quick", "--budget", "3", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("max_start_seconds", "total_seconds", "speedup_vs_gradient_descent"):
        assert key in summary
    assert summary["max_start_seconds"] > 0 and summary["total_seconds"] >= summary["max_start_seconds"]
    head = summary["head_to_head"]
    assert head["transcription"]["final_cost"] < head["initial_cost"]
    assert head["descent"]["final_cost"] < head["initial_cost"]
    speedup = summary["speedup_vs_gradient_descent"]
    assert speedup is None or speedup > 0
    # The best start's referee numbers are in the summary, their time apart from the study's.
    referee = summary["referee"]
    study = json.loads((out / "study" / "summary.json").read_text())
    assert referee["start"] == study["best_start"]
    for key in ("resim_open_loop", "resim_windowed", "resim_closed_loop", "growth_rate", "feedback_ratio"):
        assert referee[key] == study[key], key
    assert summary["referee_wall_seconds"] == study["referee_wall_seconds"] > 0
    assert summary["total_seconds"] == study["total_seconds"] - study["referee_wall_seconds"]
