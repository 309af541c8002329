"""Shared output-warp helpers: the quadrature tracking cost, argument checks, the report."""

import numpy as np
import pytest

from workbench.errors import DimensionError, InputError
from workbench.warps.affine import AffineWarp
from workbench.warps.output import BijectivityReport, check_samples, check_weight_matrix


def test_tracking_cost_by_hand():
    """Identity warp, two samples: w_1 e_1^T Q e_1 + w_2 e_2^T Q e_2 with e = y - r_bar."""
    warp = AffineWarp(2)
    r_bar = np.array([[0.0, 0.0], [1.0, 1.0]])
    y = np.array([[1.0, 0.0], [1.0, 3.0]])
    Q = np.diag([2.0, 3.0])
    cost = warp.tracking_cost(warp.initial_parameters(), r_bar, y, Q, np.array([0.5, 0.25]))
    assert cost == pytest.approx(0.5 * 2.0 + 0.25 * 3.0 * 4.0)


def test_argument_checks():
    assert check_samples("r_bar", [1.0, 2.0], 2).shape == (1, 2)
    with pytest.raises(DimensionError, match=r"expected \(N, 3\)"):
        check_samples("r_bar", np.zeros((4, 2)), 3)
    with pytest.raises(InputError, match="non-finite"):
        check_samples("r_bar", [[np.inf, 0.0]], 2)
    with pytest.raises(InputError, match="symmetric"):
        check_weight_matrix("Q", [[1.0, 2.0], [0.0, 1.0]], 2)
    warp = AffineWarp(1)
    with pytest.raises(InputError, match="non-negative"):
        warp.tracking_cost(warp.initial_parameters(), [[0.0], [1.0]], [[0.0], [1.0]], [[1.0]], [1.0, -1.0])
    with pytest.raises(DimensionError, match="weights"):
        warp.tracking_cost(warp.initial_parameters(), [[0.0], [1.0]], [[0.0], [1.0]], [[1.0]], [1.0])


def test_report_as_dict_has_plain_types():
    d = BijectivityReport(np.bool_(True), np.float64(0.5), 0, 0, 3).as_dict()
    assert d == {"bijective": True, "min_volume_ratio": 0.5, "num_flipped": 0, "num_collapsed": 0, "num_simplices": 3}
    assert type(d["bijective"]) is bool and type(d["min_volume_ratio"]) is float
