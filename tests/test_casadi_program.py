"""CasADi + IPOPT with exact Hessians (workbench/optim/casadi_ipopt.py, workbench/marionette/symbolic.py): the same
residual, the same program, a working solve.

Tolerance of the residual checks: the symbolic port evaluates the kernel's formulas in the same
floating-point operations up to the order of a few sums (at most ~10 terms of the largest entry's
size), so the two differ by a few units of roundoff, ~1e-15 of the largest entry; 1e-12 of the
largest entry (per row of a Jacobian: a row is one generalized force's derivatives, whose entries
mix the stiff strings' N/m with the masses' kg) leaves three orders of margin and would still catch
any wrong term, which changes an entry by O(1) of its size.  The states cover slack strings (60-95 %
of their rest lengths: tensions of mN) and taut ones (102-115 %: tensions of a few N up to ~7e4 N,
where the exponential stiffening dominates every row).
"""

from __future__ import annotations

import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from workbench.marionette.body_plan import STRINGS
from workbench.marionette.symbolic import marionette_output_symbolic, marionette_residual_symbolic
from workbench.marionette.system import Marionette
from workbench.mocap.builtin import builtin_dancer
from workbench.optim.casadi_ipopt import casadi_program, solve_casadi_ipopt
from workbench.optim.gauss_newton import GaussNewtonSQP
from workbench.optim.schemes import HERMITE_SIMPSON, TRAPEZOID
from workbench.optim.solution import InitialGuess
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription
from workbench.puppet.problem import build_puppet_problem, random_start

RTOL = 1e-12


@pytest.fixture(scope="module")
def marionette():
    return Marionette()


@pytest.fixture(scope="module")
def symbolic_derivatives(marionette):
    """``(R, R_x, R_F)`` of the symbolic port as one numeric CasADi function of ``(x, F)``."""
    residual = marionette_residual_symbolic(marionette)
    x, F = ca.SX.sym("x", 30), ca.SX.sym("F", 11)
    R = residual(x, ca.DM.zeros(8), 0.0, F)
    return ca.Function("derivatives", [x, F], [R, ca.jacobian(R, x), ca.jacobian(R, F)])


def _state(system, rng, stretch):
    """A random state whose four strings are ``stretch`` (4,) times their rest lengths, in random directions."""
    q = rng.normal(size=11) * 0.4
    rho = system.points(q)
    p = np.zeros((4, 2))
    for i, (k, j) in enumerate(STRINGS):
        direction = rng.normal(size=2)
        direction /= np.linalg.norm(direction)
        p[j] = rho[k] + stretch[i] * system.strings.rest_lengths[i] * direction
    return system.state(q, rng.normal(size=11) * 3.0, p)


def _close(actual, expected, rtol=RTOL):
    """``|actual - expected| <= rtol * max|expected|`` per row (a vector is one row)."""
    actual, expected = np.atleast_2d(actual), np.atleast_2d(expected)
    scale = np.abs(expected).max(axis=1, keepdims=True)
    return np.all(np.abs(actual - expected) <= rtol * scale)


@pytest.mark.parametrize("strings", ["slack", "taut", "mixed"])
def test_symbolic_residual_matches_numba_kernel_value_and_jacobians(marionette, symbolic_derivatives, strings):
    assert marionette.compiled, "the numba kernels are what the port is checked against"
    rng = np.random.default_rng({"slack": 1, "taut": 2, "mixed": 3}[strings])
    for _ in range(5):
        if strings == "slack":
            stretch = rng.uniform(0.6, 0.95, 4)
        elif strings == "taut":
            stretch = rng.uniform(1.02, 1.15, 4)
        else:
            stretch = np.where(rng.random(4) < 0.5, rng.uniform(0.6, 0.95, 4), rng.uniform(1.02, 1.15, 4))
        x = _state(marionette, rng, stretch)
        F = rng.normal(size=11) * 10.0
        R, R_x, _, _, M = marionette.residual(x, np.zeros(8), 0.0, F)
        R_s, R_x_s, M_s = (np.asarray(value) for value in symbolic_derivatives(x, F))
        assert _close(R_s.ravel(), R)
        assert _close(R_x_s, R_x)
        assert _close(M_s, M)


