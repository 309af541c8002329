"""The Gauss-Newton SQP's optional curvature (``GaussNewtonOptions.curvature = "convexified"``).

The assembled Lagrangian Hessian (the Gauss-Newton Hessian plus :meth:`GaussNewtonSQP.curvature_blocks`,
before convexification) against central differences of the Lagrangian's gradient ``grad f + J^T lam``
on a small Hermite-Simpson puppet (fixed seeds); the convexified blocks are PSD; and a convexified
solve finds the default's optimum on the oscillator.
"""

import numpy as np
import pytest

from tests.test_transcription import oscillator_problem
from workbench.errors import DimensionError, InputError, SolverError
from workbench.mocap.builtin import builtin_dancer
from workbench.optim.gauss_newton import GaussNewtonOptions, GaussNewtonSQP
from workbench.optim.schemes import HERMITE_SIMPSON
from workbench.optim.transcription import Transcription
from workbench.puppet.problem import build_puppet_problem, random_start
from workbench.warps.time import NonparametricWarp


@pytest.fixture(scope="module")
def puppet():
    """0.5 s, 11 knots of Hermite-Simpson (21 points): nonparametric warp (B = I), nonlinear outputs,
    an affine output warp ``c``, the effort ``paper5``."""
    setup = build_puppet_problem(builtin_dancer(), 0.5, 11, scheme=HERMITE_SIMPSON)
    transcription = Transcription(setup.problem, rollout="discrete")
    return setup, transcription, GaussNewtonSQP(transcription)


def _point(transcription, setup, seed):
    z = transcription.initial_vector(random_start(setup, seed))
    rng = np.random.default_rng(seed)
    z = z + 1e-2 * rng.standard_normal(z.size) * (1 + np.abs(z))
    lam = rng.standard_normal(GaussNewtonSQP(transcription).num_constraints)
    return z, lam


def _lagrangian_gradient(gn, z, lam):
    _, grad, _ = gn._cost_derivatives(z)
    _, J = gn.constraints_jacobian(z)
    return grad + J.T @ lam


@pytest.mark.parametrize("seed", [0, 1])
def test_lagrangian_hessian_matches_differences_of_the_lagrangian_gradient(puppet, seed):
    # With B = I, the effort paper5 and a residual that reads neither u nor t, the assembled Hessian is the
    # Lagrangian's exact Hessian except on the output warp's parameters c (the regulariser's Hessian is
    # clipped there): directions with d_c = 0, compared on every row but c's.
    setup, transcription, gn = puppet
    assert gn.B.shape[0] == gn.B.shape[1] and np.array_equal(gn.B, np.eye(gn.N))
    assert gn._curvature_layout() is not None and gn._residual_affine_in_F  # the marionette: R affine in F
    z, lam = _point(transcription, setup, seed)
    H = gn.lagrangian_hessian(z, lam)
    L = gn.layout
    keep = np.ones(z.size, bool)
    if L.c is not None:
        keep[L.c] = False
    rng = np.random.default_rng(100 + seed)
    for _ in range(3):
        d = rng.standard_normal(z.size) * (1 + np.abs(z)) * keep
        eps = 1e-5
        fd = (_lagrangian_gradient(gn, z + eps * d, lam) - _lagrangian_gradient(gn, z - eps * d, lam)) / (2 * eps)
        ours = H @ d
        scale = np.max(np.abs(fd[keep]))
        assert scale > 0
        np.testing.assert_allclose(ours[keep], fd[keep], rtol=0, atol=2e-5 * scale)
        # Not vacuous: the Gauss-Newton Hessian alone misses the Lagrangian's curvature by far more.
        _, _, H_gn = gn.cost_derivatives(z)
        assert np.max(np.abs((H_gn @ d - fd)[keep])) > 1e-2 * scale


def test_each_curvature_term_is_present(puppet):
    # Each modelled term on its own, by its multipliers: residual rows only, defect rows only, none (cost terms).
    setup, transcription, gn = puppet
    z, lam = _point(transcription, setup, 3)
    nd, nr = gn.num_defects, gn.num_residuals
    only_res = np.zeros_like(lam)
    only_res[nd : nd + nr] = lam[nd : nd + nr]
    only_def = np.zeros_like(lam)
    only_def[:nd] = lam[:nd]
    for multipliers in (only_res, only_def, np.zeros_like(lam)):
        _, curv, _ = gn.curvature_blocks(z, multipliers)
        assert np.max(np.abs(curv)) > 0
        np.testing.assert_allclose(curv, np.swapaxes(curv, 1, 2), atol=1e-9 * np.max(np.abs(curv)))


