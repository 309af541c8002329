"""All-or-nothing study outputs, written only where no user's file can be lost."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from workbench.errors import OutputFolderError
from workbench.study.output import MANIFEST, check_output_folder, is_study_result, study_output_dir, write_json

PROJECT = Path(__file__).resolve().parents[1]


def _tree(root):
    """Every path under ``root`` with its bytes: what 'nothing touched' compares."""
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None) for p in sorted(root.rglob("*"))}


def test_failed_study_leaves_the_earlier_folder_untouched(tmp_path):
    out = tmp_path / "run"
    with study_output_dir(out, "demo") as tmp:
        (tmp / "summary.json").write_text("{}")
    with pytest.raises(RuntimeError):
        with study_output_dir(out, "demo") as tmp:
            (tmp / "summary.json").write_text('{"half": true}')
            raise RuntimeError("solver failed")
    assert json.loads((out / "summary.json").read_text()) == {}
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_an_interrupted_write_leaves_no_partial_folder(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with study_output_dir(tmp_path / "run", "demo") as tmp:
            (tmp / "fig.png").write_bytes(b"half")
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_a_results_folder_is_marked_and_only_a_marked_folder_is_replaced(tmp_path):
    out = tmp_path / "run"
    with study_output_dir(out, "demo") as tmp:
        (tmp / "a.txt").write_text("first")
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest["study"] == "demo" and is_study_result(out)
    with study_output_dir(out, "demo") as tmp:
        (tmp / "b.txt").write_text("second")
    assert sorted(p.name for p in out.iterdir()) == ["b.txt", MANIFEST]
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no .old or .partial folder left


def test_a_folder_holding_a_users_file_is_refused_and_left_untouched(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("years of work")
    before = _tree(tmp_path)
    with pytest.raises(OutputFolderError, match="folder with other files in it"):
        with study_output_dir(out, "demo") as tmp:
            (tmp / "summary.json").write_text("{}")
    assert _tree(tmp_path) == before


def test_a_forged_or_foreign_manifest_does_not_make_a_folder_replaceable(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / MANIFEST).write_text('{"written_by": "someone else"}')
    (out / "data.csv").write_text("1,2")
    with pytest.raises(OutputFolderError):
        check_output_folder(out)


def test_an_existing_file_is_refused_and_kept(tmp_path):
    target = tmp_path / "notes.txt"
    target.write_text("keep")
    with pytest.raises(OutputFolderError, match="existing file"):
        with study_output_dir(target, "demo"):
            pass
    assert target.read_text() == "keep" and [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


@pytest.mark.parametrize("out", ["", "   ", ".", "..", "/"])
def test_the_working_directory_its_ancestors_and_an_empty_name_are_refused(tmp_path, monkeypatch, out):
    work = tmp_path / "checkout"
    work.mkdir()
    monkeypatch.chdir(work)
    with pytest.raises(OutputFolderError):
        check_output_folder(out)


def test_a_git_work_tree_is_refused(tmp_path):
    (tmp_path / "repo" / ".git").mkdir(parents=True)
    with pytest.raises(OutputFolderError, match="git work tree"):
        check_output_folder(tmp_path / "repo")


@pytest.mark.parametrize("make_out", [lambda root: root / "file.txt" / "sub", lambda root: "/proc/workbench-results"])
def test_a_place_where_no_folder_can_be_made_is_found_before_any_work(tmp_path, make_out):
    (tmp_path / "file.txt").write_text("x")
    with pytest.raises(OutputFolderError, match="cannot be made"):
        check_output_folder(make_out(tmp_path))


def test_an_empty_folder_and_a_new_nested_path_are_accepted(tmp_path):
    (tmp_path / "empty").mkdir()
    assert check_output_folder(tmp_path / "empty") == (tmp_path / "empty").resolve()
    assert check_output_folder(tmp_path / "a" / "b") == (tmp_path / "a" / "b").resolve()
    assert not (tmp_path / "a").exists()  # vetting makes nothing


def test_out_dot_inside_a_git_checkout_touches_nothing(tmp_path):
    checkout = tmp_path / "checkout"
    checkout.mkdir()
    subprocess.run(["git", "init", "-q", str(checkout)], check=True)
    (checkout / "README.md").write_text("mine")
    before = _tree(checkout)
    for out in (".", ""):
        done = subprocess.run(
            [sys.executable, "-m", "studies.dancer", "--out", out],
            cwd=checkout,
            capture_output=True,
            text=True,
            env={**os.environ, "PYTHONPATH": str(PROJECT)},
        )
        assert done.returncode == 2, done.stderr
        assert done.stderr.count("\n") == 1 and "--out" in done.stderr
    assert _tree(checkout) == before


def test_write_json_converts_numpy_and_non_finite(tmp_path):
    path = write_json(tmp_path / "s.json", {"a": np.float64(1.5), "b": np.arange(2), "c": float("nan")})
    assert json.loads(path.read_text()) == {"a": 1.5, "b": [0, 1], "c": None}
