"""The CasADi + IPOPT benchmark peer (benchmarks/casadi_program.py): the same residual, the same program, a working solve.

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

import ast
from pathlib import Path

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from benchmarks.casadi_program import (  # noqa: E402  (after the importorskip)
    casadi_program,
    marionette_output_symbolic,
    marionette_residual_symbolic,
    solve_casadi_ipopt,
)
from workbench.marionette.body_plan import STRINGS  # noqa: E402
from workbench.marionette.system import Marionette  # noqa: E402
from workbench.mocap.builtin import builtin_dancer  # noqa: E402
from workbench.optim.gauss_newton import GaussNewtonSQP  # noqa: E402
from workbench.optim.schemes import HERMITE_SIMPSON, TRAPEZOID  # noqa: E402
from workbench.optim.transcription import Transcription  # noqa: E402
from workbench.puppet.problem import build_puppet_problem, random_start  # noqa: E402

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
    import benchmarks.casadi_program as module

    transcription, z0, program = small_puppet
    record = module._IterationRecorder._record

    def interrupted_at_the_third_iterate(self, arg):
        if len(self.cost) == 2:
            raise KeyboardInterrupt
        return record(self, arg)

    monkeypatch.setattr(module._IterationRecorder, "_record", interrupted_at_the_third_iterate)
    with pytest.raises(KeyboardInterrupt):
        solve_casadi_ipopt(transcription, z0, time_limit=20.0, max_iterations=400, program=program)


def test_library_never_imports_casadi():
    """casadi is a benchmark-only dependency (the ``bench`` extra): no module under ``workbench/`` imports it."""
    library = Path(__file__).resolve().parents[1] / "workbench"
    offenders = []
    for path in sorted(library.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            offenders += [f"{path.name}: {name}" for name in names if name.split(".")[0] == "casadi"]
    assert not offenders
