"""Cross-checks of the transcription's output-warp part against the warps' own maths (paper eqs. 34-41, 47-51).

* the program's cost gradient with respect to ``c``, by Drake's AutoDiff over every cost
  binding, equals the warp's ``tracking_gradient`` ((40)-(41), (51)) plus its
  ``regularizer`` gradient ((37), (48)), at random points;
* the program's tracking term and target equal ``warp.tracking_cost`` and ``warp.apply``;
* at a solved joint problem the FONC (35) holds: ``c`` enters no constraint, so the
  gradient (40)-(41) / (51) plus the regulariser gradient vanishes at the solved ``y``;
* the identity output warp held by a huge ``beta``, ``gamma`` gives the no-warp solution.
"""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.transcription import Transcription
from workbench.systems.examples import DrivenPendulum, VanDerPol
from workbench.warps.affine import AffineWarp
from workbench.warps.piecewise_affine import PiecewiseAffineWarp
from workbench.warps.time import LinearWarp, NonparametricWarp

N = 31


def _reference():
    """A 2-D Van der Pol-like loop (dimensionless), 6 s, dense samples."""
    tau = np.linspace(0.0, 6.0, 301)
    return Reference(tau, np.column_stack([1.5 * np.cos(1.1 * tau) + 0.2, -1.2 * np.sin(1.1 * tau)]))


def _problem(output_warp=None, time_warp=None, R_u=1e-2):
    reference = _reference()
    return TrackingProblem(
        system=DrivenPendulum(length=2.0, damping=0.1),
        reference=reference,
        x0=reference.values[0],
        Q=np.diag([1.0, 0.5]),
        R_u=R_u,
        R_v=1.0,
        time_warp=time_warp or LinearWarp(),
        output_warp=output_warp,
        num_knots=N,
        v_min=0.3,
        v_max=3.0,
    )


def _warps():
    r_bar = _reference().values
    return {
        "affine": AffineWarp(2, alpha=0.05, beta=0.3, gamma=0.2),
        "piecewise_affine": PiecewiseAffineWarp.covering(r_bar, 3, 0.1, spring_weight=2.0, conditioning_weight=0.01),
    }


def _program_gradient(transcription, z):
    """The gradient of the sum of every cost binding at ``z``, by Drake's AutoDiff."""
    prog = transcription.prog
    gradient = np.zeros(z.size)
    for binding in prog.GetAllCosts():
        idx = np.asarray(prog.FindDecisionVariableIndices(binding.variables()))
        value = binding.evaluator().Eval(InitializeAutoDiff(z[idx]))
        gradient[idx] += ExtractGradient(value).reshape(-1)
    return gradient


def _perturbed_parameters(warp, rng, size):
    return warp.initial_parameters() + size * rng.standard_normal(warp.num_parameters)


@pytest.mark.parametrize("name", ["affine", "piecewise_affine"])
def test_program_gradient_in_c_is_the_warp_gradient(name):
    """d(program cost)/dc = tracking_gradient (40)-(41)/(51) + regulariser gradient, at 3 random points.

    Tolerance 1e-9 relative: both sides are exact formulas evaluated in floating point.
    """
    warp = _warps()[name]
    transcription = Transcription(_problem(warp))
    rng = np.random.default_rng(7)
    pb = transcription.problem
    for _ in range(3):
        z = transcription.initial_vector()
        L = transcription.layout
        z[L.x] += 0.3 * rng.standard_normal(z[L.x].shape)
        z[L.c] = _perturbed_parameters(warp, rng, 0.05)
        y = transcription.outputs(z[L.x])
        expected = warp.tracking_gradient(z[L.c], transcription.r_bar, y, pb.Q, transcription.weights)
        expected = expected + warp.regularizer(z[L.c])[1]
        got = _program_gradient(transcription, z)[L.c]
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("name", ["affine", "piecewise_affine"])
def test_program_tracking_term_and_target_are_the_warps(name):
    """cost_terms['tracking'] = warp.tracking_cost, target = warp.apply(c, r_bar), output_warp = regularizer."""
    warp = _warps()[name]
    transcription = Transcription(_problem(warp))
    rng = np.random.default_rng(3)
    z = transcription.initial_vector()
    L = transcription.layout
    c = _perturbed_parameters(warp, rng, 0.05)
    z[L.c] = c
    parts = transcription.unpack(z)
    terms = transcription.cost_terms(parts["x"], parts["u"], parts["theta"], c)
    y = transcription.outputs(parts["x"])
    pb = transcription.problem
    assert terms["tracking"] == pytest.approx(
        warp.tracking_cost(c, transcription.r_bar, y, pb.Q, transcription.weights), rel=1e-12
    )
    assert terms["output_warp"] == pytest.approx(warp.regularizer(c)[0], rel=1e-12)
    np.testing.assert_allclose(transcription.target(c), warp.apply(c, transcription.r_bar), rtol=0, atol=1e-12)
    # and the program's own cost (all bindings, C++ and Python) is the sum of the terms
    assert transcription.prog.EvalBindings(transcription.prog.GetAllCosts(), z).sum() == pytest.approx(
        sum(terms.values()), rel=1e-10
    )