def test_symbolic_output_matches_point_positions(marionette):
    output = marionette_output_symbolic(marionette)
    rng = np.random.default_rng(4)
    for _ in range(5):
        x = _state(marionette, rng, np.ones(4))
        y, _ = marionette.h_jacobian(x)
        assert _close(np.asarray(output(x)).ravel(), y)


@pytest.mark.parametrize("strings", ["slack", "taut"])
def test_residual_curvature_kernel_matches_the_exact_hessian_of_the_symbolic_residual(marionette, strings):
    # The kernel is the closed form of the virtual work's second derivatives (its docstring derives each term), the
    # same formulas CasADi differentiates symbolically here: they differ by the order of a few sums, measured within
    # 1.8e-15 of each row's largest entry on these states, so the bar is the residual checks' 1e-12 (a wrong or
    # missing term, the F columns' dM/dx or the nu-nu centripetal block, changes entries by O(1) of their size; the
    # forward differences this kernel replaced were 7.2e-5 off).
    rng = np.random.default_rng({"slack": 11, "taut": 12}[strings])
    x, F, lam = ca.SX.sym("x", 30), ca.SX.sym("F", 11), ca.SX.sym("lam", 11)
    R = marionette_residual_symbolic(marionette)(x, ca.DM.zeros(8), 0.0, F)
    hessian = ca.Function("H", [x, F, lam], [ca.hessian(ca.dot(lam, R), ca.vertcat(x, F))[0]])
    low, high = (0.6, 0.95) if strings == "slack" else (1.02, 1.1)
    X = np.stack([_state(marionette, rng, rng.uniform(low, high, 4)) for _ in range(4)])
    Fs = rng.normal(size=(4, 11)) * 10.0
    Lam = rng.normal(size=(4, 11))
    ours = marionette.residual_curvature(X, np.zeros((4, 8)), np.zeros(4), Fs, Lam)
    assert ours.shape == (4, 41, 41)
    for p in range(4):
        exact = np.asarray(hessian(X[p], Fs[p], Lam[p]))
        assert np.max(np.abs(exact[30:, 30:])) == 0  # R is affine in F
        assert np.max(np.abs(exact[:30, 30:])) > 0 and np.max(np.abs(exact[11:22, 11:22])) > 0
        assert _close(ours[p], exact)


def test_output_curvature_closed_form_matches_the_exact_hessian_and_the_default_differences(marionette):
    from workbench.systems.base import ControlSystem

    rng = np.random.default_rng(13)
    x, G = ca.SX.sym("x", 30), ca.SX.sym("G", 20)
    y = marionette_output_symbolic(marionette)(x)
    hessian = ca.Function("H", [x, G], [ca.hessian(ca.dot(G, y), x)[0]])
    X = np.stack([_state(marionette, rng, np.ones(4)) for _ in range(3)])
    weights = rng.normal(size=(3, 20))
    ours = marionette.output_curvature(X, weights)
    differenced = ControlSystem.output_curvature(marionette, X, weights)  # the base class's default
    for p in range(3):
        exact = np.asarray(hessian(X[p], weights[p]))
        assert np.max(np.abs(exact[11:, :])) == 0  # y reads q only
        assert _close(ours[p], exact[:11, :11])  # closed form: roundoff only
        assert _close(differenced[p], exact[:11, :11], rtol=1e-7)  # O(step^2) differences


