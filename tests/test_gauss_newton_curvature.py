"""The Gauss-Newton SQP's optional curvature (``GaussNewtonOptions.curvature``: ``"convexified"``, ``"exact"``).

The assembled Lagrangian Hessian (the Gauss-Newton Hessian plus :meth:`GaussNewtonSQP.curvature_blocks`,
before convexification) against central differences of the Lagrangian's gradient ``grad f + J^T lam``
on a small Hermite-Simpson puppet (fixed seeds); the convexified blocks are PSD; the exact curvature's
inertia correction gives the KKT matrix the inertia of a descent step (against dense eigenvalues);
convexified and exact solves find the default's optimum on the oscillator; and the exact curvature's
active set does not cycle at one iterate where it did.
"""

import collections
import re

import numpy as np
import pytest
import scipy.sparse as sp

from tests.test_transcription import oscillator_problem
from workbench.errors import DimensionError, InputError, SolverError
from workbench.mocap.builtin import builtin_dancer
from workbench.optim.gauss_newton import GaussNewtonOptions, GaussNewtonSQP
from workbench.optim.schemes import HERMITE_SIMPSON
from workbench.optim.status import SolveStatus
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
    # clipped there): directions with d_c = 0, compared on every row but c's.  Central differences of the gradient
    # are off by O(eps^2) times its third derivatives: measured 4.2e-9 to 3.4e-8 of the largest entry at eps = 1e-6,
    # 100 times that at 1e-5, so the bar is 1e-6.  That the error falls as eps^2 says the Hessian is exact (an
    # error in it would stay as eps falls: the marionette kernel's forward differences, before its closed form,
    # left 1.4e-5 to 4.0e-5 here).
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
        ours = H @ d
        errors = []
        for eps in (1e-5, 1e-6):
            fd = (_lagrangian_gradient(gn, z + eps * d, lam) - _lagrangian_gradient(gn, z - eps * d, lam)) / (2 * eps)
            scale = np.max(np.abs(fd[keep]))
            assert scale > 0
            errors.append(np.max(np.abs(ours - fd)[keep]) / scale)
        assert errors[1] <= 1e-6
        assert errors[0] > 30 * errors[1]  # the differences' truncation, not an error of H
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
    # The marionette's form gives residual_curvature (one compiled loop of the closed form); without it the SQP
    # differences the residual's Jacobian itself, point by point, centrally.  They agree to the central differences'
    # error (measured 3.3e-7 of the largest entry here; against CasADi's exact Hessian the kernel is within 2e-15 of
    # each row's largest entry, tests/test_casadi_program.py), so the bar is 1e-5.
    import dataclasses

    setup, transcription, gn = puppet
    assert gn.form.residual_curvature is not None
    z, lam = _point(transcription, setup, 5)
    _, batched, base = gn.curvature_blocks(z, lam)
    fallback = GaussNewtonSQP(transcription)
    fallback.form = dataclasses.replace(fallback.form, residual_curvature=None)
    _, looped, base_looped = fallback.curvature_blocks(z, lam)
    np.testing.assert_array_equal(base, base_looped)
    np.testing.assert_allclose(batched, looped, rtol=0, atol=1e-5 * np.max(np.abs(looped)))


@pytest.mark.parametrize("jacobian", [False, True])
def test_the_systems_batched_residual_equals_the_per_point_calls(puppet, jacobian):
    # The marionette's form gives residual_batch (one compiled loop over the points); without it the SQP calls
    # the residual once per point.  Both run the same compiled inverse dynamics in the same order, so the
    # constraints and their Jacobian agree to the last bit.
    import dataclasses

    setup, transcription, gn = puppet
    assert gn.form.residual_batch is not None
    z, _ = _point(transcription, setup, 7)
    looped = GaussNewtonSQP(transcription)
    looped.form = dataclasses.replace(looped.form, residual_batch=None)
    batched_c, batched_J = gn._constraints(z, jacobian=jacobian)
    looped_c, looped_J = looped._constraints(z, jacobian=jacobian)
    np.testing.assert_array_equal(batched_c, looped_c)
    if jacobian:
        for batched_part, looped_part in zip(batched_J, looped_J):
            np.testing.assert_array_equal(batched_part, looped_part)
    else:
        assert batched_J is None and looped_J is None


def test_a_batched_residual_of_the_wrong_shape_is_refused_in_one_line(puppet):
    import dataclasses

    setup, transcription, _ = puppet
    gn = GaussNewtonSQP(transcription)
    gn.form = dataclasses.replace(
        gn.form, residual_batch=lambda X, U, t, F, jacobian: (np.zeros((X.shape[0], 11)), np.zeros((X.shape[0], 11, 3)))
    )
    z, _ = _point(transcription, setup, 8)
    gn._constraints(z, jacobian=False)  # R has its shape: only the Jacobian's blocks are wrong
    with pytest.raises(
        SolverError, match=r"residual_batch returned blocks of shape \(21, 11, 3\), expected \(21, 11, 41\)"
    ):
        gn._constraints(z, jacobian=True)
    with pytest.raises(DimensionError, match="residual_batch F must have shape"):
        transcription.problem.system.residual_batch(np.zeros((2, 30)), None, None, np.zeros((2, 10)), True)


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


@pytest.mark.parametrize("curvature", ["convexified", "exact"])
def test_curved_solve_finds_the_default_optimum_on_the_oscillator(curvature):
    problem = oscillator_problem(time_warp=NonparametricWarp(), R_v=1.0)
    runs = {}
    for name in ("gauss_newton", curvature):
        transcription = Transcription(problem)
        runs[name] = transcription.solve(
            solver="gauss_newton", tolerance=1e-10, max_iterations=500, solver_options={"curvature": name}
        )
        assert runs[name].success, (name, runs[name].message)
    default, curved = runs["gauss_newton"], runs[curvature]
    assert curved.cost == pytest.approx(default.cost, rel=1e-7)
    np.testing.assert_allclose(curved.u, default.u, atol=1e-4)
    np.testing.assert_allclose(curved.v, default.v, atol=1e-4)


