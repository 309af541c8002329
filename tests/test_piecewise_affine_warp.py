"""Piecewise-affine output warp (47)-(51): identity, affine case, gradients, bijectivity, bad input."""

import numpy as np
import pytest

from workbench.errors import DimensionError, InputError
from workbench.warps.affine import AffineWarp
from workbench.warps.piecewise_affine import PiecewiseAffineWarp
from workbench.warps.triangulation import KuhnTriangulation


def central_difference(f, c, h):
    g = np.zeros_like(c)
    for i in range(c.size):
        e = np.zeros_like(c)
        e[i] = h
        g[i] = (f(c + e) - f(c - e)) / (2 * h)
    return g


def random_warp(p, seed, cells=3, jitter=0.15, **fields):
    """A warp covering random samples, with vertices jittered by ``jitter`` cell sizes (stays bijective)."""
    rng = np.random.default_rng(seed)
    r_bar = rng.uniform(-1, 1, size=(60, p))
    warp = PiecewiseAffineWarp.covering(r_bar, cells, 0.1, **fields)
    X = warp.triangulation.vertices + jitter * warp.triangulation.spacing * rng.uniform(
        -1, 1, size=(warp.triangulation.num_vertices, p)
    )
    return warp, warp.parameters_from_vertices(X), r_bar, rng


@pytest.mark.parametrize("p", [1, 2, 3])
def test_identity_parameters_give_the_identity_map(p):
    warp, _, r_bar, _ = random_warp(p, 0)
    # 1e-15: barycentric combination of vertices that reproduce r_bar up to a few ulps.
    np.testing.assert_allclose(warp.apply(warp.initial_parameters(), r_bar), r_bar, atol=1e-15)
    report = warp.bijectivity(warp.initial_parameters())
    assert report.bijective and report.min_volume_ratio == pytest.approx(1.0)


@pytest.mark.parametrize("p", [1, 2, 3])
def test_affine_image_of_the_grid_equals_the_affine_warp(p):
    warp, _, r_bar, rng = random_warp(p, 1)
    M, z = np.eye(p) + 0.4 * rng.normal(size=(p, p)), rng.normal(size=p)
    affine = AffineWarp(p)
    np.testing.assert_allclose(
        warp.apply(warp.parameters_from_affine(M, z), r_bar), affine.apply(affine.parameters(M, z), r_bar), atol=1e-12
    )


@pytest.mark.parametrize("p", [1, 2, 3])
def test_linear_map_dense_and_sparse_reproduce_apply(p):
    warp, c, r_bar, _ = random_warp(p, 2)
    A, b = warp.linear_map(r_bar)
    assert A.shape == (r_bar.shape[0], p, warp.num_parameters)
    assert np.count_nonzero(A[0]) <= (p + 1) * p
    # 1e-14: the same p+1-term sums as apply.
    np.testing.assert_allclose(np.einsum("kan,n->ka", A, c) + b, warp.apply(c, r_bar), atol=1e-14)
    A_s, b_s = warp.linear_map_sparse(r_bar)
    np.testing.assert_allclose(A_s.toarray(), A.reshape(-1, warp.num_parameters), atol=0)
    np.testing.assert_allclose(A_s @ c + b_s, warp.apply(c, r_bar).ravel(), atol=1e-14)


def test_warp_is_continuous_across_simplex_faces():
    """Samples straddling the cell and diagonal faces map to points 2e-9 x Lipschitz apart."""
    warp, c, _, _ = random_warp(2, 3, jitter=0.3)
    h = warp.triangulation.spacing
    x_face = warp.triangulation.lower[0] + h[0]
    y = np.linspace(warp.triangulation.lower[1] + 0.01, warp.triangulation.upper[1] - 0.01, 50)
    left = warp.apply(c, np.column_stack([np.full_like(y, x_face - 1e-9), y]))
    right = warp.apply(c, np.column_stack([np.full_like(y, x_face + 1e-9), y]))
    assert np.max(np.abs(left - right)) < 1e-8
    # The diagonal of the first cell, u_1 = u_2.
    t = np.linspace(0.01, 0.99, 50)[:, None]
    on = np.asarray(warp.triangulation.lower) + t * h
    above = warp.apply(c, on + [-1e-9, 1e-9])
    below = warp.apply(c, on + [1e-9, -1e-9])
    assert np.max(np.abs(above - below)) < 1e-8


@pytest.mark.parametrize("p", [1, 2, 3])
def test_tracking_gradient_51_matches_finite_differences(p):
    """Quadratic in c: central differences are exact up to rounding ~eps |J| / h ~ 1e-10: rtol 1e-7."""
    warp, c, r_bar, rng = random_warp(p, 4)
    y = rng.normal(size=r_bar.shape)
    B = rng.normal(size=(p, p))
    Q = B @ B.T + np.eye(p)
    w = rng.uniform(0.1, 1, size=r_bar.shape[0])
    g = warp.tracking_gradient(c, r_bar, y, Q, w)
    fd = central_difference(lambda cc: warp.tracking_cost(cc, r_bar, y, Q, w), c, 1e-4)
    np.testing.assert_allclose(g, fd, rtol=1e-7, atol=1e-7 * np.abs(fd).max())


