"""Properties of workbench.compare.distances: self-distance ~0, symmetry where the formulation is symmetric, warping helps."""

import dataclasses

import numpy as np
import pytest

from workbench.compare.distances import distance, dtw_distance, euclidean_distance, warped_distance
from workbench.errors import DimensionError, InputError
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription

#: 49 samples and 25 knots: every knot is a sample, so the reference is exact on the knots.
T = np.linspace(0.0, 1.0, 49)
A = np.sin(2 * np.pi * T) + 0.5 * np.sin(6 * np.pi * T)
#: b(t) = a(t^1.4): the same motion, re-timed (slow start, fast end).
B = np.interp(T**1.4, T, A)
#: The transcription (no longer the default solver), on 25 knots.
FAST = {"solver": "snopt", "num_knots": 25, "max_iterations": 100}


def test_euclidean_closed_form():
    # int_0^1 (c)^2 dt = c^2 for a constant difference c; trapezoid is exact for constants.
    assert euclidean_distance(A, A + 0.3).value == pytest.approx(0.09, rel=1e-12)
    assert euclidean_distance(A, B).value == pytest.approx(euclidean_distance(B, A).value, rel=1e-12)


def test_self_distances_are_zero():
    assert euclidean_distance(A, A).value == 0.0
    assert dtw_distance(A, A).value == 0.0
    # The default DP solver: w = id has cost 0 exactly (b(w_j) = a_j at every sample) and the DP finds it.
    default = warped_distance(A, A)
    assert default.value == 0.0 and default.converged and default.extra["solver"] == "dp"
    result = warped_distance(A, A, **FAST)
    # The optimum is w = id with b(w) = a exactly: the exact re-evaluation is ~0 (1e-6 leaves room
    # for SNOPT's 1e-3 optimality tolerance on a cost that starts at 3.5e-4).
    assert result.exact < 1e-6
    # The transcription's own value is the trapezoid collocation error of x' = v b'(w), O(h^4):
    # 3.5e-4 on 25 knots (2.2e-5 on 49), well under 1e-3 of the signal's energy int a^2 = 0.625.
    assert result.value < 1e-3 * 0.625
    assert abs(result.extra["v_range"][0] - 1) < 1e-2 and abs(result.extra["v_range"][1] - 1) < 1e-2


@pytest.mark.parametrize("options", [{}, FAST], ids=["dp", "snopt"])
def test_stretched_copy_warped_far_below_euclidean(options):
    euclid = euclidean_distance(A, B).value
    warped = warped_distance(A, B, **options)
    assert warped.value < 0.05 * euclid, (warped.value, euclid)
    # The exact re-evaluation of b(w) agrees with the collocated cost to within the same margin.
    assert warped.exact < 0.05 * euclid


def test_symmetric_variant_averages_both_directions():
    result = warped_distance(A, B, symmetric=True)
    assert result.symmetric and result.converged
    assert result.value == pytest.approx(0.5 * (result.extra["a_to_b"] + result.extra["b_to_a"]), rel=1e-12)
    swapped = dtw_distance(B, A, symmetric=True).value
    assert dtw_distance(A, B, symmetric=True).value == pytest.approx(swapped, rel=1e-12)


def test_multidimensional_and_affine():
    two = np.c_[A, np.cos(2 * np.pi * T)]
    assert warped_distance(two, two, **FAST).exact < 1e-6  # as in the 1-D self-comparison
    # An offset copy: M = I, z = -0.5 and w = id is feasible for the affine warp (36) at cost
    # gamma z^2 = 0.025 (the DP solver's cost is exact: no collocation error), so the optimum is below
    # that; the plain warped distance can only re-time (it dwells near the peaks).
    shifted = A + 0.5
    plain = warped_distance(shifted, A).value
    affine = warped_distance(shifted, A, affine=True, beta=0.1, gamma=0.1)
    assert affine.converged and affine.value < 0.025, affine
    assert affine.value < 0.5 * plain, (affine.value, plain)
    # the transcription too, within its collocation error (3.5e-4 on these knots)
    transcribed = warped_distance(shifted, A, affine=True, beta=0.1, gamma=0.1, **FAST).value
    assert transcribed < 0.025 + 1e-3, transcribed


def test_bad_input_messages():
    with pytest.raises(DimensionError, match="dimension"):
        warped_distance(A, np.c_[A, A])
    with pytest.raises(InputError, match="unknown option"):
        warped_distance(A, B, knots=3)
    with pytest.raises(InputError, match="solver must be one of"):
        warped_distance(A, B, solver="cplex")
    with pytest.raises(InputError, match="unknown distance method"):
        distance(A, B, method="cosine")
    with pytest.raises(InputError, match="not finite"):
        euclidean_distance(A, np.where(T > 0.5, np.nan, A))


def counted_solves(monkeypatch, fail_first=False):
    """Count Transcription.solve's calls (and their guesses); ``fail_first``: report the first one failed."""
    calls = []
    original = Transcription.solve

    def solve(self, guess=None, **options):
        solution = original(self, guess, **options)
        calls.append(guess)
        if fail_first and len(calls) == 1:
            solution = dataclasses.replace(solution, status=SolveStatus.FAILED, message="forced")
        return solution

    monkeypatch.setattr(Transcription, "solve", solve)
    return calls


@pytest.mark.parametrize("solver", ["gauss_newton", "snopt"])
def test_a_usable_dtw_started_solve_is_not_solved_again(monkeypatch, solver):
    """Usable is the status's own judgement, for every solver: Gauss-Newton's "converged" (or
    "max_iterations") from the DTW start is kept, not taken for a failure and solved again from the identity."""
    calls = counted_solves(monkeypatch)
    result = warped_distance(A, B, **{**FAST, "solver": solver})
    assert len(calls) == 1 and calls[0] is not None  # one solve, from the DTW start
    assert not result.extra["restarted"]
    assert SolveStatus(result.status).usable and result.message
    assert result.success == (result.status == "converged")


def test_an_unusable_dtw_started_solve_is_retried_from_the_identity(monkeypatch):
    calls = counted_solves(monkeypatch, fail_first=True)
    result = warped_distance(A, B, **FAST)
    assert len(calls) == 2 and calls[0] is not None and calls[1] is None
    assert result.extra["restarted"] and SolveStatus(result.status).usable  # the identity start's answer