def _dense_inertia(kkt):
    K = sp.bmat([[kkt.H, kkt.J.T], [kkt.J, None]]).toarray()  # the unregularised matrix the factors stand for
    eigenvalues = np.linalg.eigvalsh(K)
    tiny = 1e-9 * np.max(np.abs(eigenvalues))
    return int(np.sum(eigenvalues > tiny)), int(np.sum(eigenvalues < -tiny))


@pytest.mark.parametrize("multiplier_scale", [1e-3, 30.0])
def test_inertia_correction_gives_the_kkt_matrix_a_descent_inertia(multiplier_scale):
    # The oscillator's defects are bilinear in the warp's theta and the states, so the exact curvature is
    # indefinite; with small multipliers the Gauss-Newton part dominates and no shift is needed, with large
    # ones the reduced Hessian is indefinite.  The pivots' count must agree with the dense eigenvalues
    # (Sylvester), and after the correction the KKT matrix has n positive and m negative eigenvalues.
    from workbench.optim.gauss_newton import _KKT

    transcription = Transcription(oscillator_problem(time_warp=NonparametricWarp(), R_v=1.0, num_knots=15))
    gn = GaussNewtonSQP(transcription)
    rng = np.random.default_rng(7)
    z = transcription.initial_vector(None) + 0.1 * rng.standard_normal(gn.num_vars)
    lam = multiplier_scale * rng.standard_normal(gn.num_constraints)
    _, _, cost_entries = gn._cost_derivatives(z)
    curvature_entries = gn._curvature_entries(z, lam, convexified=False)
    H_entries = tuple(np.concatenate([a, b]) for a, b in zip(cost_entries, curvature_entries))
    _, J_entries = gn._constraints(z, jacobian=True)
    J_all = gn._kkt_entries(J_entries)
    kkt = _KKT(gn.num_vars, gn.num_constraints + gn.num_rows)
    active = gn.equal.copy()
    kkt.factor(H_entries, J_all, active, 1e-8)
    descent = (gn.num_vars, gn.num_constraints + gn.num_rows)
    assert kkt.has_descent_inertia() == (_dense_inertia(kkt) == descent)
    assert kkt.has_descent_inertia() == (multiplier_scale < 1)  # not vacuous: both cases occur
    shift, tries = kkt.correct_inertia(H_entries, J_all, active, 1e-8, None, 0.0)
    assert (shift > 0) == (multiplier_scale > 1) and (tries > 0) == (shift > 0)
    assert kkt.has_descent_inertia() and _dense_inertia(kkt) == descent


def test_unknown_curvature_is_refused():
    with pytest.raises(InputError, match="curvature"):
        GaussNewtonOptions(curvature="newton").check()


@pytest.mark.parametrize(
    "R_v, seed, scale",
    [
        # Held, a bound's tangent space needed no inertia shift; the unshifted model's multiplier released it,
        # the released set's model needed delta_w = 1 and its step met the bound again: hold, release, ...
        (0.2, 0, 0.3),
        # No shift at all: hold 3 bounds, release 1, release 2, hold 2, release 2, hold 3, ... (degenerate).
        (1.0, 2, 1.0),
    ],
    ids=["inertia-shift", "degenerate"],
)
def test_exact_curvature_active_set_does_not_cycle_at_one_iterate(R_v, seed, scale, capsys):
    # Both cycled at one iterate until the 10 max_iterations + 100 QPs ended the solve (line_search_failed
    # after 3,100 QPs and 16 and 2 steps; 1,213 and 2,475 holds and releases at that iterate).  Now one QP model
    # per iterate (the shift does not fall within it) and bounds released and met again there stay held.
    problem = oscillator_problem(R_v=R_v, x_min=[-0.6, -np.inf])
    transcription = Transcription(problem)
    gn = GaussNewtonSQP(transcription)
    rng = np.random.default_rng(seed)
    z0 = np.clip(transcription.initial_vector(None) + scale * rng.standard_normal(gn.num_vars), gn.lb, gn.ub)
    # tolerance 1e-12: the predicted-decrease test at 1e-10 stopped one path 2e-11 above the optimum with a scaled
    # KKT residual of 1.01e-6 (after the damping's ratio became the merit's off the constraints; 2.5e-7 at 1e-12)
    options = GaussNewtonOptions(curvature="exact", tolerance=1e-12, max_iterations=300, rollout=False, verbose=True)
    run = gn.solve(z0, options)
    assert run.status is SolveStatus.CONVERGED, run.message
    reference = transcription.solve(solver="snopt", tolerance=1e-10)
    assert reference.success, reference.message
    # A first-order point of the program (the measure), as low as SNOPT's: the inertia-shift case's
    # program has two optima within 1e-4 (1.621019 and 1.621103; SNOPT ends at the second from the default
    # guess, this solve at the first).
    assert gn.kkt_residual(run.z)["scaled"] <= 1e-6
    assert reference.cost - 1e-4 <= run.cost_history[-1] <= reference.cost * (1 + 1e-8)
    events = collections.Counter(
        int(found.group(1))
        for line in capsys.readouterr().out.splitlines()
        if (found := re.search(r"gauss-newton (\d+): (released|holding)", line))
    )
    assert events  # the bound is held and released here: not vacuous
    # Measured: at most 3 and 6 holds and releases at one iterate, against 1,213 and 2,475 in the cycles.
    assert max(events.values()) <= 10, events.most_common(3)
