"""The Gauss-Newton SQP under numerical trouble: it keeps what it found, and its linear algebra does not break.

The block in ``tests/data/evr_failing_block.npy`` is one point's 50 x 50 Lagrangian block from the puppet's
DTW start (default mesh, no rollout, iteration 21): LAPACK's MRRR eigensolver (``?syevr``) stops on it
with "Internal Error" (scipy#17880), which used to end that start at its initial guess.
"""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from tests.test_transcription import oscillator_problem
from workbench.errors import InputError
from workbench.optim.gauss_newton import GaussNewtonOptions, GaussNewtonSQP
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription

BLOCK = Path(__file__).parent / "data" / "evr_failing_block.npy"


def test_convexify_clips_the_block_mrrr_fails_on():
    block = np.load(BLOCK)
    convex = GaussNewtonSQP.convexify(block[None])[0]
    eigenvalues = np.linalg.eigvalsh(block)
    assert eigenvalues.min() < -100  # the block is far from PSD: the clipping matters
    # PSD to roundoff, and exactly the block's nonnegative spectral part: block - convex = its negative part.
    assert np.linalg.eigvalsh(convex).min() >= -1e-10 * np.abs(eigenvalues).max()
    values, vectors = scipy.linalg.eigh(block, driver="evd")
    negative = (vectors * np.minimum(values, 0.0)) @ vectors.T
    np.testing.assert_allclose(block - convex, negative, atol=1e-10 * np.abs(eigenvalues).max())


def test_a_numerical_failure_mid_solve_keeps_the_steps_taken(monkeypatch):
    # The curvature fails at the third iterate: the run ends there as `failed`, with the two steps it took
    # (it used to be caught above the solver, which then returned the initial guess).
    transcription = Transcription(oscillator_problem(R_v=0.2))
    gn = GaussNewtonSQP.from_transcription(transcription)
    calls = {"count": 0}
    original = GaussNewtonSQP._curvature_entries

    def failing(self, z, lam, **options):
        calls["count"] += 1
        if calls["count"] == 3:
            raise np.linalg.LinAlgError("Internal Error.")
        return original(self, z, lam, **options)

    monkeypatch.setattr(GaussNewtonSQP, "_curvature_entries", failing)
    z0 = transcription.initial_vector()
    run = gn.solve(z0, GaussNewtonOptions(curvature="convexified", max_iterations=50))
    assert run.status is SolveStatus.FAILED
    assert "LinAlgError after 2 iterations" in run.message
    assert run.iterations == 2 and len(run.cost_history) == 3
    assert gn.cost(run.z) == pytest.approx(run.cost_history[-1], rel=1e-12)
    assert run.cost_history[-1] < run.cost_history[0]


def test_a_start_outside_the_input_rate_rows_is_refused_naming_the_row():
    # The barrier needs a strictly interior start: u stepping up by 1 over a 0.1 s chord is a rate of 10 > 1.
    problem = oscillator_problem(R_v=0.2, u_rate_max=1.0)
    transcription = Transcription(problem)
    z = transcription.initial_vector()
    z[transcription.layout.u[5:, 0]] = 1.0
    with pytest.raises(InputError, match=r"u\[0\] rate above \+rate_max, points 4-5"):
        GaussNewtonSQP.from_transcription(transcription).solve(z)


