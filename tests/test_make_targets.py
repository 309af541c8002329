"""Every ``make`` target the README names runs (with ``QUICK=1``) and writes its results: none is a silent no-op.

Make never applies a pattern rule to a phony target, and once every ``bench-*`` target printed
"Nothing to be done" and exited 0.  Each target is run here for real, through make, into a
temporary folder; ``STAMP=`` and ``PY=`` point make at this interpreter so the test never
reinstalls the environment.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

PROJECT = Path(__file__).resolve().parents[1]
README_TARGETS = sorted(set(re.findall(r"`make ([a-z0-9_-]+)", (PROJECT / "README.md").read_text())))

# The quick settings of a target where even --quick is long for a test (GunPoint's quick run compares
# 4 x 10 series, ~55 s): a smaller subset through ARGS, which make passes on.
# What each quick run needs beyond QUICK=1 to stay short; the target's own features are tested in its study's or
# benchmark's tests (the quick puppet's referee and refinement in tests/test_study_puppet.py).
EXTRA = {
    "compare_gunpoint": "--test-subset 1 --train-subset 2 --workers 1",
    "study": "--starts 1 --no-referee --no-refine",
}
# Run through make by tests/test_benchmark_puppet.py (its quick benchmark, the keys checked there): not twice.
RUN_ELSEWHERE = ("bench-puppet",)


def test_the_readme_names_the_studies_and_benchmarks():
    for target in (
        "study",
        "test",
        "lint",
        "ex21",
        "dancer",
        "bench-core",
        "bench-marionette",
        "bench-puppet",
        "bench-sweep",
    ):
        assert target in README_TARGETS, target


def _make(*arguments, timeout=900):
    return subprocess.run(
        ["make", "--no-print-directory", "-C", str(PROJECT), "STAMP=", f"PY={sys.executable}", *arguments],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_make_test_runs_pytest():
    # Running it here would recurse; the dry run shows it is not a no-op.
    done = _make("-n", "test")
    assert done.returncode == 0 and "-m pytest" in done.stdout, done.stdout + done.stderr


def test_make_lint_runs_the_checks_and_they_pass():
    done = _make("lint")
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    for check in ("ruff check", "ruff format --check", "lint-imports", "mypy"):
        assert check in done.stdout, check


@pytest.mark.parametrize("target", [t for t in README_TARGETS if t not in ("test", "lint", *RUN_ELSEWHERE)])
def test_each_readme_make_target_runs_quick_and_writes_its_results(tmp_path, target):
    out = tmp_path / target
    done = _make(target, "QUICK=1", f"OUT={out}", f"ARGS={EXTRA.get(target, '')}")
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    assert "Nothing to be done" not in done.stdout
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["written_by"] == "warping-workbench"
    assert (out / "summary.json").is_file()
