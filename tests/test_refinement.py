"""Mesh refinement: an answer warm-starts the same problem on a mesh twice as fine, read as its scheme reads it."""

import numpy as np
import pytest

from tests.test_transcription import oscillator_problem
from workbench.errors import InputError
from workbench.optim.linear_rows import clip_to_rate
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.schemes import HERMITE_SIMPSON, TRAPEZOID
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription
from workbench.referee.refinement import halved_mesh, warm_start
from workbench.warps.time import LinearWarp


def test_halved_mesh_keeps_the_knots_and_adds_every_midpoint():
    knots = np.array([0.0, 0.1, 0.4, 1.0])
    fine = halved_mesh(knots)
    np.testing.assert_array_equal(fine[0::2], knots)
    np.testing.assert_allclose(fine[1::2], [0.05, 0.25, 0.7], rtol=0, atol=1e-15)
    with pytest.raises(InputError, match="strictly increasing"):
        halved_mesh(np.array([0.0, 0.0, 1.0]))


def test_clip_to_rate_is_the_identity_inside_and_bounds_every_chord():
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.05, 0.1, 30))
    u = np.cumsum(rng.normal(scale=0.3, size=(30, 2)), axis=0)
    rate = np.array([1.0, 4.0])
    clipped = clip_to_rate(u, t, rate, margin=0.98)
    assert np.all(np.abs(np.diff(clipped, axis=0)) <= 0.98 * rate * np.diff(t)[:, None] + 1e-15)
    assert np.array_equal(clipped[0], u[0])
    inside = clip_to_rate(clipped, t, rate, margin=1.0)  # already inside: unchanged
    np.testing.assert_array_equal(inside, clipped)


@pytest.mark.parametrize(
    "scheme, knots", [(TRAPEZOID, 21), (HERMITE_SIMPSON, 11)], ids=["trapezoid", "hermite_simpson"]
)
def test_a_converged_answer_warm_starts_the_finer_mesh_near_its_optimum(scheme, knots):
    # With an input-rate bound that binds (so the warm start has to be brought inside it), u(0) fixed and a
    # linear warp.  The bound makes u' bang-bang, with kinks between mesh points, so the optimum converges at
    # first order only (measured with SNOPT: trapezoid 2.674 / 2.725 / 2.742 on 21 / 41 / 81 knots,
    # Hermite-Simpson 2.746 / 2.741 / 2.747 on 11 / 21 / 41): the finer optimum is within 2 % (trapezoid)
    # and 0.2 % (Hermite-Simpson) of the coarse one.  (A nonparametric warp converges far slower under the
    # bound: a rate spike at one point buys two chords system time at a cost R_v h V^2 that a coarse mesh
    # makes cheap; measured 1.10 / 1.61 / 1.84 on the trapezoid.)
    fields = dict(R_v=0.2, u_rate_max=1.0, u_initial=0.0, scheme=scheme, time_warp=LinearWarp(), v_min=0.5)
    coarse_problem = oscillator_problem(num_knots=knots, **fields)
    coarse = Transcription(coarse_problem).solve(solver="gauss_newton", tolerance=1e-10, max_iterations=500)
    assert coarse.status is SolveStatus.CONVERGED, coarse.message
    fine_problem = oscillator_problem(
        num_knots=2 * knots - 1, knots=halved_mesh(np.linspace(0.0, 4.0, knots)), **fields
    )
    guess = warm_start(coarse, coarse_problem, fine_problem)
    transcription = Transcription(fine_problem)
    z = transcription.initial_vector(guess)
    assert transcription.linear_rows.violation(z) == 0.0 and z[transcription.layout.u[0, 0]] == 0.0
    # The coarse points are every other fine point (the halved knots, and for Hermite-Simpson their midpoints):
    # there the guess's rate is the answer's.
    np.testing.assert_allclose(guess.v[0::2], coarse.v, rtol=0, atol=1e-12)
    assert fine_problem.num_points == 2 * coarse_problem.num_points - 1
    fine = transcription.solve(guess, solver="gauss_newton", tolerance=1e-10, max_iterations=500)
    assert fine.status is SolveStatus.CONVERGED, fine.message
    change = abs(fine.cost - coarse.cost) / coarse.cost
    tolerance = 3e-2 if scheme is TRAPEZOID else 3e-3
    assert change < tolerance, change
    shorter = TrackingProblem(
        coarse_problem.system, Reference.from_function(np.cos, 2.0, 21), x0=[1.0, 0.0], num_knots=11
    )
    with pytest.raises(InputError, match="spans 2 s, the answer's 4 s"):
        warm_start(coarse, coarse_problem, shorter)