def test_the_infeasible_path_keeps_the_rows_while_it_corrects_the_dynamics():
    # Without the rollout, each trial is brought back towards the dynamics by chord corrections, which move the
    # inputs and times too: they stop at the fraction to the rows' boundary (the barrier's slacks stay
    # positive).  On the puppet's refinement every corrected trial used to land outside a row (objective inf),
    # and the solve made no step in 115 s; this small case converges either way, and pins the property: from
    # states well off the dynamics, next to binding rows, the infeasible path reaches SNOPT's optimum inside them.
    problem = oscillator_problem(R_v=0.2, u_rate_max=1.0, u_initial=0.0)
    transcription = Transcription(problem)
    snopt = transcription.solve(solver="snopt", tolerance=1e-10)
    engine = GaussNewtonSQP.from_transcription(transcription)
    # From the converged answer (its binding rows' slacks ~1e-10), the states pushed off the dynamics.
    z0 = engine.solve(transcription.initial_vector(), GaussNewtonOptions(tolerance=1e-10, max_iterations=500)).z
    rows = transcription.layout.x[1:]
    z0[rows] += 0.05 * np.random.default_rng(2).normal(size=rows.shape)
    assert transcription.constraint_violation(z0) > 0.05
    run = engine.solve(z0, GaussNewtonOptions(rollout=False, tolerance=1e-10, max_iterations=500))
    assert run.status is SolveStatus.CONVERGED, run.message
    assert transcription.constraint_violation(run.z) < 1e-8
    assert transcription.linear_rows.violation(run.z) == 0.0
    assert engine.cost(run.z) == pytest.approx(snopt.cost, rel=1e-7)


def test_restoring_the_dynamics_does_not_raise_the_damping():
    # Off the constraints a step trades cost for feasibility; judged by the cost alone its ratio is negative and the
    # Levenberg-Marquardt damping doubled at every such step (the puppet's refinement: 0.05 -> 6.6e3 in 18 steps,
    # whose steps then left the defects at 3e-6).  Judged by the l1 merit the step is as good as its model says.
    # The starts are the optimum (its binding rows 1.6e-10 inside) with the states pushed off the dynamics; the
    # restart's barrier curvature there is ~1e17, whose first QP had an exactly zero pivot on every seed (the
    # inertia correction's shift handles it, measured: without it the damping went up tenfold at the first QP), and
    # whose KKT solves end at the roundoff of rows summing ~1e17 (accepted there: ROUNDOFF_RESIDUAL; before, the
    # pivoted LU's answer cost seed 9 a first step to 6.1e-2 off the dynamics, now 8.8e-11).
    problem = oscillator_problem(R_v=0.2, u_rate_max=1.0, u_initial=0.0)
    transcription = Transcription(problem)
    engine = GaussNewtonSQP.from_transcription(transcription)
    z_star = engine.solve(transcription.initial_vector(), GaussNewtonOptions(tolerance=1e-10, max_iterations=500)).z
    rows = transcription.layout.x[1:]
    options = GaussNewtonOptions(rollout=False, tolerance=1e-10, curvature="exact")
    damping = options.damping
    restored = 0
    for seed in range(10):
        z0 = z_star.copy()
        z0[rows] += 0.05 * np.random.default_rng(seed).normal(size=rows.shape)
        if seed == 3:  # this start's first step raises the cost (1.592 -> 1.613) as it lowers the violation
            one = engine.solve(z0, dataclasses.replace(options, max_iterations=1))
            assert one.cost_history[-1] > engine.cost(z0)
            assert one.violation_history[-1] < transcription.constraint_violation(z0)
            assert one.damping < damping  # the merit's ratio > 0.75; the cost's was negative
        # The damping once the dynamics are restored (within three steps): a step taken on them is judged by the
        # cost's ratio, which at this optimum is roundoff (rho 0.05), so it is not counted.
        for steps in (1, 2, 3):
            run = engine.solve(z0, dataclasses.replace(options, max_iterations=steps))
            if run.violation_history[-1] <= 1e-8:
                restored += 1
                assert run.damping <= damping, f"seed {seed}: damping {run.damping:g} after {steps} steps"
                break
    assert restored >= 9  # all ten seeds reach the dynamics in one step (measured)


