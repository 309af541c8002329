"""Example 2.2 study: the numerically optimal linear warp matches the derived closed form, not the paper's."""

import json
import math

import numpy as np
import pytest

from studies import ex22

# The trapezoid (Tustin) correction is exact in steady state; what is left is the 1/T effect of the
# initial transient and of the free end, measured at 1.7e-4 for zeta=0.3 over 10 periods.
TRAPEZOID_TOLERANCE = 1e-3
# At 20 knots per period the trapezoid rule shifts the optimum by tan(pi/20)/(pi/20) - 1 = 0.83 %.
CONTINUOUS_TOLERANCE = 0.015


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ex22") / "run"
    assert ex22.main(["--quick", "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_derived_closed_form_maximises_the_transfer_function_gain():
    for zeta in (0.1, 0.3, 0.5):
        xi = np.linspace(0.5, 3.0, 200001)
        w = 1.0 / xi
        gain_inverse = (1 - w**2) ** 2 + 4 * zeta**2 * w**2
        best = xi[np.argmin(gain_inverse)]
        # The grid step is 1.25e-5; the argmin is within one step of the closed form.
        assert best == pytest.approx(ex22.xi_closed_form_derived(zeta, 1.0, 1.0), abs=2e-5)


def test_joint_optimum_over_amplitude_keeps_the_same_xi():
    """min_a of (11) is monotone in |h|^-2, so the joint (a, xi) optimum is the |h| maximiser."""
    xi = np.linspace(0.8, 2.0, 120001)
    cost = [ex22.steady_state_cost(x, 0.3, 1.0, 1.0, Q=2.0, R_u=0.5) for x in xi]
    assert xi[int(np.argmin(cost))] == pytest.approx(ex22.xi_closed_form_derived(0.3, 1.0, 1.0), abs=2e-5)


def test_trapezoid_correction_vanishes_with_the_knot_spacing():
    exact = ex22.xi_closed_form_derived(0.3, 1.0, 1.0)
    assert ex22.xi_closed_form_trapezoid(0.3, 1.0, 1.0, 1e-4) == pytest.approx(exact, rel=1e-8)
    # tan(x)/x - 1 = x^2/3 + 2 x^4/15 + ... = 0.00831 at x = omega_r h / 2 = pi/20.
    assert ex22.xi_closed_form_trapezoid(0.3, 1.0, 1.0, 2 * math.pi / 20) / exact - 1 == pytest.approx(0.00831, abs=1e-5)


def test_closed_form_rejects_overdamped_zeta():
    with pytest.raises(ex22.InputError, match="zeta"):
        ex22.xi_closed_form_derived(0.8, 1.0, 1.0)


def test_numeric_xi_matches_derived_not_paper(quick_run):
    out, summary = quick_run
    assert (out / "ex22_xi.png").stat().st_size > 0
    rows = summary["rows"]
    assert {r["zeta"] for r in rows} == {0.3}
    for row in rows:
        assert set(row) >= {"zeta", "omega0", "omega_r", "xi", "xi_closed_form_paper", "xi_closed_form_derived"}
        assert abs(row["xi"] / row["xi_closed_form_trapezoid"] - 1) < TRAPEZOID_TOLERANCE
        assert abs(row["xi"] / row["xi_closed_form_derived"] - 1) < CONTINUOUS_TOLERANCE
        # The paper's form is 5.4 % below the derived one at zeta = 0.3: clearly farther away.
        assert abs(row["xi"] / row["xi_closed_form_paper"] - 1) > 4 * abs(row["xi"] / row["xi_closed_form_derived"] - 1)
    assert summary["matches"] == "derived"
    assert summary["solve_seconds"] > 0


def test_solver_failure_exits_non_zero_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(ex22.Ex22Config, "quick", classmethod(
        lambda cls: cls(zetas=(0.3,), omega_rs=(1.0,), periods=10, knots_per_period=20, max_iterations=1,
                        horizon_periods=())))
    out = tmp_path / "run"
    assert ex22.main(["--quick", "--out", str(out)]) == 1
    assert "failed" in capsys.readouterr().err
    assert not out.exists()
