"""All-or-nothing study outputs."""

import json

import numpy as np
import pytest

from workbench.study_output import study_output_dir, write_json


def test_failed_study_leaves_the_earlier_folder_untouched(tmp_path):
    out = tmp_path / "run"
    with study_output_dir(out) as tmp:
        (tmp / "summary.json").write_text("{}")
    with pytest.raises(RuntimeError):
        with study_output_dir(out) as tmp:
            (tmp / "summary.json").write_text('{"half": true}')
            raise RuntimeError("solver failed")
    assert json.loads((out / "summary.json").read_text()) == {}
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_write_json_converts_numpy_and_non_finite(tmp_path):
    path = write_json(tmp_path / "s.json", {"a": np.float64(1.5), "b": np.arange(2), "c": float("nan")})
    assert json.loads(path.read_text()) == {"a": 1.5, "b": [0, 1], "c": None}
