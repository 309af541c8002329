"""Affine output warp (36)-(41): values, linear form, gradients, bounds, bad input."""

import numpy as np
import pytest

from workbench.errors import DimensionError, InputError
from workbench.warps.affine import AffineWarp, conditioning_term, hadamard_ratio


def random_problem(rng, warp, N=40):
    """Random near-identity parameters, samples, outputs, SPD Q and quadrature weights."""
    d, p = warp.dimension, warp.output_dimension
    M = np.eye(d) + 0.3 * rng.normal(size=(d, d))
    c = warp.parameters(M, rng.normal(size=d))
    r_bar = rng.normal(size=(N, p))
    y = rng.normal(size=(N, p))
    B = rng.normal(size=(p, p))
    Q = B @ B.T + p * np.eye(p)
    weights = rng.uniform(0.1, 1.0, size=N)
    return c, r_bar, y, Q, weights


def central_difference(f, c, h):
    g = np.zeros_like(c)
    for i in range(c.size):
        e = np.zeros_like(c)
        e[i] = h
        g[i] = (f(c + e) - f(c - e)) / (2 * h)
    return g


@pytest.mark.parametrize("d,n_points", [(1, 1), (2, 1), (3, 1), (2, 10), (4, 2)])
def test_identity_parameters_give_the_identity_map(d, n_points):
    warp = AffineWarp(d, n_points)
    r_bar = np.random.default_rng(0).normal(size=(7, d * n_points))
    assert np.array_equal(warp.apply(warp.initial_parameters(), r_bar), r_bar)
    assert warp.num_parameters == d * d + d


def test_puppet_warp_applies_one_M_and_z_to_each_point():
    """Ten 2-D points, six parameters: each point is mapped by the same M, z (hand-written loop)."""
    rng = np.random.default_rng(1)
    warp = AffineWarp(2, 10)
    M, z = np.array([[0.8, -0.3], [0.2, 1.1]]), np.array([0.1, -0.4])
    c = warp.parameters(M, z)
    assert c.shape == (6,)
    r_bar = rng.normal(size=(5, 20))
    expected = np.stack([np.concatenate([M @ row[2 * i : 2 * i + 2] + z for i in range(10)]) for row in r_bar])
    # 1e-14: a 2-term dot product of O(1) numbers, so a few ulps.
    np.testing.assert_allclose(warp.apply(c, r_bar), expected, atol=1e-14)


@pytest.mark.parametrize("d,n_points", [(1, 1), (2, 1), (3, 1), (2, 10)])
def test_linear_map_reproduces_apply(d, n_points):
    rng = np.random.default_rng(2)
    warp = AffineWarp(d, n_points)
    c, r_bar, *_ = random_problem(rng, warp)
    A, b = warp.linear_map(r_bar)
    assert A.shape == (r_bar.shape[0], d * n_points, d * d + d)
    # 1e-13: same d-term sums as apply, summed in another order.
    np.testing.assert_allclose(np.einsum("kin,n->ki", A, c) + b, warp.apply(c, r_bar), atol=1e-13)


@pytest.mark.parametrize("d,n_points", [(1, 1), (2, 1), (3, 1), (2, 10)])
def test_tracking_gradient_40_41_matches_finite_differences(d, n_points):
    """The cost is quadratic in c, so central differences have no truncation error; only
    rounding, ~eps |J| / h ~ 1e-16 * 1e3 / 1e-4 = 1e-9 relative to |grad| ~ 1e2: rtol 1e-7."""
    rng = np.random.default_rng(3)
    warp = AffineWarp(d, n_points)
    c, r_bar, y, Q, w = random_problem(rng, warp)
    g = warp.tracking_gradient(c, r_bar, y, Q, w)
    fd = central_difference(lambda cc: warp.tracking_cost(cc, r_bar, y, Q, w), c, 1e-4)
    np.testing.assert_allclose(g, fd, rtol=1e-7, atol=1e-7 * np.abs(fd).max())


@pytest.mark.parametrize("d", [1, 2, 3, 4])
def test_regularizer_gradient_37_40_41_matches_finite_differences(d):
    """h = 1e-5: truncation ~h^2 |T'''| ~ 1e-10 and rounding ~eps |T| / h ~ 1e-10 for these
    well-conditioned M (|T| < 1e3): rtol 1e-6 leaves a 1e4 margin."""
    rng = np.random.default_rng(4 + d)
    warp = AffineWarp(d, alpha=0.7, beta=1.3, gamma=0.4)
    c = warp.parameters(np.eye(d) + 0.3 * rng.normal(size=(d, d)), rng.normal(size=d))
    value, g = warp.regularizer(c)
    fd = central_difference(lambda cc: warp.regularizer(cc)[0], c, 1e-5)
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_regularizer_hand_computed_values():
    """M = diag(2, 1), z = (1, 2): T = 5^2 / 4, (1/2)||M - I||^2 = 1/2, z^T z = 5."""
    warp = AffineWarp(2, alpha=1.0, beta=1.0, gamma=1.0)
    value, grad = warp.regularizer(warp.parameters(np.diag([2.0, 1.0]), [1.0, 2.0]))
    assert value == pytest.approx(25 / 4 + 0.5 + 5, rel=1e-14)
    # dT/dM = 2 T (2 M / 5 - M^-T) = 12.5 * (diag(0.8, 0.4) - diag(0.5, 1)) = diag(3.75, -7.5);
    # beta part (M - I) = diag(1, 0); gamma part 2 z.
    np.testing.assert_allclose(grad, [4.75, 0, 0, -7.5, 2, 4], atol=1e-13)


