"""1-NN classification: the archive's Euclidean and DTW figures reproduced, the DTW kernel equals dtaidistance's,
and exact pruning (LB_Keogh, the warped distance's band) never changes the answer."""

import math

import numpy as np
import pytest
from dtaidistance import dtw

from workbench.compare.datasets import load_dataset
from workbench.compare.nearest_neighbour import (
    DTW,
    Euclidean,
    Warped,
    dtw_cost,
    keogh_envelope,
    lb_keogh,
    learn_window,
    one_nearest_neighbour,
    resample,
    warped_lower_bound,
)
from workbench.compare.warp_dp import dp_warped_distance


def _accuracy(name, metric, **kwargs):
    d = load_dataset(name)
    return one_nearest_neighbour(d.train, d.test, metric, **kwargs).accuracy(d.train_labels, d.test_labels)


# The UCR 2018 archive's table: error rates 0.0867 (GunPoint ED), 0.0447 (ItalyPowerDemand ED),
# 0.0933 (GunPoint full-window DTW): 13/150, 46/1029, 14/150 test series misclassified.
@pytest.mark.parametrize("name, wrong", [("GunPoint", 13), ("ItalyPowerDemand", 46)])
def test_euclidean_reproduces_the_archive_exactly(name, wrong):
    n = len(load_dataset(name).test)
    assert _accuracy(name, Euclidean()) == pytest.approx((n - wrong) / n, abs=1e-12)


def test_full_window_dtw_reproduces_the_archive_on_gunpoint():
    assert _accuracy("GunPoint", DTW(None)) == pytest.approx(136 / 150, abs=1e-12)  # the archive's 0.907


def test_the_dtw_kernel_is_dtaidistances_squared_distance_in_and_out_of_a_band():
    rng = np.random.default_rng(3)
    for n, m in ((30, 30), (25, 31)):
        a, b = rng.standard_normal(n), rng.standard_normal(m)
        assert dtw_cost(a[:, None], b[:, None]) == pytest.approx(dtw.distance(a, b) ** 2, rel=1e-12)
        for window in (0, 2, 7):  # dtaidistance's window w allows |i - j| < w (equal lengths)
            if n == m:
                expected = dtw.distance(a, b, window=window + 1) ** 2
                assert dtw_cost(a[:, None], b[:, None], window) == pytest.approx(expected, rel=1e-12)


def test_lb_keogh_is_below_dtw_and_early_abandoning_only_returns_inf_above_the_cutoff():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a, b = rng.standard_normal((40, 2)), rng.standard_normal((40, 2))
        for window in (0, 3, 40):
            value = dtw_cost(a, b, window)
            assert lb_keogh(a, keogh_envelope(b, window)) <= value + 1e-12
            assert dtw_cost(a, b, window, cutoff=value) == value  # the cutoff is strict
            assert dtw_cost(a, b, window, cutoff=0.5 * value) == math.inf


@pytest.mark.parametrize("metric", [DTW(None), DTW(5)])
def test_lb_keogh_pruning_never_changes_the_answer(metric):
    d = load_dataset("ArrowHead").subset(test=40)
    pruned = one_nearest_neighbour(d.train, d.test, metric, prune=True)
    full = one_nearest_neighbour(d.train, d.test, metric, prune=False)
    assert np.array_equal(pruned.nearest, full.nearest) and np.array_equal(pruned.distance, full.distance)
    assert pruned.pruned.sum() > 0 and full.pruned.sum() == 0
    assert np.all(pruned.evaluated + pruned.pruned == len(d.train))


def test_the_warped_band_bound_is_below_the_solved_distance():
    rng = np.random.default_rng(1)
    t = np.linspace(0, 1, 60)
    for _ in range(20):
        a = np.sin(2 * np.pi * (t + rng.uniform(0, 0.3))) + 0.1 * rng.standard_normal(60)
        b = np.sin(2 * np.pi * (t**1.3 + rng.uniform(0, 0.3)))
        for R_v in (0.01, 1.0):
            value = dp_warped_distance(a, b, R_v=R_v).value
            for cutoff in (value, 2 * value, math.inf):
                assert warped_lower_bound(a[:, None], b[:, None], R_v, cutoff=cutoff) <= value * (1 + 1e-12)


def test_warped_pruning_never_changes_the_answer():
    d = load_dataset("GunPoint").subset(test=8, train=20)
    metric = Warped(dp_warped_distance, R_v=0.1)
    pruned = one_nearest_neighbour(d.train, d.test, metric, prune=True)
    full = one_nearest_neighbour(d.train, d.test, metric, prune=False)
    assert np.array_equal(pruned.nearest, full.nearest) and np.array_equal(pruned.distance, full.distance)
    assert pruned.pruned.sum() > 0


def test_leave_one_out_learns_the_archives_window_on_gunpoint():
    d = load_dataset("GunPoint")
    percent, window, accuracies, _ = learn_window(d.train, d.train_labels)
    assert (percent, window) == (0.0, 0)  # the archive's learned window for GunPoint is 0 %
    # the cached/pruned search agrees with a plain leave-one-out at a few windows
    for p in (0, 3, 10):
        r = int(np.floor(p / 100 * 150 + 1e-9))
        plain = one_nearest_neighbour(d.train, d.train, DTW(r), exclude=list(range(50)), prune=False)
        assert accuracies[p] == pytest.approx(plain.accuracy(d.train_labels, d.train_labels), abs=1e-12)


def test_resampling_keeps_the_ends_and_a_linear_signal():
    x = np.linspace(2.0, 5.0, 7)[:, None]
    y = resample(x, 29)
    assert y.shape == (29, 1) and y[0, 0] == 2.0 and y[-1, 0] == 5.0
    assert np.allclose(y[:, 0], np.linspace(2.0, 5.0, 29))