def test_the_kkt_solves_slow_fallbacks_do_not_start_past_the_time_limit(monkeypatch):
    # GMRES and SuperLU are the KKT solve's fallbacks when refinement stalls; one infeasible-path iteration of the
    # puppet spent 51 s in them and ended a 135 s solve at 152 s (measured).  Here refinement is made to stall
    # (the matrix product the residual is checked with returns zeros) and the factorisation to take longer than
    # the whole limit: the solve must stop at the time limit without starting either fallback.
    import time

    from workbench.optim import gauss_newton as module

    calls = []
    original_factor = module._KKT.factor

    def slow_factor(self, *args, **kwargs):
        original_factor(self, *args, **kwargs)
        time.sleep(0.3)

    monkeypatch.setattr(module._KKT, "factor", slow_factor)
    monkeypatch.setattr(module._KKT, "_times", lambda self, x: np.zeros_like(x))
    monkeypatch.setattr(
        module._KKT, "_preconditioned_solve", lambda self, rhs, start, tolerance=0.0: calls.append("gmres") or start
    )
    monkeypatch.setattr(module._KKT, "_pivoted_solve", lambda self, rhs: calls.append("superlu") or rhs)
    transcription = Transcription(oscillator_problem(R_v=1.0))
    gn = GaussNewtonSQP(transcription)
    z0 = transcription.initial_vector(None)
    started = time.perf_counter()
    run = gn.solve(z0, GaussNewtonOptions(time_limit=0.2))
    assert run.status is SolveStatus.TIME_LIMIT, run.message
    assert calls == [] and time.perf_counter() - started < 2.0


class HalfSolver:
    """Stands in for a poor quasi-definite factorisation: every solve returns half the exact answer, so
    iterative refinement only halves the residual each step and stalls short of its 1e-12."""

    def __init__(self, K):
        self.exact = np.linalg.inv(K)
        self.solves = 0

    def solve(self, rhs):
        self.solves += 1
        return 0.5 * self.exact @ rhs


def stalled_kkt(seed=0):
    from workbench.optim.gauss_newton import _KKT

    rng = np.random.default_rng(seed)
    A = rng.standard_normal((6, 6))
    H = A @ A.T + np.eye(6)
    J = rng.standard_normal((2, 6))
    hr, hc = np.nonzero(np.ones((6, 6)))
    jr, jc = np.nonzero(np.ones((2, 6)))
    kkt = _KKT(6, 2)
    kkt.factor((hr, hc, H[hr, hc]), (jr, jc, J[jr, jc]), np.zeros(6, dtype=bool), 0.0)
    K = np.block([[H, J.T], [J, np.zeros((2, 2))]])
    kkt._factor = HalfSolver(K)
    kkt._scale = np.ones(8)  # the stand-in solves K itself, not the equilibrated S K S
    return kkt, K, rng.standard_normal(8)


def failing_gmres_exact_lu(monkeypatch) -> list:
    """The fallbacks' calls, in order: GMRES made to fail (its start returned), the pivoted LU left exact."""
    from workbench.optim import gauss_newton as module

    calls = []
    monkeypatch.setattr(module._KKT, "_preconditioned_solve", lambda s, r, x, tol=0.0: calls.append("gmres") or x)
    lu = module._KKT._pivoted_solve
    monkeypatch.setattr(module._KKT, "_pivoted_solve", lambda s, r: calls.append("lu") or lu(s, r))
    return calls


