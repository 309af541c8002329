"""The marionette benchmark runs, and its Drake evaluation (MBP + AutoDiff) agrees with the closed form it times."""

import numpy as np

from benchmarks.marionette import DrakeMarionette, measure
from workbench.marionette.system import Marionette


def test_benchmark_rows_are_positive_timings():
    rows = measure(count=2, repeats=1)  # measure() asserts f and f_x agree with Drake before timing
    assert len(rows) >= 3
    for name, mine, theirs, _ in rows:
        assert mine > 0 and theirs > 0, name


def test_drake_autodiff_jacobian_matches_closed_form_on_a_hanging_state():
    system = Marionette()
    x = np.concatenate([np.zeros(11), np.full(11, 0.2), [0.18, 0.3, -0.18, 0.3, 0.1, -0.05, -0.1, -0.05]])
    f_ad, f_x_ad = DrakeMarionette(system, autodiff=True).f(x, np.zeros(8))
    f, f_x, _, _ = system.f_jacobians(x, np.zeros(8))
    # AutoDiff is exact up to rounding; 1e-9 relative covers the different summation orders
    np.testing.assert_allclose(f_ad, f, rtol=0, atol=1e-9 * np.abs(f).max())
    np.testing.assert_allclose(f_x_ad[:22], f_x[:22], rtol=0, atol=1e-9 * np.abs(f_x).max())
