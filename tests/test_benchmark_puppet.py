"""The puppet benchmark runs end to end (quick settings) and reports the keys the issue names."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import puppet as bench

PROJECT = Path(__file__).resolve().parents[1]


def test_first_time_at_or_below_needs_the_cost_and_the_dynamics():
    costs, seconds = [5.0, 3.0, 2.0, 1.0], [0.0, 1.0, 2.0, 3.0]
    assert bench.first_time_at_or_below(costs, seconds, 2.5) == 2.0
    # The iterate at 2 s misses the dynamics by 1e-3: only the one at 3 s counts.
    assert bench.first_time_at_or_below(costs, seconds, 2.5, [0.0, 0.0, 1e-3, 0.0]) == 3.0
    assert bench.first_time_at_or_below(costs, seconds, 0.5) is None


def run(costs, seconds, violations=None):
    return {"costs": costs, "seconds": seconds, "violations": violations or []}


def test_speedup_is_the_others_time_to_its_level_over_the_defaults():
    default = run([5.0, 3.0, 2.0, 1.0], [0.0, 1.0, 2.0, 3.0])
    # The other stops at 2.5, short of 1 % of the best (1.0): the level is its own final cost.
    detail = bench.speedup(default, run([5.0, 4.0, 3.0, 2.5], [0.0, 4.0, 8.0, 12.0]), best=1.0)
    assert detail["level"] == 2.5 and detail["speedup"] == pytest.approx(12.0 / 2.0)
    # The other gets within 1 % of the best: the level is 1.01, which the default reaches at 3 s.
    detail = bench.speedup(default, run([5.0, 1.005], [0.0, 10.0]), best=1.0)
    assert detail["level"] == pytest.approx(1.01) and detail["speedup"] == pytest.approx(10.0 / 3.0)
    # Only the other's start satisfies the dynamics (its first stamp after a set-up, as IPOPT's): no
    # speedup, the reason, and the bound: its whole run (10 s) over the default's time to 1.01 (3 s).
    detail = bench.speedup(default, run([5.0, 0.5], [0.5, 10.0], [0.0, 1e-2]), best=1.0)
    assert detail["speedup"] is None and "start" in detail["reason"]
    assert detail["speedup_above"] == pytest.approx(10.0 / 3.0)
    # The default never reaches the other's level.
    detail = bench.speedup(run([5.0, 3.0], [0.0, 1.0]), run([5.0, 2.0], [0.0, 9.0]), best=2.0)
    assert detail["speedup"] is None and detail["default_seconds"] is None and "budget" in detail["reason"]
    assert detail["speedup_below"] == pytest.approx(9.0 / 1.0)  # the default was still above 2.02 at 1 s
    assert bench.lowest_feasible([3.0, 1.0, 2.0], [0.0, 1.0, 0.0]) == 2.0


def test_quick_benchmark_writes_the_issues_keys(tmp_path):
    # Through `make bench-puppet QUICK=1` (the README's target; tests/test_make_targets.py leaves it to this test).
    out = tmp_path / "bench"
    done = subprocess.run(
        ["make", "--no-print-directory", "-C", str(PROJECT), "STAMP=", f"PY={sys.executable}", "bench-puppet"]
        + ["QUICK=1", f"OUT={out}", "ARGS=--budget 2"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert json.loads((out / "manifest.json").read_text())["written_by"] == "warping-workbench"
    summary = json.loads((out / "summary.json").read_text())
    for key in ("max_start_seconds", "total_seconds", "speedup_vs_gradient_descent", "speedup_vs_casadi_ipopt"):
        assert key in summary
    assert summary["max_start_seconds"] > 0 and summary["total_seconds"] >= summary["max_start_seconds"]
    head = summary["head_to_head"]
    assert head["budget_seconds"] == 2.0
    solvers = ["transcription", "descent", "casadi_ipopt"]
    for name in solvers:
        row = head[name]
        for key in ("final_cost", "status", "seconds", "iterations", "seconds_to_within_1pct_of_best"):
            assert key in row, (name, key)
        assert row["seconds"] > 0 and isinstance(row["status"], str)
    assert head["transcription"]["final_cost"] < head["initial_cost"]
    assert head["descent"]["final_cost"] < head["initial_cost"]
    # The best final cost is the lowest of those whose final point satisfies the dynamics; its solver gets
    # within 1 % of it by its last iterate at the latest.
    feasible = [head[n]["final_cost"] for n in solvers if head[n]["max_constraint_violation"] <= bench.FEASIBLE]
    assert head["best_final_cost"] == min(feasible)
    for name in solvers:
        if head[name]["final_cost"] == head["best_final_cost"]:
            assert head[name]["seconds_to_within_1pct_of_best"] is not None
    for key, name in (("speedup_vs_gradient_descent", "descent"), ("speedup_vs_casadi_ipopt", "casadi_ipopt")):
        speedup = summary[key]
        assert speedup is None or speedup > 0
        if name in head["speedups"]:
            assert head["speedups"][name]["speedup"] == speedup
    # The best start's referee numbers are in the summary, their time apart from the study's.
    referee = summary["referee"]
    study = json.loads((out / "study" / "summary.json").read_text())
    assert referee["start"] == study["best_start"]
    for key in ("resim_open_loop", "resim_windowed", "resim_closed_loop", "growth_rate", "feedback_ratio"):
        assert referee[key] == study[key], key
    assert summary["referee_wall_seconds"] == study["referee_wall_seconds"] > 0
    assert summary["total_seconds"] == study["total_seconds"] - study["referee_wall_seconds"]