def test_the_kkt_fallback_measured_cheaper_goes_first_and_a_built_lu_answers_its_matrix(monkeypatch):
    # When refinement stalls the solve falls back to GMRES or to a pivoted LU.  The LU goes first only once it
    # has been measured cheaper than GMRES (the quick Hermite-Simpson program: 0.07 s against 0.14 s; the
    # default puppet program: 12 s against 0.5-1.3 s), and once built it answers every later solve with the
    # same matrix, without the stalled refinement.
    from workbench.optim import gauss_newton as module

    calls = []
    gmres, lu = module._KKT._preconditioned_solve, module._KKT._pivoted_solve
    monkeypatch.setattr(
        module._KKT, "_preconditioned_solve", lambda s, r, x, tol=0.0: calls.append("gmres") or gmres(s, r, x, tol)
    )
    monkeypatch.setattr(module._KKT, "_pivoted_solve", lambda s, r: calls.append("lu") or lu(s, r))

    kkt, K, rhs = stalled_kkt()
    assert np.max(np.abs(K @ kkt.solve(rhs) - rhs)) < 1e-9
    assert calls == ["gmres"] and kkt._gmres_seconds > 0 and kkt._lu is None  # nothing measured the LU yet

    kkt, K, rhs = stalled_kkt()
    kkt._gmres_seconds, kkt._lu_seconds = 1.0, 0.01  # an LU was measured cheaper than the last GMRES
    calls.clear()
    assert np.max(np.abs(K @ kkt.solve(rhs) - rhs)) < 1e-9
    assert calls == ["lu"]
    solves = kkt._factor.solves
    assert np.max(np.abs(K @ kkt.solve(2 * rhs) - 2 * rhs)) < 1e-9
    assert kkt._factor.solves == solves and calls == ["lu"]  # the LU answered directly

    kkt, K, rhs = stalled_kkt()
    kkt._gmres_seconds, kkt._lu_seconds = 1.0, 10.0  # the LU was dearer: GMRES first
    calls.clear()
    kkt.solve(rhs)
    assert calls == ["gmres"]


def test_a_kkt_solve_asked_for_a_relative_residual_stops_refining_there(monkeypatch):
    # The chord corrections solve only to CHORD_RTOL of the violation they correct (the iteration itself corrects
    # the rest): on the puppet's start 0 that halved the factor solves in 60 s (1071 -> 530) and took 35
    # iterations to 3.226 where 28 took 3.334 (measured).  With a factorisation that halves the residual per
    # step, 1e-2 takes seven solves, no fallback, while to roundoff refinement stalls and GMRES takes over.
    from workbench.optim import gauss_newton as module

    calls = []
    gmres = module._KKT._preconditioned_solve
    monkeypatch.setattr(
        module._KKT, "_preconditioned_solve", lambda s, r, x, tol=0.0: calls.append("gmres") or gmres(s, r, x, tol)
    )
    kkt, K, rhs = stalled_kkt(1)
    x = kkt.solve(rhs, rtol=1e-2)
    assert np.max(np.abs(K @ x - rhs)) <= 1e-2 * np.max(np.abs(rhs))
    assert kkt._factor.solves == 7 and calls == []
    assert 0 < module.CHORD_RTOL < 1
    x = kkt.solve(rhs)
    assert calls == ["gmres"] and np.max(np.abs(K @ x - rhs)) < 1e-9


def test_a_chord_step_takes_its_refined_solution_without_the_slow_fallbacks(monkeypatch):
    # A chord step is judged by the violation it leaves, so its solve needs no GMRES or LU when refinement stalls
    # (they had cost the puppet's starts up to 2 s per chord step).  With a factorisation that halves the residual
    # per step: ten refinements, no fallback, the residual left 2^-11 of the right-hand side.  And the SQP's chord steps
    # ask for exactly that, while its main steps keep the fallbacks.
    from workbench.optim import gauss_newton as module

    calls = []
    monkeypatch.setattr(module._KKT, "_preconditioned_solve", lambda s, r, x, tol=0.0: calls.append("gmres") or x)
    monkeypatch.setattr(module._KKT, "_pivoted_solve", lambda s, r: calls.append("lu") or r)
    kkt, K, rhs = stalled_kkt(2)
    x = kkt.solve(rhs, rtol=1e-6, fallbacks=False)
    assert calls == [] and kkt._factor.solves == 11
    # The first solve leaves rhs / 2, each refinement halves it: the residual left is exactly rhs 2^-11.
    np.testing.assert_allclose(K @ x - rhs, -(2.0**-11) * rhs, rtol=1e-9, atol=1e-15)

    monkeypatch.undo()
    asked = []
    original = module._KKT.solve
    monkeypatch.setattr(
        module._KKT,
        "solve",
        lambda s, r, rtol=0.0, fallbacks=True: asked.append((rtol, fallbacks)) or original(s, r, rtol, fallbacks),
    )
    transcription = Transcription(oscillator_problem(R_v=0.2))
    run = GaussNewtonSQP.from_transcription(transcription).solve(
        transcription.initial_vector(), GaussNewtonOptions(rollout=False, max_iterations=20)
    )
    assert run.iterations > 0
    assert {fallbacks for rtol, fallbacks in asked if rtol > 0} == {False}  # the chord steps
    assert {fallbacks for rtol, fallbacks in asked if rtol == 0} == {True}  # the main steps


