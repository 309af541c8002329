"""Example 2.1 (`--quick`): the warp found through the signal generator is w*(tau) = tau^2 / 2 pi."""

import json

from studies import ex21


def test_quick_run_recovers_the_warp(tmp_path):
    out = tmp_path / "ex21"
    assert ex21.main(["--quick", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert (out / "ex21.png").stat().st_size > 1000
    # Quick: 121 knots.  The nonparametric warp is weakly determined only at the peaks of sin (the tracking
    # error is quartic there); 1e-2 at 121 knots, 1e-3 at the default 401 (README).
    assert summary["max_abs_warp_error"] < 1e-2
    # The polynomial family (26) contains w*; the bias comes from v_min = 1e-4 at tau = 0.
    assert summary["polynomial"]["max_abs_warp_error"] < 1e-3
    assert summary["nonparametric"]["success"]
    assert summary["fonc_residual"] < 1e-3
