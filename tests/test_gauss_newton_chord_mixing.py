"""Anderson mixing of the Gauss-Newton SQP's chord corrections (``workbench.optim.gauss_newton._anderson_step``,
``GaussNewtonOptions.chord_mixing_depth``): the secant step on the chords' own history lands on an affine map's
fixed point, and on a stiff puppet program it brings the trials back onto the constraints in fewer evaluations, to
the same optimum."""

import numpy as np
import pytest

from workbench.errors import InputError
from workbench.mocap.builtin import builtin_dancer
from workbench.optim.gauss_newton import GaussNewtonOptions, GaussNewtonSQP, _anderson_step
from workbench.optim.schemes import HERMITE_SIMPSON
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription
from workbench.puppet.problem import build_puppet_problem, random_start


def _affine_iterates(A, b, z0, count):
    """``count`` plain fixed-point iterates of ``G(z) = A z + b`` from ``z0``, and their corrections ``G(z) - z``."""
    points, corrections = [], []
    z = z0
    for _ in range(count):
        points.append(z)
        corrections.append(A @ z + b - z)
        z = z + corrections[-1]
    return points, corrections


def test_the_mixed_step_lands_on_an_affine_maps_fixed_point_once_the_window_spans_the_space():
    # With f = (A - I) z + b affine, a window of n independent differences fits f_k - dF gamma = 0 exactly, so
    # z_k - dZ gamma is the fixed point z* and the mixed point A (z_k - dZ gamma) + b is z* too (derivation in
    # _anderson_step's docstring); the plain iterates are still 0.6^4 ~ 0.13 of the way.
    rng = np.random.default_rng(3)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    A = Q @ np.diag([0.6, -0.4, 0.3]) @ Q.T
    b = rng.standard_normal(3)
    fixed = np.linalg.solve(np.eye(3) - A, b)
    points, corrections = _affine_iterates(A, b, np.zeros(3), 4)
    step = _anderson_step(points, corrections, depth=3)
    np.testing.assert_allclose(points[-1] + step, fixed, rtol=0, atol=1e-12)
    assert np.linalg.norm(points[-1] + corrections[-1] - fixed) > 0.05 * np.linalg.norm(fixed)
    # A window of one difference cannot span 3-D: the mixed point is then better than the plain one, not exact.
    one = points[-1] + _anderson_step(points, corrections, depth=1)
    plain = points[-1] + corrections[-1]
    assert 1e-6 < np.linalg.norm(one - fixed) < np.linalg.norm(plain - fixed)


def test_without_history_or_depth_there_is_no_mixed_step():
    points, corrections = _affine_iterates(0.5 * np.eye(2), np.ones(2), np.zeros(2), 3)
    assert _anderson_step(points[:1], corrections[:1], depth=3) is None
    assert _anderson_step(points, corrections, depth=0) is None


@pytest.fixture(scope="module")
def puppet():
    """A small puppet program (1 s, 21 knots, Hermite-Simpson): stiff strings whose chord corrections contract
    slowly, the input-rate rows as a log barrier (as tests/test_gauss_newton_watchdog.py)."""
    setup = build_puppet_problem(builtin_dancer(), 1.0, 21, scheme=HERMITE_SIMPSON, handle_acceleration=20.0)
    return setup, Transcription(setup.problem, rollout="discrete")


def _solve_counting(transcription, z0, depth):
    """The infeasible-path solve with mixing depth ``depth``: the run and its chord corrections' constraint
    evaluations."""
    engine = GaussNewtonSQP(transcription)
    counted = {"inside": False, "evaluations": 0}
    constraints, restore = engine.constraints, engine._restore

    def counting_constraints(z):
        counted["evaluations"] += counted["inside"]
        return constraints(z)

    def counting_restore(*args):
        counted["inside"] = True
        try:
            return restore(*args)
        finally:
            counted["inside"] = False

    engine.constraints, engine._restore = counting_constraints, counting_restore
    options = GaussNewtonOptions(
        rollout=False, curvature="exact", max_iterations=400, tolerance=1e-10, chord_mixing_depth=depth
    )
    return engine.solve(z0, options), counted["evaluations"]


def test_mixing_reaches_the_same_optimum_with_fewer_chord_evaluations_an_iteration(puppet):
    setup, transcription = puppet
    z0 = transcription.initial_vector(random_start(setup, 0))
    plain, plain_evaluations = _solve_counting(transcription, z0, 0)
    mixed, mixed_evaluations = _solve_counting(transcription, z0, GaussNewtonOptions().chord_mixing_depth)
    assert GaussNewtonOptions().chord_mixing_depth == 3  # the default the measurements above are of
    for run in (plain, mixed):
        assert run.status is SolveStatus.CONVERGED, run.message
        assert float(np.max(np.abs(transcription.gauss_newton().constraints(run.z)))) <= 1e-8
    # Both solved to a predicted decrease of 1e-10 (1 + J): one optimum, to 1e-6 of its cost.
    assert transcription.cost(mixed.z) == pytest.approx(transcription.cost(plain.z), rel=1e-6)
    assert mixed_evaluations / mixed.iterations < plain_evaluations / plain.iterations


@pytest.mark.parametrize("depth", [-1, 1.5])
def test_a_bad_mixing_depth_is_refused_by_name(depth):
    with pytest.raises(InputError, match="chord_mixing_depth"):
        GaussNewtonOptions(chord_mixing_depth=depth).check()