def test_a_chord_step_whose_kkt_solve_fails_ends_the_corrections_not_the_solve(monkeypatch):
    # A chord correction's KKT solve may fail (a non-finite solution, or a singular pivoted LU): that trial point
    # is then left as it is and the line search judges it, as when a correction no longer halves the violation.
    # Before, the ValueError escaped the solve.  Here every chord step's solve fails (the main steps' do not).
    from workbench.optim import gauss_newton as module

    original = module._KKT.solve
    failures = []

    def failing_chord_steps(self, rhs, rtol=0.0, fallbacks=True):
        if rtol > 0:
            failures.append(rtol)
            raise ValueError("non-finite KKT solution")
        return original(self, rhs, rtol, fallbacks)

    monkeypatch.setattr(module._KKT, "solve", failing_chord_steps)
    transcription = Transcription(oscillator_problem(R_v=0.2))
    engine = GaussNewtonSQP.from_transcription(transcription)
    z0 = transcription.initial_vector()
    run = engine.solve(z0, GaussNewtonOptions(rollout=False, max_iterations=20))
    assert failures and run.status is not SolveStatus.FAILED, run.message
    assert engine.cost(run.z) <= engine.cost(z0) and transcription.constraint_violation(run.z) < 1e-6


def test_a_pivoted_lu_that_would_end_past_the_time_limit_is_not_started(monkeypatch):
    # SuperLU cannot be interrupted: one on the puppet's default program took 27 s and ended its start at 125.7 s
    # of 112.  After GMRES fails, the LU starts only if it is expected to end in time (the last LU's seconds, else
    # LU_COST_FACTOR times the QDLDL factorisation); otherwise the solve raises ValueError, which the SQP answers
    # with more damping (a main step) or by ending its chord corrections.
    import time

    from workbench.optim import gauss_newton as module

    calls = failing_gmres_exact_lu(monkeypatch)

    kkt, K, rhs = stalled_kkt(2)
    kkt._factor_seconds = 0.1  # expected LU: 100 x 0.1 s or more, against 1 s left
    kkt.deadline = time.perf_counter() + 1.0
    with pytest.raises(ValueError, match="would end past the time limit"):
        kkt.solve(rhs)
    assert calls == ["gmres"]

    kkt, K, rhs = stalled_kkt(2)
    kkt._factor_seconds = 0.1
    kkt._lu_seconds = 0.01  # an LU was measured: its time is the estimate
    kkt._gmres_seconds = 0.001  # and dearer than GMRES, so GMRES still goes first
    kkt.deadline = time.perf_counter() + 1.0
    calls.clear()
    x = kkt.solve(rhs)
    assert calls == ["gmres", "lu"] and np.max(np.abs(K @ x - rhs)) < 1e-9
    assert module.LU_COST_FACTOR * 0.17 > 27.0  # covers the default program's measured LU (27 s, 0.17 s updates)

    # Expected to take 0.4 s of the 1 s left: it would end in time, but not with the margin SuperLU needs (one took
    # 115 s on the refinement's 1,485-point program, 2.07 times what was expected).
    kkt, K, rhs = stalled_kkt(2)
    kkt._factor_seconds = 0.1
    kkt._lu_seconds = 0.4
    kkt._gmres_seconds = 0.001
    kkt.deadline = time.perf_counter() + 1.0
    calls.clear()
    with pytest.raises(ValueError, match="would end past the time limit"):
        kkt.solve(rhs)
    assert calls == ["gmres"]


