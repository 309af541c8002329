"""Study `dancer`: outputs and summary for the built-in dancer and a CMU clip (acknowledgement shown)."""

from __future__ import annotations

import json

import pytest

from studies.dancer import DancerConfig, main
from workbench.mocap.marker_trajectory import CMU_ACKNOWLEDGEMENT
from workbench.study.cli import build_parser, config_from_args


def test_builtin_dancer_outputs(tmp_path):
    out = tmp_path / "run"
    assert main(["--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 481 and summary["fps"] == 60.0
    assert summary["source"] == "builtin" and summary["asf"] is None
    assert summary["duration_seconds"] == pytest.approx(8.0)
    assert 1.55 < summary["figure_height_m"] < 1.75 and summary["nan_fraction"] == 0.0
    assert (out / "strip.png").stat().st_size > 10_000
    page = (out / "dancer.html").read_text()
    assert "mocap.cs.cmu.edu" not in page  # no CMU data shown, so no CMU line


def test_cmu_clip_outputs_carry_the_acknowledgement(shared_mocap_dir, tmp_path):
    out = tmp_path / "amc"
    argv = [
        "--reference",
        str(shared_mocap_dir / "cmu_05_02.amc"),
        "--asf",
        str(shared_mocap_dir / "cmu_05.asf"),
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 1123 and summary["fps"] == 120.0
    assert summary["duration_seconds"] == pytest.approx(1122 / 120)
    assert summary["acknowledgement"] == CMU_ACKNOWLEDGEMENT
    # the summary names the skeleton the AMC was read with, as an absolute path
    assert summary["asf"] == str((shared_mocap_dir / "cmu_05.asf").absolute())
    assert CMU_ACKNOWLEDGEMENT in (out / "dancer.html").read_text()
    assert len((out / "dancer.html").read_bytes()) < 8_000_000  # subsampled: a few MB, mostly meshcat's own JS


def test_quick_is_the_default_run(tmp_path):
    assert DancerConfig.quick() == DancerConfig()
    assert main(["--out", str(tmp_path / "run"), "--quick"]) == 0


def test_remove_travel_is_a_boolean_option():
    """``--keep-travel`` became ``--no-remove-travel`` (the field is ``remove_travel``, default on)."""
    parser = build_parser(DancerConfig, "dancer")
    parse = lambda *argv: config_from_args(DancerConfig, parser.parse_args(["--out", "x", *argv]))  # noqa: E731
    assert parse().remove_travel is True
    assert parse("--no-remove-travel").remove_travel is False
    assert parse("--remove-travel").remove_travel is True


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if not line.startswith("INFO:drake:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("dancer: error:")
    return lines[0]


@pytest.mark.parametrize(
    "argv, named",
    [
        (["--asf", "skeleton.asf"], "--asf"),
        (["--fps", "30"], "--fps"),
        (["--heading", "fixed"], "--heading"),  # the built-in dancer has her own plane
        (["--no-remove-travel"], "--no-remove-travel"),
        (["--reference", "clip.amc"], "--asf"),  # an AMC needs its skeleton
        (["--reference", "clip.bvh", "--asf", "skeleton.asf"], "--asf"),
        (["--reference", "clip.bvh", "--fps", "0"], "--fps"),
        (["--reference", "clip.bvh", "--fps", "nan"], "--fps"),
        (["--reference", "clip.bvh", "--heading", "sideways"], "--heading"),
        (["--html-max-frames", "0"], "--html-max-frames"),
    ],
)
def test_a_bad_option_exits_2_with_one_line_naming_it(tmp_path, capsys, argv, named):
    out = tmp_path / "never"
    assert main(["--out", str(out), *argv]) == 2
    assert named in one_error_line(capsys)
    assert not out.exists()


def test_a_malformed_clip_is_one_line_naming_the_file_no_traceback(tmp_path, capsys):
    """The issue: every (well-worded) MocapError came wrapped in a full traceback."""
    clip = tmp_path / "truncated.bvh"
    clip.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n")
    missing = tmp_path / "missing.bvh"
    for path in (clip, missing):
        out = tmp_path / "never"
        assert main(["--reference", str(path), "--out", str(out)]) == 2
        assert str(path) in one_error_line(capsys)
        assert not out.exists()


def test_out_is_required(capsys):
    assert main([]) == 2
    assert "--out" in capsys.readouterr().err
