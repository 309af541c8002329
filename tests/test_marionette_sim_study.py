"""The marionette_sim study writes its HTML, frame strip and summary, and meets the issue's bars."""

import json

import numpy as np

from studies.marionette_sim import MarionetteSimConfig, main, run


def test_study_writes_outputs_and_meets_done_when(tmp_path):
    out = tmp_path / "marionette_sim"
    config = MarionetteSimConfig(duration=2.0, energy_seconds=0.5, hold_seconds=0.5)
    summary = run(config, out)
    names = {p.name for p in out.iterdir()}
    assert {"marionette.html", "marionette_frames.png", "summary.json", "trajectory.npz"} <= names
    written = json.loads((out / "summary.json").read_text())
    assert written["equilibrium_residual"] <= 1e-8
    assert written["energy_drift"] <= 1e-4
    assert written["sim_seconds_per_second"] > 0
    assert all(written["checks"].values())
    # the puppet hangs still while the handles wait, then swings
    assert written["motion_during_hold_m"] < 1e-9
    assert written["pelvis_sway_m"] > 0.01
    data = np.load(out / "trajectory.npz")
    assert data["states"].shape == (len(data["times"]), 30)
    assert summary["equilibrium_residual"] == written["equilibrium_residual"]


def test_main_accepts_out_and_duration(tmp_path, capsys):
    main(["--out", str(tmp_path / "run"), "--duration", "1.5"])
    assert "energy_drift" in capsys.readouterr().out
    assert (tmp_path / "run" / "marionette.html").is_file()
