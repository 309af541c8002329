"""The compare_ucr study: its quick run writes every summary key and the figure; bad options are one line."""

import json

from studies.compare_ucr import METHODS, main

KEYS = [f"accuracy_{m}" for m in METHODS] + [f"pruned_{m}" for m in METHODS] + [f"unconverged_{m}" for m in METHODS]


def test_the_quick_run_writes_its_summary_keys_and_figure(tmp_path):
    out = tmp_path / "out"
    assert main(["--quick", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert "UCR Time Series Classification Archive" in summary["acknowledgement"]
    assert set(summary["datasets"]) == {"ItalyPowerDemand", "GunPoint"}
    for entry in summary["datasets"].values():
        for key in KEYS + ["published", "seconds", "chosen_warped", "chosen_gdtw", "dtw_window_percent"]:
            assert key in entry, key
        assert entry["test"] == 4 and all(0.0 <= entry[f"accuracy_{m}"] <= 1.0 for m in METHODS)
    assert (out / "accuracy.png").stat().st_size > 0
    assert json.loads((out / "manifest.json").read_text())["study"] == "compare_ucr"


def test_an_unknown_dataset_is_one_line_naming_it_and_exit_2(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["--quick", "--out", str(out), "--datasets", "Coffee"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Coffee" in err[0] and "GunPoint" in err[0], err
    assert not out.exists()
