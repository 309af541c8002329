"""bench-compare runs every method on the same pairs and writes the summary keys the issue names (no timing asserted)."""

import json

import numpy as np

from benchmarks import compare
from workbench.compare.pairwise import pair_task


def test_a_small_run_writes_every_key_and_row(tmp_path, capsys):
    config = compare.CompareBenchConfig(
        pairs=2, long_pairs=1, samples=60, long_samples=90, ex21_samples=80, gunpoint_pairs=1, calibration_pairs=0
    )
    summary = compare.run(config, tmp_path / "bench")
    written = json.loads((tmp_path / "bench" / "summary.json").read_text())
    for key in (
        "ms_per_pair",
        "speedup_vs_gdtw",
        "speedup_vs_gdtw_long",
        "median_warp_error",
        "median_warp_error_gdtw",
        "max_abs_warp_error_ex21",
    ):
        assert np.isfinite(written[key]) and written[key] == summary[key], key
    assert set(written["cases"]) == {"ex21", "random", "random_long", "gunpoint"}
    for rows in written["cases"].values():
        assert set(rows) == set(compare.METHODS)
    # the workbench's warp is the optimum of the cost (5) that every method's warp is scored by
    random = written["cases"]["random"]
    assert all(random["workbench"]["median_cost"] <= random[m]["median_cost"] * (1 + 1e-9) for m in compare.METHODS)
    table = capsys.readouterr().out
    assert "gdtw" in table and "softdtw" in table and "ms/pair" in table


def test_a_pair_task_reports_whether_it_converged():
    t = np.linspace(0.0, 1.0, 50)
    a, b = np.sin(2 * np.pi * t), np.sin(2 * np.pi * t**1.3)
    stopped = pair_task((a, b, "warped", False, {"max_iterations": 1}))
    assert not stopped["success"] and stopped["status"] == "max_iterations" and "iteration limit" in stopped["message"]
    assert pair_task((a, b, "warped", False, {}))["success"]
