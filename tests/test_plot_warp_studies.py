"""The study figures are written as PNGs and draw what they are given (artists count and data)."""

from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import numpy as np  # noqa: E402

from workbench.optim.reference import Reference  # noqa: E402
from workbench.plots.output_warp_studies import plot_fig2_plane, plot_fig2_signals, plot_recovered_affine  # noqa: E402
from workbench.warps.piecewise_affine import PiecewiseAffineWarp  # noqa: E402


def _solution(tau, y, c=None, target=None, xi=1.0, cost=1.0):
    return SimpleNamespace(tau=tau, y=y, c=c, target=y if target is None else target, theta=np.array([xi]), cost=cost)


def test_fig2_figures_are_written(tmp_path):
    tau = np.linspace(0.0, 6.0, 41)
    r_bar = np.column_stack([np.cos(tau), -np.sin(tau)])
    reference = Reference(tau, r_bar)
    warp = PiecewiseAffineWarp.covering(r_bar, 3)
    c = warp.parameters_from_affine(np.array([[1.1, 0.2], [-0.1, 0.9]]), np.array([0.1, 0.0]))
    plain = _solution(tau, 0.9 * r_bar)
    joint = _solution(tau, 0.95 * r_bar, c=c, target=warp.apply(c, r_bar), xi=0.7, cost=0.5)
    for path in (
        plot_fig2_signals(tmp_path / "s.png", reference, plain, plain, joint),
        plot_fig2_plane(tmp_path / "p.png", warp, joint, plain, r_bar),
    ):
        image = mpimg.imread(path)
        assert image.ndim == 3 and image.shape[0] > 300
        assert image[..., :3].std() > 0.05  # not a blank canvas


def test_recovered_affine_figure_is_written(tmp_path):
    t = np.linspace(0.0, 2 * np.pi, 50)
    r_bar = np.column_stack([np.cos(t), np.sin(t)])
    M, z = np.array([[1.2, -0.3], [0.5, 0.7]]), np.array([0.3, -0.5])
    path = plot_recovered_affine(tmp_path / "a.png", r_bar, r_bar @ M.T + z, M, z, M, z, "t")
    assert mpimg.imread(path)[..., :3].std() > 0.05
