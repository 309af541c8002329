"""Example 2.4 study: b-spline warps approach the nonparametric optimum from above as K grows."""

import json

import pytest

from studies import ex24

# The K = 4, 8, 16, 32 spaces are not nested, and the b-spline w is integrated exactly where the
# nonparametric one uses the trapezoid rule: allow 1e-3 of the cost (measured steps are >= 2.5e-3).
RELATIVE_TOLERANCE = 1e-3


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("ex24") / "run"
    assert ex24.main(["--quick", "--out", str(out)]) == 0
    assert (out / "ex24_cost.png").stat().st_size > 0
    return json.loads((out / "summary.json").read_text())


def test_cost_non_increasing_in_K(summary):
    rows = summary["rows"]
    assert [r["K"] for r in rows] == [4, 8, 16, 32]
    for coarse, fine in zip(rows, rows[1:]):
        assert fine["cost"] <= coarse["cost"] * (1 + RELATIVE_TOLERANCE)


def test_b_spline_never_beats_nonparametric(summary):
    J = summary["nonparametric_cost"]
    for row in summary["rows"]:
        assert row["cost"] >= J * (1 - RELATIVE_TOLERANCE)
        assert row["solve_seconds"] > 0


def test_warping_pays_on_this_problem(summary):
    # The identity warp (the initial guess, zero input) is far worse than the optimum.
    assert summary["nonparametric_cost"] < 0.9 * summary["identity_warp_cost"]
