"""The ex31 study (--quick): recovers a known affine map within the issue's 1e-3, writes its figure and summary."""

import json

import numpy as np
import pytest

from studies.ex31 import Ex31Config, main, run, true_map

#: the issue's bar: "ex31 recovers the map within 1e-3"
TARGET = 1e-3


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ex31") / "run"
    main(["--out", str(out), "--quick"])
    return out, json.loads((out / "summary.json").read_text())


def test_writes_outputs_and_recovers_the_map(quick_run):
    out, s = quick_run
    assert {"summary.json", "ex31_recovery.png"} <= {p.name for p in out.iterdir()}
    assert s["max_abs_M_error"] <= TARGET
    assert s["max_abs_z_error"] <= TARGET
    assert all(s["checks"].values())
    M_true, z_true = true_map(Ex31Config())
    # the summary's errors are what its matrices say
    assert s["max_abs_M_error"] == pytest.approx(np.abs(np.array(s["M"]) - M_true).max(), rel=1e-12)
    assert s["max_abs_z_error"] == pytest.approx(np.abs(np.array(s["z"]) - z_true).max(), rel=1e-12)
    assert s["bijectivity"]["bijective"] and s["bijectivity"]["min_volume_ratio"] > 0


def test_error_left_is_the_discretisation(quick_run):
    """The map error is of the order of the trapezoid error in y (both O(h^2)), not of the tiny regulariser."""
    _, s = quick_run
    assert s["max_abs_M_error"] < 10 * s["max_abs_y_discretisation_error"]
    assert s["max_abs_y_discretisation_error"] > 0


def test_finer_grid_recovers_better(tmp_path, quick_run):
    """Halving h cuts the error about 4x (second order): from 201 to 401 knots at least 3x.

    At 201 knots the error (~1.2e-3) is above the bar, so that run's own check is relaxed.
    """
    _, quick = quick_run
    coarse = run(Ex31Config(num_knots=201, contrast=False, target_error=1.0), tmp_path / "coarse")
    assert coarse["max_abs_M_error"] > 3 * quick["max_abs_M_error"]


def test_solver_failure_exits_non_zero_and_writes_nothing(tmp_path, monkeypatch, capsys):
    """One major iteration cannot solve the problem: exit 1 with the solver's message, no folder."""
    import studies.ex31 as ex31

    monkeypatch.setattr(ex31.Ex31Config, "quick", classmethod(lambda cls: cls(num_knots=51, contrast=False,
                                                                              max_iterations=1)))
    out = tmp_path / "failed"
    with pytest.raises(SystemExit) as info:
        main(["--out", str(out), "--quick"])
    assert info.value.code == 1
    assert "did not solve" in capsys.readouterr().err
    assert not out.exists()
