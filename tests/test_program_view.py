"""The typed view of a transcription's program that Gauss-Newton reads: what it holds, and that the solver uses it.

The view is built by one function from the transcription's attributes; these tests check it holds
the same program (layout, bounds, cost, target), that the warp's rate bounds come from the warp's own
answer (a box on theta, or rows), that it cannot be changed through its arrays, and that the
solver's discretisation is the view's scheme (its weights in the defects, its tolerances in the
rollout).
"""

import dataclasses

import numpy as np
import pytest

from tests.test_transcription import oscillator_problem
from workbench.optim.gauss_newton import GaussNewtonSQP
from workbench.optim.program_view import ProgramView, program_view
from workbench.optim.schemes import TRAPEZOID, TrapezoidScheme
from workbench.optim.transcription import Transcription
from workbench.warps.time import BSplineWarp, LinearWarp, NonparametricWarp, PolynomialWarp


@pytest.fixture(scope="module")
def oscillator():
    transcription = Transcription(oscillator_problem(R_v=0.2, v_max=1.1))
    return transcription, program_view(transcription)


def test_the_view_is_the_transcriptions_program(oscillator):
    transcription, view = oscillator
    pb = transcription.problem
    assert isinstance(view, ProgramView)
    assert (view.N, view.n, view.m, view.nF) == (pb.num_knots, 2, 1, transcription.form.num_auxiliary)
    assert view.num_vars == transcription.prog.num_vars()
    for name in ("x", "u", "F", "t", "theta"):
        np.testing.assert_array_equal(getattr(view.layout, name), getattr(transcription.layout, name))
    assert view.layout.c is None
    np.testing.assert_array_equal(view.B, transcription.B)
    np.testing.assert_array_equal(view.D, transcription.D)
    np.testing.assert_array_equal(view.h, np.diff(transcription.tau))
    lower, upper = transcription.bounds()
    # A nonparametric warp: the rate bounds are the program's own bounding boxes on theta = v.
    np.testing.assert_array_equal(view.lower, lower)
    np.testing.assert_array_equal(view.upper, upper)
    assert view.warp_bounds.box and view.scheme is TRAPEZOID
    z = transcription.initial_vector() + 0.01
    assert view.cost(z) == transcription.cost(z)
    np.testing.assert_array_equal(view.target(None), transcription.target(None))


def test_the_view_cannot_be_changed_through_it(oscillator):
    _, view = oscillator
    with pytest.raises(ValueError):
        view.lower[0] = 1.0
    with pytest.raises(ValueError):
        view.layout.x[0, 0] = 3
    with pytest.raises(dataclasses.FrozenInstanceError):
        view.R_v = 1.0


@pytest.mark.parametrize(
    "warp, box",
    [(NonparametricWarp(), True), (LinearWarp(), True), (BSplineWarp(5), True), (BSplineWarp(4), False)]
    + [(PolynomialWarp(2), False)],
)
def test_rate_bounds_come_from_the_warp_a_box_or_rows(warp, box):
    # 41 knots, step 0.1 over 4 s: a 5-sample b-spline's nodes (every 1 s) are knots, a 4-sample one's
    # (every 4/3 s) are not.  A box is merged into the simple bounds on theta; rows become KKT rows.
    transcription = Transcription(oscillator_problem(time_warp=warp, v_min=0.3, v_max=2.0))
    view = program_view(transcription)
    assert view.warp_bounds.box is box
    theta = view.layout.theta
    gn = GaussNewtonSQP(view)
    if box:
        assert np.all(view.lower[theta] == 0.3) and np.all(view.upper[theta] == 2.0)
        assert gn.num_rows == 0
    else:
        np.testing.assert_array_equal(view.warp_bounds.A, transcription.B[np.any(transcription.B != 0, axis=1)])
        assert gn.num_rows == view.warp_bounds.A.shape[0]
        np.testing.assert_array_equal(gn.row_lower, 0.3)
        np.testing.assert_array_equal(gn.row_upper, 2.0)


def test_every_way_of_building_the_solver_gives_the_same_program(oscillator):
    transcription, view = oscillator
    z = transcription.initial_vector() + 0.05 * np.random.default_rng(3).standard_normal(view.num_vars)
    solvers = (GaussNewtonSQP(view), GaussNewtonSQP.from_transcription(transcription), GaussNewtonSQP(transcription))
    reference = solvers[0].constraints(z), solvers[0].cost_derivatives(z)[1]
    for gn in solvers[1:]:
        np.testing.assert_array_equal(gn.constraints(z), reference[0])
        np.testing.assert_array_equal(gn.cost_derivatives(z)[1], reference[1])


class _ExplicitEuler(TrapezoidScheme):
    """``d_k = x_{k+1} - x_k - h_k v_k g_k``: another scheme's weights, to see the solver take them."""

    def weights(self, tau):
        h = np.diff(np.asarray(tau, float))
        return h, np.zeros_like(h)


def test_the_defects_and_their_jacobian_use_the_schemes_weights(oscillator):
    transcription, view = oscillator
    gn = GaussNewtonSQP(dataclasses.replace(view, scheme=_ExplicitEuler()))
    z = transcription.initial_vector() + 0.05 * np.random.default_rng(4).standard_normal(view.num_vars)
    L, form = view.layout, view.form
    x, u, F = z[L.x], z[L.u], z[L.F]
    v = view.B @ z[L.theta]
    g = x @ form.A_x.T + u @ form.A_u.T + F @ form.A_F.T
    expected = (x[1:] - x[:-1] - view.h[:, None] * v[:-1, None] * g[:-1]).ravel()
    c, J = gn.constraints_jacobian(z)
    np.testing.assert_allclose(c[: gn.num_defects], expected, rtol=0, atol=1e-14)
    # The Jacobian's defect rows against central differences (the defects are bilinear: exact to rounding).
    direction = np.random.default_rng(5).standard_normal(z.size)
    fd = (gn.constraints(z + direction) - gn.constraints(z - direction)) / 2
    np.testing.assert_allclose((J @ direction)[: gn.num_defects], fd[: gn.num_defects], rtol=0, atol=1e-12)


def test_the_rollout_steps_through_the_schemes_stage_solver(oscillator):
    transcription, view = oscillator
    z = transcription.initial_vector() + 1e-3
    rolled = GaussNewtonSQP(view).rollout(z)
    assert np.max(np.abs(GaussNewtonSQP(view).constraints(rolled))) < 1e-12
    # A scheme that accepts any stage at once leaves every knot after the first where the guess put it,
    # and one that allows no Newton iteration and no stall refuses the perturbed guess: the rollout's
    # tolerances and iteration limit are the scheme's.
    lenient = GaussNewtonSQP(dataclasses.replace(view, scheme=TrapezoidScheme(newton_rtol=np.inf)))
    untouched = lenient.rollout(z)
    np.testing.assert_array_equal(untouched[view.layout.x[1:]], z[view.layout.x[1:]])
    strict = GaussNewtonSQP(dataclasses.replace(view, scheme=TrapezoidScheme(max_newton=0, stall_rtol=0.0)))
    assert strict.rollout(z) is None