def test_a_pivoted_lu_is_not_built_on_a_kkt_matrix_above_the_row_cap(monkeypatch):
    # SuperLU on the puppet's KKT matrices took 9.6 s (27,410 rows) and 96 s (66,284) against QDLDL's 61 and 216 ms,
    # and with 360 s a start one such LU took 128 s of a solve near convergence: above LU_MAX_ROWS the solve raises
    # ValueError after GMRES instead, deadline or not, and the SQP damps the step more (one factorisation).
    from workbench.optim import gauss_newton as module

    calls = failing_gmres_exact_lu(monkeypatch)

    kkt, K, rhs = stalled_kkt(3)
    assert kkt.deadline is None and kkt.size == 8
    monkeypatch.setattr(module, "LU_MAX_ROWS", 7)
    with pytest.raises(ValueError, match="not built on 8 rows"):
        kkt.solve(rhs)
    assert calls == ["gmres"]

    monkeypatch.setattr(module, "LU_MAX_ROWS", 8)  # at the cap: built, and exact
    calls.clear()
    x = kkt.solve(rhs)
    assert calls == ["gmres", "lu"] and np.max(np.abs(K @ x - rhs)) < 1e-9
    monkeypatch.undo()
    # The cap sits between the quick Hermite-Simpson program (3,416 rows, its LU 0.07-0.10 s) and the coarse mesh's.
    assert 3_416 < module.LU_MAX_ROWS < 27_410


def test_a_kkt_solve_at_its_rows_roundoff_is_accepted_without_the_fallbacks(monkeypatch):
    # Two variables whose Hessian block [[1e13, 1e13 - 1], [1e13 - 1, 1e13]] (eigenvalues 1 and 2e13 - 1, the scale of
    # the barrier's curvature late in a puppet solve) is solved along its soft direction: b = (0.1, -0.1) is
    # the eigenvector of eigenvalue 1, so x = (0.1, -0.1) exactly, and each row sums terms of 1e12.  Their
    # roundoff (~1e-4) is above the absolute tolerance 1e-9 (1 + |b|), so refinement cannot meet it; no solver
    # in double precision could.  The solve must take the answer as it is (each row's residual within 1e-12 of
    # the magnitudes it sums) instead of starting GMRES and the pivoted LU, or, on the puppet's 75,584 rows,
    # failing (the solver then raised the damping tenfold).
    from workbench.optim.gauss_newton import _KKT, ROUNDOFF_RESIDUAL

    calls = failing_gmres_exact_lu(monkeypatch)
    big = 1e13
    H = np.array([[big, big - 1, 0], [big - 1, big, 0], [0, 0, 1.0]])
    J = np.array([[0.0, 0.0, 1.0]])
    hr, hc = np.nonzero(H)
    kkt = _KKT(3, 1)
    kkt.factor((hr, hc, H[hr, hc]), (np.array([0]), np.array([2]), np.array([1.0])), np.zeros(3, bool), 0.0)
    rhs = np.array([0.1, -0.1, 0.0, 0.0])
    x = kkt.solve(rhs)
    assert calls == []
    K = np.block([[H, J.T], [J, np.zeros((1, 1))]])
    residual = np.abs(rhs - K @ x)
    assert residual.max() > 1e-9 * (1 + np.abs(rhs).max())  # the absolute test fails: roundoff, as argued
    assert np.all(residual <= ROUNDOFF_RESIDUAL * (np.abs(K) @ np.abs(x) + np.abs(rhs)))
    # Forward error within the condition number times the precision (2e13 x 1.1e-16 = 2e-3 of |x|).
    np.testing.assert_allclose(x[:2], [0.1, -0.1], rtol=1e-2)
