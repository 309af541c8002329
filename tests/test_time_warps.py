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


# ------------------------------------------------------------ theta_bounds: what solvers ask a warp

#: (warp, box, inner_box) on TAU (31 knots on [0, 3], spacing 0.1): b-spline nodes at (i-1) 3/(K-1),
#: all knots for K = 4 (spacing 1) and K = 7 (0.5), not for K = 5 (0.75: 0.75 and 2.25 fall between knots).
BOUND_FLAGS = [
    (NonparametricWarp(), True, True),
    (LinearWarp(), True, True),
    (BSplineWarp(4), True, True),
    (BSplineWarp(7), True, True),
    (BSplineWarp(5), False, True),
    (PolynomialWarp(1), True, True),  # w = xi tau: the linear warp again, and the flags say so
    (PolynomialWarp(3), False, False),
]


@pytest.mark.parametrize("warp, box, inner", BOUND_FLAGS, ids=lambda w: getattr(w, "name", None))
def test_theta_bounds_flags_for_each_warp(warp, box, inner):
    bounds = warp.theta_bounds(TAU, 0.2, 3.0)
    assert (bounds.box, bounds.inner_box) == (box, inner)
    B, _ = warp.matrices(TAU)
    np.testing.assert_array_equal(bounds.A, B)  # no warp here has a zero row
    np.testing.assert_array_equal(bounds.lower, 0.2)
    np.testing.assert_array_equal(bounds.upper, 3.0)
    if inner:
        np.testing.assert_array_equal(bounds.theta_lower, np.full(B.shape[1], 0.2))
        np.testing.assert_array_equal(bounds.theta_upper, np.full(B.shape[1], 3.0))
    else:
        assert bounds.theta_lower is None and bounds.theta_upper is None
        with pytest.raises(InputError, match="inner box"):
            bounds.clip(warp.identity(TAU))
    unbounded = warp.theta_bounds(TAU, 0.2)
    assert np.all(unbounded.upper == np.inf) and (not inner or np.all(unbounded.theta_upper == np.inf))


def _random_thetas(num_theta, rng, count=400):
    """Uniform on [0, 3.5] (around the bounds [0.2, 3]) and, half of them, clipped onto the box (entries on its faces)."""
    thetas = rng.uniform(0.0, 3.5, (count, num_theta))
    thetas[::2] = np.clip(thetas[::2] + rng.normal(0.0, 0.3, thetas[::2].shape), 0.2, 3.0)
    return thetas


@pytest.mark.parametrize("warp", [w for w, box, _ in BOUND_FLAGS if box], ids=lambda w: w.name)
def test_box_warps_rows_and_box_accept_the_same_thetas(warp):
    """``.box``: the rows hold (to the solvers' 1e-12 slack) exactly when the simple bounds do, on random thetas."""
    bounds = warp.theta_bounds(TAU, 0.2, 3.0)
    rng = np.random.default_rng(3)
    thetas = _random_thetas(bounds.A.shape[1], rng)
    rows = np.array([bounds.feasible(theta) for theta in thetas])
    box = np.all((thetas >= bounds.theta_lower) & (thetas <= bounds.theta_upper), axis=1)
    np.testing.assert_array_equal(rows, box)
    assert rows.any() and not rows.all()  # both answers occur: the comparison means something


def test_inner_box_implies_the_rows_but_not_conversely():
    """BSplineWarp(5) on TAU: the box is inside the feasible set, and a theta below v_min at an off-knot node is feasible."""
    warp = BSplineWarp(5)
    bounds = warp.theta_bounds(TAU, 0.2, 3.0)
    rng = np.random.default_rng(4)
    thetas = _random_thetas(5, rng)
    box = np.all((thetas >= 0.2) & (thetas <= 3.0), axis=1)
    rows = np.array([bounds.feasible(theta) for theta in thetas])
    assert box.any() and np.all(rows[box])  # box => rows
    np.testing.assert_array_equal(bounds.clip(thetas[0]), np.clip(thetas[0], 0.2, 3.0))
    # The second node sits at tau = 0.75, between the knots 0.7 and 0.8, where v = 14/15 theta[1] + 1/15 (a neighbour).
    theta = np.array([1.0, 0.19, 1.0, 1.0, 1.0])
    assert bounds.feasible(theta) and not np.all(theta >= 0.2)


def test_parameter_metric_is_l2_for_knot_values_and_euclidean_otherwise():
    """The nonparametric warp's theta are knot values: trapezoid weights (they integrate 1 to T); others: ones."""
    weights = NonparametricWarp().parameter_metric(TAU)
    assert weights.sum() == pytest.approx(TAU[-1], rel=1e-14)
    np.testing.assert_allclose(weights[[0, 1, -1]], [0.05, 0.1, 0.05], rtol=1e-12)
    for warp in (LinearWarp(), PolynomialWarp(3), BSplineWarp(5)):
        np.testing.assert_array_equal(warp.parameter_metric(TAU), np.ones(warp.num_parameters(TAU.size)))


def test_only_the_polynomial_warp_declares_a_polynomial_degree():
    """What polynomial_gradient_via_nu (Theorem 2.2) asks for: theta are the monomial coefficients of (26)."""
    assert PolynomialWarp(3).polynomial_degree == 3
    for warp in (NonparametricWarp(), LinearWarp(), BSplineWarp(5)):
        assert getattr(warp, "polynomial_degree", None) is None
