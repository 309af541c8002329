"""Kuhn triangulation: counts, volumes, barycentric lookup, boxes, bad input."""

import math

import numpy as np
import pytest

from workbench.errors import DimensionError, InputError
from workbench.warps.triangulation import KuhnTriangulation


@pytest.mark.parametrize("cells", [(3,), (2, 3), (2, 1, 2), (1, 1, 1, 2)])
def test_simplices_tile_the_box(cells):
    """p! simplices per cell, each of volume prod(h)/p! and positive orientation up to the
    permutation's sign, together exactly the box volume."""
    p = len(cells)
    tri = KuhnTriangulation(tuple(-np.arange(1, p + 1.0)), tuple(np.arange(1, p + 1.0) * 0.5), cells)
    assert tri.simplices.shape == (int(np.prod(cells)) * math.factorial(p), p + 1)
    volumes = np.abs(np.linalg.det(tri.input_edge_matrices)) / math.factorial(p)
    # 1e-12: determinants of O(1) matrices.
    np.testing.assert_allclose(volumes, np.prod(tri.spacing) / math.factorial(p), rtol=1e-12)
    box = np.prod(np.subtract(tri.upper, tri.lower))
    assert volumes.sum() == pytest.approx(box, rel=1e-12)


def test_two_dimensional_edges_are_sides_and_one_diagonal_per_cell():
    """n x m cells: n(m+1) + (n+1)m sides plus nm diagonals (Fig. 1)."""
    tri = KuhnTriangulation((0.0, 0.0), (1.0, 1.0), (3, 2))
    n, m = 3, 2
    assert len(tri.edges) == n * (m + 1) + (n + 1) * m + n * m
    assert np.all(tri.edges[:, 0] < tri.edges[:, 1])


@pytest.mark.parametrize("p", [1, 2, 3, 4])
def test_barycentric_coordinates_reconstruct_the_samples(p):
    rng = np.random.default_rng(p)
    tri = KuhnTriangulation((-1.0,) * p, (2.0,) * p, 3)
    r = rng.uniform(-1, 2, size=(200, p))
    r[:5] = tri.vertices[rng.integers(0, tri.num_vertices, 5)]  # vertices and box corners too
    simplex, vid, beta = tri.locate(r)
    assert np.all(beta >= -1e-15)
    np.testing.assert_allclose(beta.sum(axis=1), 1.0, atol=1e-14)
    # 1e-14: convex combinations of O(1) vertex coordinates.
    np.testing.assert_allclose(np.einsum("kj,kja->ka", beta, tri.vertices[vid]), r, atol=1e-14)
    assert np.array_equal(tri.simplices[simplex], vid)


def test_covering_box_contains_samples_with_margin_and_handles_flat_axes():
    r = np.array([[0.0, 5.0], [2.0, 5.0], [1.0, 5.0]])
    tri = KuhnTriangulation.covering(r, 4, margin=0.25)
    assert tri.lower == (-0.5, 3.5) and tri.upper == (2.5, 6.5)
    tri.locate(r)  # inside, no error


def test_samples_outside_the_box_are_named():
    tri = KuhnTriangulation((0.0, 0.0), (1.0, 1.0), 2)
    with pytest.raises(InputError, match=r"2 reference sample\(s\).*r_bar\[1\] = \[1.5, 0.5\]"):
        tri.locate(np.array([[0.5, 0.5], [1.5, 0.5], [-0.1, 0.0]]))


def test_bad_boxes_are_rejected():
    with pytest.raises(InputError, match="degenerate on axis 1"):
        KuhnTriangulation((0.0, 1.0), (1.0, 1.0), 2)
    with pytest.raises(InputError, match="cells must be integers >= 1"):
        KuhnTriangulation((0.0, 0.0), (1.0, 1.0), 0)
    with pytest.raises(DimensionError, match="corners disagree"):
        KuhnTriangulation((0.0, 0.0), (1.0,), 2)
    with pytest.raises(DimensionError, match="cells"):
        KuhnTriangulation((0.0, 0.0), (1.0, 1.0), (2, 2, 2))
    with pytest.raises(DimensionError, match="non-empty"):
        KuhnTriangulation((), (), 1)
    with pytest.raises(InputError, match="MAX_SIMPLICES"):
        KuhnTriangulation((0.0,) * 6, (1.0,) * 6, 10)
    with pytest.raises(DimensionError, match="r_bar"):
        KuhnTriangulation.covering(np.zeros((0, 2)), 2)
