"""Study `dancer`: outputs and summary for the built-in dancer and a CMU clip (acknowledgement shown)."""

from __future__ import annotations

import json

import pytest

from studies.dancer import main
from workbench.marker_trajectory import CMU_ACKNOWLEDGEMENT


def test_builtin_dancer_outputs(tmp_path):
    out = tmp_path / "run"
    assert main(["--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 481 and summary["fps"] == 60.0
    assert summary["duration_seconds"] == pytest.approx(8.0)
    assert 1.55 < summary["figure_height_m"] < 1.75 and summary["nan_fraction"] == 0.0
    assert (out / "strip.png").stat().st_size > 10_000
    page = (out / "dancer.html").read_text()
    assert "mocap.cs.cmu.edu" not in page  # no CMU data shown, so no CMU line


def test_cmu_clip_outputs_carry_the_acknowledgement(shared_mocap_dir, tmp_path):
    out = tmp_path / "amc"
    argv = ["--reference", str(shared_mocap_dir / "cmu_05_02.amc"), "--asf", str(shared_mocap_dir / "cmu_05.asf"), "--out", str(out)]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 1123 and summary["fps"] == 120.0
    assert summary["duration_seconds"] == pytest.approx(1122 / 120)
    assert summary["acknowledgement"] == CMU_ACKNOWLEDGEMENT
    assert CMU_ACKNOWLEDGEMENT in (out / "dancer.html").read_text()
    assert len((out / "dancer.html").read_bytes()) < 8_000_000  # subsampled: a few MB, mostly meshcat's own JS