@pytest.fixture(scope="module", params=[TRAPEZOID, HERMITE_SIMPSON], ids=lambda scheme: scheme.name)
def small_puppet(request):
    """The 0.5 s, 11-knot puppet with the study's handle-acceleration bound: its transcription, start 0's guess
    and the CasADi program."""
    setup = build_puppet_problem(builtin_dancer(), 0.5, 11, scheme=request.param, handle_acceleration=20.0)
    transcription = Transcription(setup.problem, rollout="discrete")
    z0 = transcription.initial_vector(random_start(setup, 0))
    return transcription, z0, casadi_program(transcription)


def test_casadi_program_equals_gauss_newton_constraints_and_cost_at_a_random_point(small_puppet):
    transcription, z0, program = small_puppet
    engine = GaussNewtonSQP(transcription)
    assert program.num_vars == transcription.prog.num_vars()
    assert program.num_equalities == engine.num_constraints
    rng = np.random.default_rng(5)
    z = z0 + 0.02 * rng.normal(size=z0.size) * (1.0 + np.abs(z0))
    cost, g = program.evaluate(z)
    expected = engine.constraints(z)
    assert np.max(np.abs(g[: program.num_equalities] - expected)) <= 1e-12 * max(1.0, np.abs(expected).max())
    assert cost == pytest.approx(engine.cost(z), rel=1e-12)
    # The rest of g: the input-rate rows (the nonparametric warp's rate bounds are a box, no rows), same bounds.
    rows = transcription.linear_rows
    assert rows.num_rows == 2 * (transcription.problem.num_points - 1) * 8
    np.testing.assert_allclose(g[program.num_equalities :], rows.A @ z, rtol=1e-14, atol=1e-14)
    np.testing.assert_array_equal(program.lbg[program.num_equalities :], rows.lower)
    np.testing.assert_array_equal(program.ubg[program.num_equalities :], rows.upper)
    lower, upper = transcription.bounds()
    np.testing.assert_array_equal(program.lbx, lower)
    np.testing.assert_array_equal(program.ubx, upper)


def test_short_ipopt_solve_reduces_the_cost_and_ends_feasible(small_puppet):
    transcription, z0, program = small_puppet
    run = solve_casadi_ipopt(transcription, z0, time_limit=20.0, max_iterations=400, program=program)
    initial = transcription.cost(z0)
    assert run.cost < 0.5 * initial
    assert run.cost == pytest.approx(transcription.cost(run.z), rel=1e-10)
    assert transcription.constraint_violation(run.z) <= 1e-5  # Drake's own evaluation of every constraint
    assert run.violation <= 1e-5
    assert run.iterations >= 1 and len(run.cost_history) == len(run.seconds_history) >= run.iterations
    assert np.all(np.diff(run.seconds_history) >= 0)
    assert run.cost_history[0] == pytest.approx(initial, rel=1e-12)
    assert run.seconds_to_within(run.cost, feasibility=1e-5) is not None


def test_an_interrupt_during_the_solve_ends_it_instead_of_being_swallowed(small_puppet, monkeypatch):
    """SIGINT/SIGTERM reach Python in IPOPT's iteration callback; CasADi would report them as a failed solve."""
    import workbench.optim.casadi_ipopt as module

    transcription, z0, program = small_puppet
    record = module._IterationRecorder._record

    def interrupted_at_the_third_iterate(self, arg):
        if len(self.cost) == 2:
            raise KeyboardInterrupt
        return record(self, arg)

    monkeypatch.setattr(module._IterationRecorder, "_record", interrupted_at_the_third_iterate)
    with pytest.raises(KeyboardInterrupt):
        solve_casadi_ipopt(transcription, z0, time_limit=20.0, max_iterations=400, program=program)


def test_the_library_loads_casadi_only_when_a_casadi_solve_asks_for_it():
    """Importing the library, its solvers and the marionette, and solving with Gauss-Newton, never loads casadi
    (a 40 MB import); it is loaded by workbench.optim.casadi_ipopt and workbench.marionette.symbolic only."""
    script = (
        "import sys, workbench, workbench.optim, workbench.marionette, workbench.puppet; "
        "from workbench.optim.transcription import Transcription; "
        "from workbench.marionette.system import Marionette; Marionette(); "
        "print('casadi' in sys.modules)"
    )
    loaded = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    assert loaded.stdout.strip() == "False", loaded.stderr