def test_conditioning_term_is_constant_on_lines_through_the_origin():
    rng = np.random.default_rng(5)
    for d in (1, 2, 3, 5):
        M = rng.normal(size=(d, d))
        T = conditioning_term(M)[0]
        for a in (-3.0, -0.01, 0.5, 1e3):
            # 1e-12: T is computed from singular values, a handful of relative ulps each.
            assert conditioning_term(a * M)[0] == pytest.approx(T, rel=1e-12)


def test_bound_38_holds_on_random_matrices():
    """p^p (smin/smax)^(2p) <= T <= p^p (smax/smin)^(2p), and the sharper AM-GM floor p^p <= T."""
    rng = np.random.default_rng(6)
    for d in (1, 2, 3, 4, 6):
        for _ in range(100):
            M = rng.normal(size=(d, d)) * rng.uniform(0.01, 100)
            s = np.linalg.svd(M, compute_uv=False)
            ratio = (s[-1] / s[0]) ** 2
            T = conditioning_term(M)[0]
            # rtol 1e-10 only absorbs rounding at the equality case d = 1.
            assert d**d * ratio**d <= T * (1 + 1e-10)
            assert d**d <= T * (1 + 1e-10)
            assert T <= d**d / ratio**d * (1 + 1e-10)


def test_bijectivity_accepts_reflections_and_rejects_singular_maps():
    warp = AffineWarp(2)
    report = warp.bijectivity(warp.parameters(np.diag([1.0, -2.0])))
    assert report.bijective and report.num_flipped == 1 and report.min_volume_ratio == pytest.approx(-2.0)
    singular = np.concatenate([np.array([[1.0, 2.0], [2.0, 4.0]]).ravel(), [0, 0]])
    report = warp.bijectivity(singular)
    assert not report.bijective and report.num_collapsed == 1
    assert warp.is_bijective(warp.initial_parameters())


def test_hadamard_ratio_of_orthogonal_and_flat_edge_matrices():
    assert hadamard_ratio(np.diag([3.0, 0.5])) == pytest.approx(1.0)
    assert hadamard_ratio(np.array([[0.0, 1.0], [1.0, 0.0]])) == pytest.approx(-1.0)
    assert hadamard_ratio(np.array([[1.0, 0.0], [0.0, 0.0]])) == 0.0


def test_bad_input_is_rejected_with_clear_errors():
    warp = AffineWarp(2, alpha=1.0)
    with pytest.raises(InputError, match="singular"):
        warp.parameters([[1.0, 2.0], [2.0, 4.0]])
    with pytest.raises(InputError, match="non-finite"):
        warp.parameters([[1.0, np.nan], [0.0, 1.0]])
    with pytest.raises(DimensionError, match=r"expected \(2, 2\)"):
        warp.parameters(np.eye(3))
    with pytest.raises(InputError, match="singular"):
        warp.regularizer(np.array([1.0, 2.0, 2.0, 4.0, 0.0, 0.0]))
    with pytest.raises(DimensionError, match="r_bar"):
        warp.apply(warp.initial_parameters(), np.zeros((4, 3)))
    with pytest.raises(DimensionError, match="c \\(output-warp parameters\\)"):
        warp.apply(np.zeros(5), np.zeros((4, 2)))
    c, r_bar, y, Q, w = random_problem(np.random.default_rng(7), AffineWarp(2))
    with pytest.raises(DimensionError, match="Q"):
        warp.tracking_gradient(c, r_bar, y, np.eye(3), w)
    with pytest.raises(InputError, match="symmetric"):
        warp.tracking_gradient(c, r_bar, y, np.array([[1.0, 1.0], [0.0, 1.0]]), w)
    with pytest.raises(DimensionError, match="y has shape"):
        warp.tracking_gradient(c, r_bar, y[:-1], Q, w)
    with pytest.raises(InputError, match="alpha"):
        AffineWarp(2, alpha=-1.0)
    with pytest.raises(InputError, match="dimension"):
        AffineWarp(0)
