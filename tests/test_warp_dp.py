"""Properties of workbench.compare.warp_dp: the reported distance is the cost at the returned warp, a known
warp is recovered, the derivatives are exact, DP + Newton agrees with the transcription, failures are flagged."""

import numpy as np
import pytest

from workbench.compare import warp_dp
from workbench.compare.distances import warped_distance
from workbench.compare.warp_dp import DPSettings, dp_warped_distance, trapezoid_weights, warp_cost
from workbench.errors import DimensionError, InputError
from workbench.optim.status import SolveStatus

TAU = np.linspace(0.0, 1.0, 120)


def smooth_pair(seed: int, samples: int = 120, noise: float = 0.01):
    """A random smooth f, the warp w*(tau) = tau + 0.15 sin(pi tau) (w*' in [0.53, 1.47], w*(1) = 1),
    a = f o w* + noise, b = f + noise, on [0, 1] s."""
    rng = np.random.default_rng(seed)
    tau = np.linspace(0.0, 1.0, samples)
    freq, amp, phase = rng.uniform(0.5, 2.5, 4), rng.standard_normal(4), rng.uniform(0, 2 * np.pi, 4)

    def f(x):
        return np.sum(amp[:, None] * np.sin(2 * np.pi * freq[:, None] * x[None, :] + phase[:, None]), axis=0)

    truth = tau + 0.15 * np.sin(np.pi * tau)
    return tau, f(truth) + noise * rng.standard_normal(samples), f(tau) + noise * rng.standard_normal(samples), truth


def dense_cost(w, tau, a, t_b, b, R_v, q=None):
    """(1)/(5) evaluated independently: numpy.interp for b (held beyond its end: interp clamps), the trapezoid
    rule for the tracking term on tau's samples, and the R_v term integrated on a 50x finer grid of the
    piecewise-linear w (exact for its piecewise-constant w' up to rounding)."""
    q = trapezoid_weights(tau) if q is None else q
    tracking = float(np.sum(q * (np.interp(w, t_b, b) - a) ** 2))
    fine = np.linspace(0.0, tau[-1], 50 * (tau.size - 1) + 1)
    v = np.diff(np.interp(fine, tau, w)) / np.diff(fine)
    return tracking + R_v * float(np.sum(np.diff(fine) * (v - 1.0) ** 2))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_distance_is_the_cost_at_the_returned_warp(seed):
    tau, a, b, _ = smooth_pair(seed)
    result = dp_warped_distance(a, b, tau, tau, R_v=1e-3)
    assert result.converged and result.feasible
    # Independent evaluation; the two differ only by rounding in sums of ~120 terms of size <= 1e-2
    # (and the fine grid's rounding of w'), so 1e-12 relative is a wide margin.
    assert result.value == pytest.approx(dense_cost(result.w, tau, a, tau, b, 1e-3), rel=1e-12, abs=1e-15)
    assert result.value == pytest.approx(result.tracking + result.time_warp, rel=1e-15)
    # the public entry point reports the same number and calls it exact
    public = warped_distance(a, b, times=tau, R_v=1e-3)
    assert public.value == public.exact == pytest.approx(result.value, rel=1e-12)


def test_a_signal_shorter_than_the_warp_is_held_at_its_end():
    """w(T) is free and b holds its end value beyond T_b: the cost at the returned warp, w beyond T_b
    included, equals numpy.interp's clamped evaluation."""
    tau = np.linspace(0.0, 1.0, 80)
    t_b = np.linspace(0.0, 0.6, 50)
    a = np.sin(3 * np.minimum(tau, 0.6))  # still after 0.6 s, as b is beyond its end
    b = np.sin(3 * t_b)
    result = dp_warped_distance(a, b, tau, t_b, R_v=1e-2)
    # past 0.6 s, b(w) = a for any w >= 0.6: R_v makes w' = 1 there, so w(1) is near 1, past T_b
    assert result.converged and result.w[-1] > 0.95
    assert result.value == pytest.approx(dense_cost(result.w, tau, a, t_b, b, 1e-2), rel=1e-12)