def test_the_transcription_solves_with_casadi_ipopt_and_reports_it_as_its_other_solvers(small_puppet):
    # Stopped after 60 iterations, IPOPT's iterate is off the dynamics (its iterates are feasible only in the
    # limit); the solve's answer is that iterate projected onto the constraints, at nearly the same cost.
    transcription, z0, _ = small_puppet
    parts = transcription.unpack(z0)
    guess = InitialGuess(x=parts["x"], u=parts["u"], theta=parts["theta"], c=parts["c"])
    progress = []
    solution = transcription.solve(
        guess,
        solver="casadi_ipopt",
        max_iterations=60,
        progress=lambda count, cost, elapsed: progress.append(count),
        progress_seconds=0.0,
        solver_options={"mu_strategy": "adaptive"},
    )
    assert solution.solver == "casadi_ipopt" and solution.status is SolveStatus.MAX_ITERATIONS, solution.message
    assert solution.iterations == 60 and progress[-1] == 60
    assert solution.initial_cost == pytest.approx(transcription.cost(z0), rel=1e-9)
    assert solution.cost < solution.initial_cost
    assert solution.max_constraint_violation <= 1e-8, solution.message
    histories = (solution.cost_history, solution.cost_history_seconds, solution.violation_history)
    projected = "projected onto them" in solution.message
    assert [len(history) for history in histories] == [61 + projected] * 3
    assert solution.violation_history[-1] <= 1e-8 and solution.cost_history[-1] == pytest.approx(solution.cost)
    if projected:  # the projection moves the cost by g . dz only
        assert solution.cost == pytest.approx(solution.cost_history[-2], rel=1e-3)


def test_projection_moves_a_perturbed_point_back_onto_the_constraints_by_about_the_perturbation(small_puppet):
    # A feasible point (the guess's discrete rollout) moved by 1e-5: minimum-norm Newton steps bring it back to
    # 1e-9 in a few steps, moving it by about as much as it was moved (the least-norm correction is at most
    # the perturbation's size in the free variables; 10x allows for the bounds held).
    transcription, z0, _ = small_puppet
    engine = GaussNewtonSQP(transcription)
    rng = np.random.default_rng(11)
    perturbed = np.clip(z0 + 1e-5 * rng.normal(size=z0.size), engine.lb, engine.ub)
    assert np.max(np.abs(engine.constraints(perturbed))) > 1e-6
    projected, violation = engine.project(perturbed)
    assert violation <= 1e-9 and np.max(np.abs(engine.constraints(projected))) <= 1e-9
    assert np.max(np.abs(projected - perturbed)) <= 10 * np.max(np.abs(perturbed - z0))
    assert np.all(projected >= engine.lb) and np.all(projected <= engine.ub)


def test_the_time_limit_covers_the_set_up_and_ends_the_solve_as_a_time_limit(small_puppet):
    # The small program's set-up takes ~0.3 s and an iteration ~10 ms: a 1.5 s limit ends the solve mid-way,
    # by the iteration callback, within an iteration or two of it.  IPOPT's "acceptable" exit is switched off: on a
    # fast machine (2026-12-24) the trapezoid's solve met it within the 1.5 s and ended stalled, not at the limit.
    transcription, z0, program = small_puppet
    run = solve_casadi_ipopt(
        transcription,
        z0,
        time_limit=1.5,
        max_iterations=100000,
        tolerance=1e-14,
        program=program,
        options={"ipopt.acceptable_iter": 0},
    )
    assert run.status is SolveStatus.TIME_LIMIT and run.ipopt_status == "Maximum_WallTime_Exceeded"
    assert 1.5 <= run.seconds <= 2.5 and run.iterations >= 1
