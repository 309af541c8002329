"""SIGTERM or SIGINT ends a running study at once: one line, no process left, no partial folder, earlier results kept."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from workbench.study.output import study_output_dir

PROJECT = Path(__file__).resolve().parents[1]


def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (workers, the resource tracker), from /proc."""
    parents = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        parents[int(stat.parent.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the worker processes")
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_to_the_puppet_study_stops_its_workers_and_keeps_the_earlier_results(tmp_path, signum):
    out = tmp_path / "puppet"
    with study_output_dir(out, "puppet") as folder:  # an earlier run's results
        (folder / "summary.json").write_text('{"earlier": true}')
    process = subprocess.Popen(
        [sys.executable, "-m", "studies.puppet", "--quick", "--out", str(out)],
        cwd=PROJECT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    children: set[int] = set()
    # Two workers and the resource tracker: wait until the solves are under way.
    while len(children) < 3 and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.2)
        children |= _children(process.pid)
    assert len(children) >= 3, "the study never started its workers"
    time.sleep(1.0)
    children |= _children(process.pid)
    sent = time.monotonic()
    process.send_signal(signum)
    _, err = process.communicate(timeout=30)
    assert time.monotonic() - sent < 10, "the study took more than 10 s to stop"
    assert process.returncode == 128 + signum
    assert err.strip().splitlines() == [
        f"puppet: interrupted by {signal.Signals(signum).name}: nothing written; "
        f"the earlier results in {out} are untouched"
    ], err
    stop = time.monotonic() + 10
    while any(_alive(pid) for pid in children) and time.monotonic() < stop:
        time.sleep(0.2)
    assert not [pid for pid in children if _alive(pid)], "worker or resource-tracker processes outlived the study"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["puppet"]  # no .puppet.partial.* folder
    assert (out / "summary.json").read_text() == '{"earlier": true}'