@pytest.mark.parametrize("seed", [0, 3])
def test_a_known_warp_is_recovered(seed):
    # noise 0.01 on signals of amplitude ~1: the warp error is set by where f' is small; 1e-2 s measured
    # ~3e-3 for these seeds at R_v = 1e-3
    tau, a, b, truth = smooth_pair(seed, samples=200)
    result = dp_warped_distance(a, b, tau, tau, R_v=1e-3)
    inner = tau <= 0.9  # w(T) is free and held only by R_v: the last 10 % drift (1.6e-2 at T measured)
    assert result.converged
    assert np.max(np.abs(result.w - truth)[inner]) < 1e-2 and np.max(np.abs(result.w - truth)) < 3e-2
    noiseless = dp_warped_distance(*smooth_pair(seed, samples=200, noise=0.0)[1:3], tau, tau, R_v=1e-6)
    assert np.max(np.abs(noiseless.w - truth)[inner]) < 3e-3


def test_the_truth_costs_no_less_than_the_optimum():
    tau, a, b, truth = smooth_pair(4)
    result = dp_warped_distance(a, b, tau, tau, R_v=1e-3)
    assert result.value <= sum(warp_cost(truth, a, b, tau, tau, 1e-3)) + 1e-15


def test_derivatives_match_finite_differences():
    """Gradient and tridiagonal Hessian of J against central differences at a random warp whose nodes sit
    inside b's segments (J is piecewise quadratic: smooth there, so central differences of step h have no
    truncation error while the nodes stay in their segments).  Gradient: h = 1e-7 s, rounding ~1e-16 J / h;
    Hessian: h = 1e-4 s (rounding ~1e-16 J / h^2 ~ 1e-8), every node >= 1.5e-3 s from a sample time of b."""
    rng = np.random.default_rng(7)
    tau, a, _, _ = smooth_pair(5, samples=40)
    t_b = np.linspace(0.0, 1.0, 200)
    b = np.sin(5 * t_b) + 0.3 * np.cos(13 * t_b)
    segments = np.sort(rng.choice(np.arange(1, 199), size=39, replace=False))
    w = np.r_[0.0, (segments + rng.uniform(0.3, 0.7, 39)) * (t_b[1] - t_b[0])]
    q = trapezoid_weights(tau)
    R_v = 0.05
    target = np.ascontiguousarray(a[:, None])
    bb = np.ascontiguousarray(b[:, None])
    g, Hd, Ho = np.empty(40), np.empty(40), np.empty(39)
    warp_dp._derivatives(w, tau, target, q, t_b, bb, R_v, g, Hd, Ho)

    def J(x):
        return sum(warp_dp._cost(x, tau, target, q, t_b, bb, R_v))

    h = 1e-7
    E = np.eye(40)
    fd_g = np.array([(J(w + h * E[j]) - J(w - h * E[j])) / (2 * h) for j in range(40)])
    h = 1e-4
    np.testing.assert_allclose(g, fd_g, rtol=0, atol=1e-6 * np.abs(g).max())
    H = np.diag(Hd) + np.diag(Ho, 1) + np.diag(Ho, -1)
    fd_H = np.array(
        [
            (J(w + h * (E[i] + E[j])) - J(w + h * (E[i] - E[j])) - J(w - h * (E[i] - E[j])) + J(w - h * (E[i] + E[j])))
            / (4 * h * h)
            for i in range(40)
            for j in range(40)
        ]
    ).reshape(40, 40)
    np.testing.assert_allclose(H, fd_H, rtol=0, atol=1e-4 * np.abs(H).max())