@pytest.mark.parametrize("p", [1, 2, 3])
def test_spring_gradient_49_50_matches_finite_differences(p):
    """h = 1e-6 on a smooth energy of O(1) edges: truncation ~h^2 and rounding ~eps / h ~ 1e-10: rtol 1e-6."""
    rng = np.random.default_rng(5)
    B = rng.normal(size=(p, p))
    warp, c, _, _ = random_warp(p, 5, jitter=0.3, K=B @ B.T + np.eye(p))
    value, g = warp.spring_energy(c)
    assert value > 0
    fd = central_difference(lambda cc: warp.spring_energy(cc)[0], c, 1e-6)
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_spring_energy_of_one_stretched_edge_by_hand():
    """One cell [0, 1], output vertices 0 and 2: (2 - 1)^2 / 2 = 0.5; pulling V_1 outward costs more,
    so dJ/dV_1 = +1 (the paper's (49) as printed would give -1: it is the spring force)."""
    warp = PiecewiseAffineWarp(KuhnTriangulation((0.0,), (1.0,), 1))
    value, g = warp.spring_energy(np.array([0.0, 2.0]))
    assert value == pytest.approx(0.5)
    np.testing.assert_allclose(g, [-1.0, 1.0])


@pytest.mark.parametrize("p", [2, 3])
def test_conditioning_gradient_matches_finite_differences(p):
    """h = 1e-6, T(M_i) ~ p^p with well-conditioned simplices: rounding ~eps T S / h ~ 1e-8 of |grad|: rtol 1e-5."""
    warp, c, _, _ = random_warp(p, 6, cells=2, conditioning_weight=0.5)
    value, g = warp.regularizer(c)
    fd = central_difference(lambda cc: warp.regularizer(cc)[0], c, 1e-6)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-5 * np.abs(fd).max())


def test_conditioning_term_of_a_uniform_scaling_is_its_floor():
    """Every M_i = 3 I: T = p^p per simplex, gradient 0 (conformal maps minimise (37)'s first term)."""
    warp = PiecewiseAffineWarp.covering(
        np.array([[0.0, 0.0], [1.0, 2.0]]), (2, 3), spring_weight=0.0, conditioning_weight=1.0
    )
    value, g = warp.regularizer(warp.parameters_from_affine(3 * np.eye(2), np.zeros(2)))
    assert value == pytest.approx(4.0 * warp.triangulation.num_simplices)
    assert np.abs(g).max() < 1e-12


def test_bijectivity_catches_a_folded_and_a_collapsed_grid():
    warp = PiecewiseAffineWarp(KuhnTriangulation((0.0, 0.0), (3.0, 3.0), 3))
    X = warp.triangulation.vertices.copy()
    centre = int(np.flatnonzero(np.all(X == [1.0, 1.0], axis=1))[0])
    folded = X.copy()
    folded[centre] = [2.6, 2.6]  # past its neighbours: the triangles round it flip
    report = warp.bijectivity(warp.parameters_from_vertices(folded))
    assert not report.bijective and report.num_flipped > 0 and report.min_volume_ratio < 0
    assert not warp.is_bijective(warp.parameters_from_vertices(folded))
    collapsed = X.copy()
    collapsed[centre] = [2.0, 1.5]  # onto the edge (2,1)-(2,2): the triangle (1,1),(2,1),(2,2) goes flat
    report = warp.bijectivity(warp.parameters_from_vertices(collapsed))
    assert not report.bijective and report.num_collapsed >= 1
    assert report.as_dict()["num_simplices"] == 18


def test_bad_input_is_rejected_with_clear_errors():
    warp = PiecewiseAffineWarp(KuhnTriangulation((0.0, 0.0), (1.0, 1.0), 2))
    with pytest.raises(InputError, match=r"r_bar\[0\]"):
        warp.apply(warp.initial_parameters(), np.array([[2.0, 0.5]]))
    with pytest.raises(DimensionError, match="r_bar"):
        warp.apply(warp.initial_parameters(), np.zeros((3, 3)))
    with pytest.raises(DimensionError, match="vertex_positions"):
        warp.parameters_from_vertices(np.zeros((4, 2)))
    with pytest.raises(InputError, match="positive definite"):
        PiecewiseAffineWarp(warp.triangulation, K=np.diag([1.0, -1.0]))
    with pytest.raises(DimensionError, match="K"):
        PiecewiseAffineWarp(warp.triangulation, K=np.eye(3))
    with pytest.raises(InputError, match="conditioning_weight"):
        PiecewiseAffineWarp(warp.triangulation, conditioning_weight=-1.0)
    flat = warp.triangulation.vertices.copy()
    flat[:, 1] = 0.0
    with pytest.raises(InputError, match="collapsed"):
        PiecewiseAffineWarp(warp.triangulation, conditioning_weight=1.0).regularizer(flat.ravel())
