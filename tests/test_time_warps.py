"""Time-warp parametrizations: each against a hand-computable case (paper eqs. 9, 26, 33)."""

import numpy as np
import pytest

from workbench.errors import InputError
from workbench.warps.time import BSplineWarp, LinearWarp, NonparametricWarp, PolynomialWarp, tri, warp_from_parameters

TAU = np.linspace(0.0, 3.0, 31)
ALL_WARPS = [NonparametricWarp(), LinearWarp(), PolynomialWarp(3), BSplineWarp(5)]


@pytest.mark.parametrize("warp", ALL_WARPS, ids=lambda w: w.name)
def test_identity_parameters_give_the_identity_warp(warp):
    v, w = warp.evaluate(warp.identity(TAU), TAU)
    # Exact arithmetic up to rounding: every warp represents v = 1 exactly.
    np.testing.assert_allclose(v, 1.0, atol=1e-12)
    np.testing.assert_allclose(w, TAU, atol=1e-12)


def test_linear_warp_is_xi_tau():
    v, w = LinearWarp().evaluate(np.array([2.5]), TAU)
    np.testing.assert_allclose(v, 2.5)
    np.testing.assert_allclose(w, 2.5 * TAU, atol=1e-12)


def test_polynomial_warp_matches_its_formula():
    xi = np.array([0.5, 0.2, -0.01])
    v, w = PolynomialWarp(3).evaluate(xi, TAU)
    np.testing.assert_allclose(w, 0.5 * TAU + 0.2 * TAU**2 - 0.01 * TAU**3, atol=1e-12)
    np.testing.assert_allclose(v, 0.5 + 0.4 * TAU - 0.03 * TAU**2, atol=1e-12)


def test_polynomial_warp_with_negative_rate_is_refused():
    with pytest.raises(InputError, match="v_1"):
        PolynomialWarp(2).check_parameters(np.array([1.0, -1.0]), TAU, v_min=0.01)


def test_bspline_basis_is_the_triangle_function_and_w_is_its_exact_integral():
    assert tri(np.array([-2.0, -0.5, 0.0, 0.25, 1.0]).tolist()).tolist() == [0.0, 0.5, 1.0, 0.75, 0.0]
    warp = BSplineWarp(4)
    xi = np.array([1.0, 2.0, 0.5, 3.0])
    fine = np.linspace(0.0, 3.0, 30001)
    v_fine, _ = warp.evaluate(xi, fine)
    v, w = warp.evaluate(xi, TAU)
    # Nodes at tau = 0, 1, 2, 3: v interpolates xi there.
    np.testing.assert_allclose(v[[0, 10, 20, 30]], xi, atol=1e-12)
    # Exact integral vs a fine trapezoid of the same piecewise-linear v (error ~ h^2 = 1e-8).
    w_fine = np.concatenate([[0.0], np.cumsum(np.diff(fine) * (v_fine[1:] + v_fine[:-1]) / 2)])
    np.testing.assert_allclose(w, np.interp(TAU, fine, w_fine), atol=1e-8)


def test_nonparametric_warp_integrates_by_the_trapezoid_rule():
    v = 1.0 + TAU**2
    _, w = NonparametricWarp().evaluate(v, TAU)
    h = TAU[1] - TAU[0]
    np.testing.assert_allclose(w[-1], h * (v.sum() - (v[0] + v[-1]) / 2), rtol=1e-12)


def test_fit_recovers_parameters():
    warp = BSplineWarp(6)
    xi = np.linspace(0.5, 2.0, 6)
    v, _ = warp.evaluate(xi, TAU)
    np.testing.assert_allclose(warp.fit(v, TAU), xi, atol=1e-10)


def test_unknown_warp_name_is_refused():
    with pytest.raises(InputError, match="unknown time warp"):
        warp_from_parameters("cubic")
    with pytest.raises(InputError):
        BSplineWarp(1)
    with pytest.raises(InputError):
        PolynomialWarp(0)
