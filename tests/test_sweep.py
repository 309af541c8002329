"""Sweeps: spec checks before any task, rows per task, resume after a kill, failures recorded, fast cluster errors."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from studies.sweep import load_spec, run_sweep
from workbench.cluster import ClusterError, connect
from workbench.errors import InputError

ROOT = Path(__file__).resolve().parents[1]


def write(tmp_path, text, name="spec.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_unknown_study_and_parameter_rejected_before_running(tmp_path):
    with pytest.raises(InputError, match="unknown study 'nosuch'"):
        load_spec(write(tmp_path, "study: nosuch\nvary: {value: [1]}\n"))
    with pytest.raises(InputError, match=r"no parameter\(s\) \['valu'\]"):
        load_spec(write(tmp_path, "study: probe\nvary: {valu: [1, 2]}\n"))
    with pytest.raises(InputError, match="non-empty list"):
        load_spec(write(tmp_path, "study: probe\nvary: {value: 3}\n"))
    assert not (tmp_path / "out").exists()


def test_unreachable_scheduler_fails_fast():
    start = time.perf_counter()
    with pytest.raises(ClusterError, match="cannot reach the Dask scheduler"):
        with connect("tcp://127.0.0.1:9", timeout=2):
            pass
    # 2 s timeout plus the client's own start-up; 10 s would mean the timeout is not honoured.
    assert time.perf_counter() - start < 10


def test_four_tasks_two_workers_rows_and_failures(tmp_path):
    spec = load_spec(write(tmp_path, "study: probe\nfixed: {seconds: 0.1}\nvary:\n  value: [1, 2]\n  fail: [false, true]\n"))
    counts = run_sweep(spec, tmp_path / "out", workers=2)
    lines = (tmp_path / "out" / "results.csv").read_text().strip().splitlines()
    assert len(lines) == 1 + 4
    assert counts["ran"] == 4 and counts["failed"] == 2
    statuses = {(r["params"]["value"], r["params"]["fail"]): r["status"] for r in counts["rows"]}
    assert statuses == {(1, False): "ok", (2, False): "ok", (1, True): "failed", (2, True): "failed"}
    assert all("probe asked to fail" in r["error"] for r in counts["rows"] if r["status"] == "failed")
    assert (tmp_path / "out" / "results.png").stat().st_size > 0
    # Re-running skips the two done tasks and retries the two failed ones.
    again = run_sweep(spec, tmp_path / "out", workers=2)
    assert again["skipped"] == 2 and again["ran"] == 2


def test_dying_worker_task_recorded_failed_others_kept(tmp_path):
    # The crashing task kills its worker on every attempt: retried by the scheduler, then recorded failed.
    spec = load_spec(write(tmp_path, "study: probe\nfixed: {value: 5}\nvary: {crash: [false, true]}\n"))
    counts = run_sweep(spec, tmp_path / "out", workers=2)
    rows = {r["params"]["crash"]: r for r in counts["rows"]}
    assert rows[False]["status"] == "ok" and rows[False]["result"]["square"] == 25.0
    assert rows[True]["status"] == "failed" and "KilledWorker" in rows[True]["error"]
    assert len((tmp_path / "out" / "results.csv").read_text().strip().splitlines()) == 3


def test_killed_sweep_resumes_without_redoing_finished_tasks(tmp_path):
    spec = write(tmp_path, "study: probe\nfixed: {seconds: 1.0}\nvary: {value: [1, 2, 3, 4, 5, 6, 7, 8]}\n")
    out = tmp_path / "out"
    command = [sys.executable, "-m", "studies.sweep", str(spec), "--out", str(out), "--workers", "2"]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                               start_new_session=True)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and len(list((out / "tasks").glob("*.json"))) < 2:
            time.sleep(0.2)
    finally:
        os.killpg(process.pid, signal.SIGKILL)  # the sweep and its cluster, mid-run
        process.wait()
    finished = {p.name: p.read_text() for p in (out / "tasks").glob("*.json")}
    assert 2 <= len(finished) < 8, len(finished)
    result = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert f"{len(finished)} skipped" in result.stdout
    for name, text in finished.items():
        assert (out / "tasks" / name).read_text() == text  # not redone
    rows = (out / "results.csv").read_text().strip().splitlines()
    assert len(rows) == 9 and all(",ok," in row for row in rows[1:])
    assert len({json.loads(p.read_text())["result"]["square"] for p in (out / "tasks").glob("*.json")}) == 8


def test_shipped_specs_pass_the_checks():
    from studies.sweep import expand

    assert len(expand(load_spec(ROOT / "sweeps" / "compare_small.yaml"))) == 8
    tasks = expand(load_spec(ROOT / "sweeps" / "shared_clips.yaml"))
    # 'reference+asf' varies the two together: 2 clips x 2 seeds, the AMC with its ASF, the BVH without.
    assert len(tasks) == 4
    assert {(t["reference"].rsplit(".", 1)[1], t["asf"] is None) for t in tasks} == {("bvh", True), ("amc", False)}


def test_broken_puppet_import_errors_only_when_asked(monkeypatch, tmp_path):
    from studies.registry import get_study
    from workbench.errors import StudyError

    monkeypatch.setitem(sys.modules, "studies.puppet", None)  # makes `import studies.puppet` raise ImportError
    assert get_study("compare").name == "compare"
    with pytest.raises(StudyError, match="puppet study cannot be imported"):
        load_spec(write(tmp_path, "study: puppet\nvary: {seed: [0, 1]}\n"))


def test_grouped_parameters_must_match_their_names(tmp_path):
    with pytest.raises(InputError, match="list of 2"):
        load_spec(write(tmp_path, "study: probe\nvary:\n  value+seconds: [[1, 0.0], [2]]\n"))


def test_malformed_scheduler_address_is_a_cluster_error():
    with pytest.raises(ClusterError, match="bad Dask scheduler address 'garbage://x'"):
        with connect("garbage://x", timeout=2):
            pass
