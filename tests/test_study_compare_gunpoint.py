"""compare_gunpoint, the GunPoint-only alias of compare_ucr: a tiny run writes GunPoint's keys at the top level;
bad options are refused in one line (exit 2) before any computing."""

import json

import pytest

from studies.compare_gunpoint import GunPointConfig, main, run
from workbench.errors import InputError, OutputFolderError


def test_a_tiny_run_writes_gunpoints_keys_at_the_top_level(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--quick", "--out", str(out), "--test-subset", "2", "--train-subset", "6"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("accuracy_warped", "accuracy_gdtw", "accuracy_dtw", "accuracy_dtw_window", "accuracy_euclidean"):
        assert summary[key] == summary["datasets"]["GunPoint"][key]
    assert summary["pairs"] == 12 and list(summary["datasets"]) == ["GunPoint"]
    assert json.loads((out / "manifest.json").read_text())["study"] == "compare_gunpoint"
    assert f"-> {out}" in capsys.readouterr().out.strip().splitlines()[-1]


@pytest.mark.parametrize(
    "argv, named",
    [
        (["--test-subset", "151"], "--test-subset must be <= 150 (got 151)"),
        (["--train-subset", "51"], "--train-subset must be <= 50 (got 51)"),
        (["--workers", "0"], "--workers must be >= 1 (got 0)"),
        (["--R_v", "-1"], "--R-v must be >= 0 (got -1.0)"),
        (["--R_v", "nan"], "--R_v"),
    ],
)
def test_a_bad_option_is_one_line_naming_it_and_exit_2(tmp_path, capsys, argv, named):
    out = tmp_path / "never"
    assert main(["--quick", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("compare_gunpoint: error: ") and named in err[0], err
    assert not out.exists()


def test_run_checks_a_config_built_in_python(tmp_path):
    with pytest.raises(InputError, match=r"--test-subset must be <= 150 \(got 151\)"):
        run(GunPointConfig(test_subset=151), tmp_path / "out")
    busy = tmp_path / "busy"
    busy.mkdir()
    (busy / "data.csv").write_text("1,2\n")
    with pytest.raises(OutputFolderError, match="not replaced"):
        run(GunPointConfig.quick(), busy)