def test_the_systems_batched_residual_curvature_equals_the_per_point_differences(puppet):
    # The marionette's form gives residual_curvature (one compiled loop); without it the SQP differences the
    # residual's Jacobian itself, point by point.  Both are central differences with the same steps, so they
    # agree to the differences' roundoff (1e-9 of the largest entry), and the answer must not depend on which.
    import dataclasses

    setup, transcription, gn = puppet
    assert gn.form.residual_curvature is not None
    z, lam = _point(transcription, setup, 5)
    _, batched, base = gn.curvature_blocks(z, lam)
    fallback = GaussNewtonSQP(transcription)
    fallback.form = dataclasses.replace(fallback.form, residual_curvature=None)
    _, looped, base_looped = fallback.curvature_blocks(z, lam)
    np.testing.assert_array_equal(base, base_looped)
    np.testing.assert_allclose(batched, looped, rtol=0, atol=1e-9 * np.max(np.abs(looped)))


def test_a_residual_curvature_of_the_wrong_shape_is_refused_in_one_line(puppet):
    import dataclasses

    setup, transcription, _ = puppet
    gn = GaussNewtonSQP(transcription)
    gn.form = dataclasses.replace(gn.form, residual_curvature=lambda X, U, t, F, lam: np.zeros((X.shape[0], 3, 3)))
    z, lam = _point(transcription, setup, 6)
    with pytest.raises(SolverError, match=r"residual_curvature returned shape \(21, 3, 3\), expected \(21, 41, 41\)"):
        gn.curvature_blocks(z, lam)
    with pytest.raises(DimensionError, match="residual_curvature F must have shape"):
        transcription.problem.system.residual_curvature(
            np.zeros((2, 30)), None, None, np.zeros((2, 10)), np.zeros((2, 11))
        )


def test_convexified_blocks_are_psd(puppet):
    setup, transcription, gn = puppet
    z, lam = _point(transcription, setup, 4)
    _, curv, base = gn.curvature_blocks(z, lam)
    assert np.min(np.linalg.eigvalsh(curv)) < 0  # the curvature alone is indefinite
    convex = gn.convexify(base + curv)
    scale = np.max(np.abs(convex))
    assert np.min(np.linalg.eigvalsh(convex)) >= -1e-12 * scale
    # Clipping only: the positive part of the spectrum is kept.
    for k in range(0, gn.N, 5):
        eig = np.linalg.eigvalsh(base[k] + curv[k])
        np.testing.assert_allclose(np.linalg.eigvalsh(convex[k]), np.sort(np.maximum(eig, 0)), atol=1e-9 * scale)
    # The solver's entries: the per-point blocks on a fixed pattern, zeros before any multipliers.
    rows, cols, zeros = gn._curvature_entries(z, None)
    rows2, cols2, values = gn._curvature_entries(z, lam)
    assert not np.any(zeros) and np.array_equal(rows, rows2) and np.array_equal(cols, cols2)
    np.testing.assert_allclose(values, (convex - base).ravel())


def test_convexified_solve_finds_the_default_optimum_on_the_oscillator():
    problem = oscillator_problem(time_warp=NonparametricWarp(), R_v=1.0)
    runs = {}
    for curvature in ("gauss_newton", "convexified"):
        transcription = Transcription(problem)
        runs[curvature] = transcription.solve(
            solver="gauss_newton", tolerance=1e-10, max_iterations=500, solver_options={"curvature": curvature}
        )
        assert runs[curvature].success, (curvature, runs[curvature].message)
    default, convex = runs["gauss_newton"], runs["convexified"]
    assert convex.cost == pytest.approx(default.cost, rel=1e-7)
    np.testing.assert_allclose(convex.u, default.u, atol=1e-4)
    np.testing.assert_allclose(convex.v, default.v, atol=1e-4)


def test_unknown_curvature_is_refused():
    with pytest.raises(InputError, match="curvature"):
        GaussNewtonOptions(curvature="newton").check()
