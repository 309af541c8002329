"""Warp drawings: the drawn lines are the warp's images of the grid and the frames' axes."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from workbench.errors import DimensionError, InputError  # noqa: E402
from workbench.plots.warps import plot_affine_frames, plot_warped_grid  # noqa: E402
from workbench.warps.affine import AffineWarp  # noqa: E402
from workbench.warps.piecewise_affine import PiecewiseAffineWarp  # noqa: E402
from workbench.warps.triangulation import KuhnTriangulation  # noqa: E402


def test_warped_grid_lines_are_the_images_of_the_grid_lines():
    warp = PiecewiseAffineWarp(KuhnTriangulation((0.0, 0.0), (2.0, 1.0), (4, 2)))
    rng = np.random.default_rng(0)
    c = warp.initial_parameters() + 0.05 * rng.normal(size=warp.num_parameters)
    fig, ax = plt.subplots()
    r_bar = np.column_stack([np.linspace(0.1, 1.9, 20), np.full(20, 0.5)])
    artists = plot_warped_grid(ax, warp, c, r_bar=r_bar, y=r_bar + 0.1)
    assert len(artists) == 5 + 3  # one per vertex line of the grid
    first = np.column_stack(artists[0].get_data())  # the line x = 0
    expected = warp.apply(c, np.column_stack([np.zeros(40), np.linspace(0, 1, 40)]))
    np.testing.assert_allclose(first, expected, atol=1e-15)
    plt.close(fig)


def test_affine_warp_grid_needs_a_box_and_a_2d_warp():
    fig, ax = plt.subplots()
    warp = AffineWarp(2)
    with pytest.raises(InputError, match="box"):
        plot_warped_grid(ax, warp, warp.initial_parameters())
    c = warp.parameters(np.array([[0.0, -1.0], [1.0, 0.0]]))
    artists = plot_warped_grid(ax, warp, c, box=((0, 0), (1, 1)), lines=(3, 3))
    x, y = artists[0].get_data()  # the line x = 0 rotated by 90 degrees lies on y = 0, x <= 0
    np.testing.assert_allclose(y, 0, atol=1e-15)
    assert np.all(np.asarray(x) <= 1e-15)
    with pytest.raises(DimensionError, match="2-D"):
        plot_warped_grid(ax, AffineWarp(3), AffineWarp(3).initial_parameters(), box=((0,) * 3, (1,) * 3))
    plt.close(fig)


def test_affine_frames_draw_the_columns_of_M_at_z_and_bold_the_cheapest():
    fig, ax = plt.subplots()
    Ms = [np.eye(2), np.array([[2.0, 0.0], [0.5, 1.0]])]
    zs = [np.zeros(2), np.array([1.0, -1.0])]
    artists = plot_affine_frames(ax, Ms, zs, costs=[3.0, 1.0])
    x, y = artists[1][0].get_data()
    assert list(x) == [1.0, 3.0] and list(y) == [-1.0, -0.5]
    assert artists[1][0].get_linewidth() > artists[0][0].get_linewidth()
    with pytest.raises(DimensionError):
        plot_affine_frames(ax, Ms, zs[:1])
    plt.close(fig)