@pytest.mark.parametrize("name", ["affine", "piecewise_affine"])
def test_fonc_35_holds_at_the_joint_solution(name):
    """At the solved joint problem, (40)-(41) / (51) + the regulariser gradient ~ 0 given the solved y.

    c enters no constraint, so the KKT conditions reduce to this for the c-block.  SNOPT at
    optimality tolerance 1e-8 scales its test by the multipliers' size; 1e-6 times the
    gradient's scale at the start (the tracking part alone, O(1)) is comfortably above that
    (measured 4.5e-8 for the piecewise-affine warp).  At 1e-9, with the linear warp's rate bound a
    box on xi, SNOPT stops on the piecewise-affine warp with "current point cannot be improved"
    (EXIT 40) at the same point (cost equal to 1e-13, this residual 3.6e-8).
    """
    warp = _warps()[name]
    transcription = Transcription(_problem(warp))
    solution = transcription.solve(solver="snopt", tolerance=1e-8)
    assert solution.success, solution.message
    pb = transcription.problem
    start = warp.tracking_gradient(
        warp.initial_parameters(),
        transcription.r_bar,
        transcription.outputs(transcription.initial_vector()[transcription.layout.x]),
        pb.Q,
        transcription.weights,
    )
    tracking = warp.tracking_gradient(solution.c, transcription.r_bar, solution.y, pb.Q, transcription.weights)
    regulariser = warp.regularizer(solution.c)[1]
    scale = np.abs(start).max()
    assert scale > 1e-2  # the warp has work to do: the check is not vacuous
    assert np.abs(tracking + regulariser).max() <= 1e-6 * scale
    # and the warp moved: the tracking gradient alone is not ~ 0
    assert np.abs(tracking).max() > 1e-4 * scale
    assert warp.is_bijective(solution.c)


def test_identity_warp_with_huge_beta_gamma_is_no_warp():
    """AffineWarp(beta = gamma = 1e6) pins (M, z) near (I, 0): the solution equals the no-warp one.

    The warp's deviation is ~ (tracking gradient ~ 1) / 1e6 (measured 2.3e-6), so states,
    inputs, time warp and cost agree to ~2e-6 relative (measured; asserted at 2e-5).  (1e8 ill-conditions the program:
    SNOPT stops with "current point cannot be improved", though at the same point.)
    """
    time_warp = NonparametricWarp()
    plain = Transcription(_problem(None, time_warp)).solve(solver="snopt", tolerance=1e-8)
    warp = AffineWarp(2, beta=1e6, gamma=1e6)
    warped = Transcription(_problem(warp, time_warp)).solve(solver="snopt", tolerance=1e-8)
    assert plain.success and warped.success
    np.testing.assert_allclose(warped.c, warp.initial_parameters(), atol=1e-5)
    assert warped.cost == pytest.approx(plain.cost, rel=2e-5)
    np.testing.assert_allclose(warped.x, plain.x, atol=2e-5 * np.abs(plain.x).max())
    np.testing.assert_allclose(warped.u, plain.u, atol=2e-5 * np.abs(plain.u).max())
    np.testing.assert_allclose(warped.v, plain.v, atol=2e-5)


def test_identity_output_warp_fixed_is_exactly_no_warp_on_van_der_pol():
    """The identity warp pinned by an equality constraint c = identity: same program optimum to solver precision."""
    reference = _reference()

    def problem(output_warp):
        return TrackingProblem(
            system=VanDerPol(mu=0.5),
            reference=reference,
            x0=reference.values[0],
            Q=1.0,
            R_u=0.1,
            R_v=1.0,
            time_warp=LinearWarp(),
            output_warp=output_warp,
            num_knots=N,
            v_min=0.3,
            v_max=3.0,
        )

    plain = Transcription(problem(None)).solve(solver="snopt", tolerance=1e-9)
    warp = PiecewiseAffineWarp.covering(reference.values, 2, 0.1)
    transcription = Transcription(problem(warp))
    identity = warp.initial_parameters()
    transcription.prog.AddBoundingBoxConstraint(identity, identity, transcription.C_vars)
    pinned = transcription.solve(solver="snopt", tolerance=1e-9)
    assert plain.success and pinned.success
    assert pinned.cost_terms["output_warp"] == pytest.approx(0.0, abs=1e-12)
    assert pinned.cost == pytest.approx(plain.cost, rel=1e-7)
    np.testing.assert_allclose(pinned.x, plain.x, atol=1e-6 * np.abs(plain.x).max())
