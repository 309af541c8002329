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
from workbench.errors import InputError
from workbench.study.cluster import ClusterError, connect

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
    spec = load_spec(
        write(tmp_path, "study: probe\nfixed: {seconds: 0.1}\nvary:\n  value: [1, 2]\n  fail: [false, true]\n")
    )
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
    process = subprocess.Popen(
        command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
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


# ------------------------------------------------------------------ the study contract (issues 12, 13)
from studies import sweep  # noqa: E402
from studies.registry import get_study  # noqa: E402
from workbench.errors import OutputFolderError  # noqa: E402
from workbench.study.cli import config_options  # noqa: E402


def one_error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("sweep: error: "), err
    return err[0]


@pytest.mark.parametrize(
    "text, named",
    [
        # issue 12: a parameter of the wrong type, refused before any task, not a raw error per task
        (
            'study: compare\nfixed: {samples: "sixty"}\nvary: {stretch: [1.0, 1.2]}\n',
            "fixed.samples must be an integer (got 'sixty')",
        ),
        ("study: compare\nvary: {stretch: [1.0, 1.2, -1.4]}\n", "vary.stretch must be > 0 (got -1.4)"),
        ("study: compare\nfixed: {num_knots: 2}\n", "fixed.num_knots must be >= 3 (got 2)"),
        ("study: compare\nvary: {affine: [false, 1]}\n", "vary.affine must be true or false (got 1)"),
        ("study: probe\nvary:\n  value+seconds: [[1, 0.0], [2, -1]]\n", "vary.value+seconds: seconds must be >= 0 s"),
        ("study: ex24\nvary: {K: [4, 1]}\n", "vary.K must be >= 2 (got 1)"),
        ("study: ex24\nfixed: {solver: cplex}\n", "fixed.solver must be one of snopt, ipopt, gauss_newton"),
        ("study: puppet\nfixed: {knots: 5}\n", "fixed.knots must be >= 10 (got 5)"),
        ("study: puppet\nvary: {weights.Q: [1.0, -1.0]}\n", "vary.weights.Q must be > 0"),
        (
            "study: puppet\nvary:\n  reference+asf: [[a.bvh, null], [null, b.asf]]\n",
            "vary.reference+asf: asf given without reference",
        ),
        ("study: compare\nfixed: {knots: 30, num_knots: 30}\n", "'knots' and 'num_knots' are the same"),
    ],
)
def test_a_bad_parameter_is_one_line_naming_it_and_the_spec_before_any_task(tmp_path, capsys, text, named):
    spec = write(tmp_path, text)
    with pytest.raises(InputError, match="sweep spec .*spec.yaml: ") as error:
        load_spec(spec)
    assert named in str(error.value) and "\n" not in str(error.value)
    out = tmp_path / "out"
    assert sweep.main([str(spec), "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert named in line and str(spec) in line
    assert not out.exists()


def test_every_task_is_checked_and_built_from_the_study_config(tmp_path):
    spec = load_spec(
        write(tmp_path, "study: compare\nfixed: {num_knots: 20, tolerance: 1e-3}\nvary: {stretch: [1, 1.5]}\n")
    )
    configs = sweep.check_tasks(spec)
    assert [c.stretch for c in configs] == [1, 1.5]
    # num_knots is the old spelling of knots; 1e-3 is a number (PyYAML alone reads it as a string)
    assert all(c.knots == 20 and c.tolerance == 1e-3 for c in configs)
    assert spec.fixed == {"num_knots": 20, "tolerance": 1e-3}  # the task ids hash the spec's own names


def test_the_registry_takes_its_parameters_from_the_config_dataclasses():
    from studies.ex24 import Ex24Config
    from studies.puppet import PuppetConfig

    puppet = get_study("puppet")
    assert puppet.config_type is PuppetConfig
    assert set(puppet.parameters) == {".".join(s.path) for s in config_options(PuppetConfig)}
    quick = PuppetConfig.quick()
    assert puppet.parameters["knots"] == quick.knots and puppet.parameters["workers"] == 1
    assert puppet.parameters["weights.Q"] == quick.weights.Q
    assert puppet.config({"offset": 1.0}).start_offset == 1.0  # an option's alias names it too
    ex24 = get_study("ex24").parameters
    quick = Ex24Config.quick()
    assert ex24["K"] == 8 and ex24["knots"] == getattr(quick, "knots", getattr(quick, "num_knots", None))
    assert all(ex24[f] == getattr(quick, f) for f in ("duration", "solver", "tolerance", "max_iterations"))
    with pytest.raises(InputError, match=r"v_max must be > 0.05 \(got 0.01\)"):  # Ex24Config's own rule
        get_study("ex24").config({"v_max": 0.01})
    assert get_study("compare").parameters["knots"] == 30
    with pytest.raises(InputError, match=r"samples must be an integer \(got '60'\)"):
        get_study("compare").config({"samples": "60"})


def test_out_is_refused_unless_absent_empty_or_an_earlier_sweep(tmp_path, capsys):
    spec = write(tmp_path, "study: probe\nvary: {value: [1, 2]}\n")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert sweep.main([str(spec), "--out", str(mine)]) == 2
    assert "--out" in one_error_line(capsys)
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    # An earlier study's results (a manifest, but not a sweep's) are not a sweep folder either.
    other = tmp_path / "other"
    other.mkdir()
    (other / "manifest.json").write_text(json.dumps({"written_by": "warping-workbench", "study": "puppet"}))
    (other / "summary.json").write_text("{}")
    with pytest.raises(OutputFolderError, match="study 'puppet', not of a sweep"):
        run_sweep(load_spec(spec), other, workers=1)
    assert sweep.main([str(spec), "--out", str(other)]) == 2
    assert "not of a sweep" in one_error_line(capsys)
    assert sorted(p.name for p in other.iterdir()) == ["manifest.json", "summary.json"]
    assert sweep.main([str(spec), "--out", str(ROOT)]) == 2  # the repository: a git work tree
    assert "--out" in one_error_line(capsys)


def test_main_marks_its_folder_resumes_it_and_exits_2_when_a_task_failed(tmp_path, capsys):
    spec = write(tmp_path, "study: probe\nvary: {fail: [false, true]}\n")
    out = tmp_path / "empty"
    out.mkdir()  # an empty folder is taken
    assert sweep.main([str(spec), "--out", str(out), "--workers", "1"]) == 2
    captured = capsys.readouterr()
    err = [line for line in captured.err.splitlines() if line.startswith("sweep: error")]
    assert len(err) == 1 and err[0].startswith("sweep: error: 1 of 2 tasks failed (probe: 2 tasks, 0 skipped")
    assert err[0].endswith(f"see {out / 'results.csv'}")
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["study"] == "sweep" and manifest["written_by"] == "warping-workbench"
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "results.csv", "results.png", "tasks"]
    # the same folder again: the ok task is skipped, the failed one runs again
    fixed = write(tmp_path, "study: probe\nvary: {fail: [false]}\n", name="ok.yaml")
    assert sweep.main([str(fixed), "--out", str(out), "--workers", "1"]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("sweep probe: 1 tasks, 1 skipped") and line.endswith(str(out / "results.csv"))
    assert json.loads((out / "manifest.json").read_text()) == manifest  # kept, not rewritten


def test_bad_options_and_debug(tmp_path, capsys):
    spec = write(tmp_path, "study: probe\nvary: {value: [1]}\n")
    assert sweep.main([str(spec), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert "--workers must be >= 1 (got 0)" in one_error_line(capsys)
    assert sweep.main([str(spec), "--out", str(tmp_path / "o"), "--workers", "two"]) == 2
    assert "--workers" in one_error_line(capsys)
    assert sweep.main([str(tmp_path / "nosuch.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "nosuch.yaml does not exist" in one_error_line(capsys)
    with pytest.raises(InputError, match="does not exist"):
        sweep.main([str(tmp_path / "nosuch.yaml"), "--out", str(tmp_path / "o"), "--debug"])
    assert not (tmp_path / "o").exists()
