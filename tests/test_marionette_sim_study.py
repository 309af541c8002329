"""The marionette_sim study writes its HTML, frame strip and summary, and meets the issue's bars."""

import json

import numpy as np
import pytest

from studies.marionette_sim import MarionetteSimConfig, main, run
from workbench.errors import InputError


def test_study_writes_outputs_and_meets_done_when(tmp_path):
    out = tmp_path / "marionette_sim"
    config = MarionetteSimConfig.quick()
    assert config.duration == 1.0 and config.hold_seconds < config.duration
    summary = run(config, out)
    names = {p.name for p in out.iterdir()}
    assert {"marionette.html", "marionette_frames.png", "summary.json", "trajectory.npz", "manifest.json"} <= names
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


def test_main_accepts_out_quick_and_duration(tmp_path, capsys):
    assert main(["--out", str(tmp_path / "run"), "--quick", "--duration", "1.5"]) == 0
    printed = capsys.readouterr().out
    assert "energy drift" in printed and str(tmp_path / "run") in printed
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["config"]["duration"] == 1.5
    assert (tmp_path / "run" / "marionette.html").is_file()


@pytest.mark.parametrize(
    "argv, named",
    [
        # the cases (were a Drake RuntimeError)
        (["--duration", "0"], "--duration"),
        (["--duration", "-1"], "--duration"),
        (["--duration", "nan"], "--duration"),
        # the handles move only after the hold: a run no longer than it cannot swing
        (["--duration", "0.5"], "--hold-seconds"),
        (["--duration", "0.3"], "--hold-seconds"),
        (["--hold-seconds", "0"], "--hold-seconds"),
        (["--p0", "0.1", "0.5"], "--p0"),
        (["--amplitude", "0.1", "0.2"], "--amplitude"),
        (["--frame-dt", "0.7"], "--frame-dt"),  # longer than the quick 0.5 s energy run
        (["--frequency", "0"], "--frequency"),
        (["--seed", "-1"], "--seed"),
        (["--accuracy", "inf"], "--accuracy"),
        (["--strip-frames", "0"], "--strip-frames"),
    ],
)
def test_a_bad_option_exits_2_with_one_line_naming_it(tmp_path, capsys, argv, named):
    out = tmp_path / "never"
    assert main(["--quick", "--out", str(out), *argv]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("INFO:drake:")]
    assert len(lines) == 1 and lines[0].startswith("marionette_sim: error:") and named in lines[0]
    assert not out.exists()


def test_the_default_hold_refuses_the_old_one_second_run(tmp_path, capsys):
    """``--duration 1`` with the default 1 s hold only ever hung still (its swing check failed): refused."""
    assert main(["--out", str(tmp_path / "never"), "--duration", "1"]) == 2
    assert "--duration (1 s) must exceed --hold-seconds (1 s)" in capsys.readouterr().err


def test_run_checks_a_config_built_in_python(tmp_path):
    with pytest.raises(InputError, match="--duration"):
        run(MarionetteSimConfig(duration=0.0), tmp_path / "never")
    assert not (tmp_path / "never").exists()


def test_out_is_required(capsys):
    assert main(["--quick"]) == 2
    assert "--out" in capsys.readouterr().err