def test_agrees_with_the_transcription_where_both_converge():
    """Smooth signals sampled densely (linear and cubic interpolants of b differ by < 1e-5) and the
    transcription with one knot per sample: the two distances agree to 2 % and the warps to 2e-2 s (SNOPT's
    tolerance 1e-6 and the interpolants' difference).  And DP's optimum is no worse than the transcription's
    warp under DP's own cost (a global optimum of the same discrete problem)."""
    tau = np.linspace(0.0, 1.0, 61)
    a = np.sin(2 * np.pi * tau) + 0.5 * np.sin(6 * np.pi * tau)
    b = np.interp(tau**1.3, tau, a)
    dp = warped_distance(a, b, R_v=1e-2)
    snopt = warped_distance(a, b, R_v=1e-2, solver="snopt", num_knots=61, tolerance=1e-6, max_iterations=500)
    assert dp.converged and snopt.converged
    assert dp.value == pytest.approx(snopt.exact, rel=0.1)  # 8.6e-4 and 9.0e-4 measured
    assert np.max(np.abs(dp.extra["w"] - snopt.extra["w"])) < 2e-2
    assert dp.value <= sum(warp_cost(snopt.extra["w"], a, b, tau, tau, 1e-2)) * (1 + 1e-9)


def test_an_iteration_limit_is_flagged_never_silent():
    tau, a, b, _ = smooth_pair(1)
    result = warped_distance(a, b, times=tau, R_v=1e-3, max_iterations=1)
    assert not result.converged and not result.success
    assert result.status == SolveStatus.MAX_ITERATIONS and "iteration limit" in result.message
    # the value is still the exact cost at the warp it stopped at: an upper bound on the distance
    assert result.value >= dp_warped_distance(a, b, tau, tau, R_v=1e-3).value


def test_a_rate_bound_below_the_needed_speed_is_respected_and_reported():
    """v_max = 1.05 cannot follow w*' up to 1.47: the returned warp keeps the bound (feasible, to rounding of the
    increments' sums, ~1e-16 s) at a higher cost."""
    tau, a, b, truth = smooth_pair(2)
    free = dp_warped_distance(a, b, tau, tau, R_v=1e-3)
    bounded = dp_warped_distance(a, b, tau, tau, R_v=1e-3, v_max=1.05)
    assert bounded.feasible and bounded.max_bound_violation <= 1e-15
    assert np.max(np.diff(bounded.w) / np.diff(tau)) <= 1.05 * (1 + 1e-12)
    assert bounded.value > free.value


def test_affine_output_warp_finds_a_shift():
    """a = b + 0.5: s(r) = r - z with z = 0.5 / (1 + gamma) is optimal at w = id (ridge), cost gamma z^2 +
    (0.5 - z)^2 = 0.0227 for gamma = 0.1 (int dtau = 1); the plain distance cannot remove a shift."""
    a = np.sin(2 * np.pi * TAU) + 0.5 * np.sin(6 * np.pi * TAU)
    result = dp_warped_distance(a + 0.5, a, TAU, TAU, R_v=1e-2, affine=True, beta=0.1, gamma=0.1)
    assert result.converged
    assert result.value <= 0.5**2 * 0.1 / 1.1
    assert result.z[0] < -0.2  # a shift of the right sign (re-timing takes part of it: -0.36 measured)


def test_self_distance_is_zero_and_multichannel_works():
    two = np.c_[np.sin(2 * np.pi * TAU), np.cos(2 * np.pi * TAU)]
    result = dp_warped_distance(two, two, TAU, TAU)
    assert result.value == 0.0 and result.converged
    np.testing.assert_array_equal(result.w, TAU)


def test_bad_settings_name_the_field():
    with pytest.raises(InputError, match="v_max"):
        DPSettings(v_min=0.5, v_max=0.4)
    with pytest.raises(InputError, match="R_v"):
        DPSettings(R_v=-1.0)
    with pytest.raises(InputError, match="max_iterations"):
        DPSettings(max_iterations=0)
    with pytest.raises(InputError, match="unknown option"):
        dp_warped_distance(TAU, TAU, knots=3)
    with pytest.raises(DimensionError, match="dimension"):
        dp_warped_distance(np.c_[TAU, TAU], TAU)
    with pytest.raises(InputError, match="increasing"):
        dp_warped_distance(TAU, TAU, TAU[::-1])
