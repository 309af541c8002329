"""The PNG frame strip is written, shows something, and checks its shapes."""

import numpy as np
import pytest

from workbench.errors import DimensionError
from workbench.marionette.system import Marionette
from workbench.plots.marionette import plot_marionette_strip


def test_strip_is_written_and_not_blank(tmp_path):
    import matplotlib.image as mpimg

    system = Marionette()
    qs = np.zeros((5, 11))
    qs[:, 2] = np.linspace(0, 0.5, 5)  # the head rod tips over
    points = np.stack([system.points(q) for q in qs])
    handles = np.tile(np.array([[0.2, 0.5], [-0.2, 0.5], [0.1, 0.2], [-0.1, 0.2]]), (5, 1, 1))
    path = plot_marionette_strip(
        tmp_path / "strip.png", np.arange(5) * 0.1, points, handles, reference_points=points + 0.1, num_frames=3
    )
    image = mpimg.imread(path)
    assert image.shape[1] > image.shape[0]  # a strip: wider than tall
    assert image[..., :3].std() > 0.05  # drawn lines, not a blank canvas


def test_strip_refuses_mismatched_shapes(tmp_path):
    with pytest.raises(DimensionError, match="points must be"):
        plot_marionette_strip(tmp_path / "x.png", np.arange(3), np.zeros((3, 9, 2)), np.zeros((3, 4, 2)))
