"""Loading clips: format dispatch, defaults (BVH T-pose skipped, AMC at 120 Hz), CMU detection, errors."""

from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import MocapError
from workbench.mocap.dancer_reference import is_cmu_clip, load_clip, load_motion


def test_defaults_and_overrides(shared_mocap_dir):
    bvh = shared_mocap_dir / "cmu_94_05_indian_dance_30fps.bvh"
    assert load_motion(bvh).frames == 1318  # the T-pose frame 0 is skipped by default
    assert load_motion(bvh, skip_first_frame=False).frames == 1319
    clip = load_clip(shared_mocap_dir / "cmu_05_02.amc", asf=shared_mocap_dir / "cmu_05.asf", fps=60.0)
    assert clip.frames == 1123 and clip.times[1] == pytest.approx(1 / 60)
    times, values = clip.as_reference()
    assert values.shape == (1123, 20) and np.all(np.isfinite(values))


def test_dispatch_errors(tmp_path, shared_mocap_dir):
    with pytest.raises(MocapError, match="needs its ASF"):
        load_motion(shared_mocap_dir / "cmu_05_02.amc")
    with pytest.raises(MocapError, match="unknown motion-capture format"):
        load_motion(tmp_path / "clip.c3d")


def test_cmu_detection(tmp_path):
    assert is_cmu_clip(tmp_path / "cmu_01_01.bvh")
    assert not is_cmu_clip(tmp_path / "mine.bvh")
    (tmp_path / "README.md").write_text("from mocap.cs.cmu.edu")
    assert is_cmu_clip(tmp_path / "mine.bvh")
