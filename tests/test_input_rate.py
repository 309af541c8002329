"""The input-rate bound ``|u_{j+1} - u_j| <= a (t_{j+1} - t_j)`` (a servo's acceleration limit) and ``u(0) = u_initial``.

The rows are checked entry by entry; the solvers on the same program must agree (SNOPT and IPOPT see
the rows as Drake linear constraints, Gauss-Newton holds them in its active set, the descent rejects
trials outside them); the bound must bind where the unbounded optimum is faster, and hold.
"""

import re

import numpy as np
import pytest

from tests.test_transcription import oscillator_problem
from workbench.errors import DimensionError, InputError
from workbench.mocap.builtin import builtin_dancer
from workbench.optim.descent import descend
from workbench.optim.gauss_newton import GaussNewtonOptions
from workbench.optim.linear_rows import input_rate_rows
from workbench.optim.schemes import HERMITE_SIMPSON, TRAPEZOID, graded_knots
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription
from workbench.puppet.problem import build_puppet_problem, dtw_start, random_start


def chord_rates(solution) -> np.ndarray:
    """(N-1, m) ``du/dt`` on the chords between consecutive points, in system time."""
    return np.diff(solution.u, axis=0) / np.diff(solution.w)[:, None]


def test_rows_are_the_chord_bounds_entry_by_entry():
    rng = np.random.default_rng(3)
    N, m = 6, 3
    num_vars = N * m + N + 4
    u_index = rng.permutation(num_vars)[: N * m].reshape(N, m)
    t_index = np.setdiff1d(np.arange(num_vars), u_index)[:N]
    rate = np.array([2.0, np.inf, 0.5])  # the second input is left free: no rows for it
    rows = input_rate_rows(u_index, t_index, rate, num_vars)
    assert rows.num_rows == 2 * (N - 1) * 2
    z = rng.normal(size=num_vars)
    values = rows.A @ z
    expected_violation = 0.0
    r = 0
    for j in range(N - 1):
        for i in (0, 2):
            du = z[u_index[j + 1, i]] - z[u_index[j, i]]
            dt = z[t_index[j + 1]] - z[t_index[j]]
            assert values[r] == pytest.approx(du - rate[i] * dt, abs=1e-14)
            assert values[r + 1] == pytest.approx(du + rate[i] * dt, abs=1e-14)
            assert (rows.upper[r], rows.lower[r + 1]) == (0.0, 0.0)
            assert rows.lower[r] == -np.inf and rows.upper[r + 1] == np.inf
            expected_violation = max(expected_violation, du - rate[i] * dt, -(du + rate[i] * dt))
            r += 2
    assert rows.violation(z) == pytest.approx(max(expected_violation, 0.0), abs=1e-14)


@pytest.mark.parametrize(
    "fields, error, words",
    [
        ({"u_rate_max": 0.0}, InputError, "u_rate_max must be > 0"),
        ({"u_rate_max": [1.0, 2.0]}, DimensionError, "u_rate_max"),
        ({"u_rate_max": np.nan}, InputError, "u_rate_max has NaN"),
        ({"u_initial": 2.0, "u_max": 1.0}, InputError, "u_initial[0] = 2 lies outside u_max"),
        ({"u_initial": np.inf}, InputError, "u_initial has non-finite"),
    ],
)
def test_bad_rate_fields_are_refused_naming_the_field(fields, error, words):
    with pytest.raises(error, match=None) as raised:
        oscillator_problem(**fields)
    assert words in str(raised.value)


@pytest.mark.parametrize(
    "scheme, knots", [(TRAPEZOID, 41), (HERMITE_SIMPSON, 21)], ids=["trapezoid", "hermite_simpson"]
)
@pytest.mark.parametrize("at_rest", [False, True], ids=["free-start", "at-rest"])
def test_gauss_newton_agrees_with_snopt_and_ipopt_and_the_bound_binds(scheme, knots, at_rest):
    # The unbounded optimum's input changes at up to 4.2 /s (measured): a = 1 binds on long stretches.
    # SNOPT and Gauss-Newton end on the constraints (violations ~1e-12) at first-order points to 1e-10,
    # so their costs agree to 1e-8 relative (measured 1e-10); IPOPT's interior iterate sits ~1e-8 inside
    # and may stop at its acceptable level: 1e-6 there (measured 1e-7).
    extra = {"u_rate_max": 1.0, "scheme": scheme, "num_knots": knots}
    if at_rest:
        extra["u_initial"] = 0.0
    problem = oscillator_problem(R_v=0.2, **extra)
    transcription = Transcription(problem)
    # SNOPT at 1e-9: asked 1e-10 it ends at the same point (cost equal to 1e-16) but reports EXIT 40, "current
    # point cannot be improved" (measured on the at-rest trapezoid, numpy 2.4.6).
    snopt = transcription.solve(solver="snopt", tolerance=1e-9)
    ipopt = transcription.solve(solver="ipopt", tolerance=1e-10)
    assert snopt.success and ipopt.status.usable, (snopt.message, ipopt.message)
    ours = transcription.solve(solver="gauss_newton", tolerance=1e-10, max_iterations=500)
    assert ours.status is SolveStatus.CONVERGED, ours.message
    assert ours.max_constraint_violation < 1e-8
    assert ours.cost == pytest.approx(snopt.cost, rel=1e-8)
    assert ours.cost == pytest.approx(ipopt.cost, rel=1e-6)
    rates = np.abs(chord_rates(ours))
    assert rates.max() <= 1.0 + 1e-9
    # Gauss-Newton keeps the rows strictly inside by a log barrier, mu = 1e-9 at the end: a binding chord's
    # slack is mu dtau / lambda (measured: rates within 1e-6 of the bound, multipliers ~1e-3).
    assert np.sum(rates > 1.0 - 1e-5) >= 3  # binds on several chords
    if at_rest:
        assert ours.u[0, 0] == 0.0
    unbounded = Transcription(oscillator_problem(R_v=0.2, scheme=scheme, num_knots=knots)).solve(
        solver="snopt", tolerance=1e-9
    )
    assert np.abs(chord_rates(unbounded)).max() > 2.0 and unbounded.cost < ours.cost - 0.1


@pytest.mark.parametrize(
    "scheme, knots", [(TRAPEZOID, 41), (HERMITE_SIMPSON, 21)], ids=["trapezoid", "hermite_simpson"]
)
@pytest.mark.parametrize("at_rest", [False, True], ids=["free-start", "at-rest"])
def test_barrier_model_steps_reach_the_same_optimum_in_fewer_iterations(scheme, knots, at_rest, capsys):
    # With the exact curvature the QP's quadratised barrier is blind to the binding rows far from their bound:
    # the step crosses them and the fraction to the boundary cuts it, a row or two per iteration (17-30
    # iterations here, measured).  Newton steps on the model with the rows' exact barrier, whenever a step is
    # cut (barrier_model_mu 1 and cut 1: from the first iteration), take it to that model's minimiser inside
    # the rows: 12 iterations on each (measured).  Both converge to 1e-10, so the costs agree as the solvers'
    # above do (1e-8 relative; measured 1e-10).
    extra = {"u_rate_max": 1.0, "scheme": scheme, "num_knots": knots}
    if at_rest:
        extra["u_initial"] = 0.0
    transcription = Transcription(oscillator_problem(R_v=0.2, **extra))
    common = dict(solver="gauss_newton", tolerance=1e-10, max_iterations=500)
    plain = transcription.solve(**common, solver_options=dict(curvature="exact"))
    capsys.readouterr()
    stepped = transcription.solve(
        **common,
        solver_options=dict(
            curvature="exact", barrier_model_steps=4, barrier_model_mu=1.0, barrier_model_cut=1.0, verbose=True
        ),
    )
    assert "barrier model, " in capsys.readouterr().out  # the steps were taken, not skipped
    assert plain.status is SolveStatus.CONVERGED and stepped.status is SolveStatus.CONVERGED, stepped.message
    assert stepped.max_constraint_violation < 1e-8
    assert stepped.cost == pytest.approx(plain.cost, rel=1e-8)
    assert np.abs(chord_rates(stepped)).max() <= 1.0 + 1e-9  # inside the rows: the barrier's slacks positive
    assert stepped.iterations < plain.iterations


def test_the_barrier_model_acts_only_on_steps_cut_below_barrier_model_cut(capsys):
    # The gate is the only difference: with a cut no step falls below, the solve is the plain one step for step
    # (same iterations, the same cost to the last bit, the model never named in the log); with every cut
    # (cut 1) the model's steps are taken, as in the test above.
    transcription = Transcription(oscillator_problem(R_v=0.2, u_rate_max=1.0, scheme=HERMITE_SIMPSON, num_knots=21))
    common = dict(solver="gauss_newton", tolerance=1e-10, max_iterations=500)
    plain = transcription.solve(**common, solver_options=dict(curvature="exact"))
    runs = {}
    for cut in (1e-300, 1.0):
        capsys.readouterr()
        runs[cut] = transcription.solve(
            **common,
            solver_options=dict(
                curvature="exact", barrier_model_steps=4, barrier_model_mu=1.0, barrier_model_cut=cut, verbose=True
            ),
        )
        runs[cut, "log"] = capsys.readouterr().out
    assert "barrier model, " not in runs[1e-300, "log"] and "barrier model, " in runs[1.0, "log"]
    assert runs[1e-300].iterations == plain.iterations and runs[1e-300].cost == plain.cost
    assert runs[1.0].iterations != plain.iterations


def test_a_tighter_barrier_solve_lowers_the_barrier_later_and_reaches_the_same_optimum(capsys):
    # barrier_solved_factor only moves the point at which each barrier problem counts as solved: below 1 the
    # barrier's first fall comes later (the iterates descend further at its first weight), and the last barrier
    # problem is the same, so both runs converge to the same optimum (1e-8 relative, as the solvers above).
    transcription = Transcription(oscillator_problem(R_v=0.2, u_rate_max=1.0, scheme=HERMITE_SIMPSON, num_knots=21))
    runs, first_fall = {}, {}
    for factor in (1.0, 0.01):
        capsys.readouterr()
        runs[factor] = transcription.solve(
            solver="gauss_newton",
            tolerance=1e-10,
            max_iterations=500,
            solver_options=dict(curvature="exact", barrier_solved_factor=factor, verbose=True),
        )
        falls = re.findall(r"gauss-newton (\d+): barrier mu ->", capsys.readouterr().out)
        assert falls, "the barrier never fell"
        first_fall[factor] = int(falls[0])
        assert runs[factor].status is SolveStatus.CONVERGED, runs[factor].message
    assert first_fall[0.01] > first_fall[1.0]
    assert runs[0.01].cost == pytest.approx(runs[1.0].cost, rel=1e-8)


def test_descent_keeps_the_rows_and_descends():
    problem = oscillator_problem(R_v=0.2, u_rate_max=1.0, u_initial=0.0)
    result = descend(problem, max_iterations=40)
    assert result.iterations > 0 and result.cost < result.initial_cost
    # The descent accepts a trial whose rows are within 1e-9 (input units): on chords of dt >= 0.02 s, a rate
    # within 1e-9 / dt of the bound.
    assert result.max_constraint_violation <= 1e-9
    assert np.abs(chord_rates(result)).max() <= 1.0 + 1e-9 / np.diff(result.w).min()
    assert result.u[0, 0] == 0.0


def test_the_puppet_starts_satisfy_the_servo_bound_and_start_at_rest():
    # On the study's scheme and a graded mesh whose first points are 1.25 ms apart, a start that did not
    # begin at rest would need ~240 m/s^2 on its first chord.
    mesh = graded_knots(1.0, [(0.3, 0.0025), (1.0, 0.05)])
    setup = build_puppet_problem(
        builtin_dancer(), 1.0, mesh.size, scheme=HERMITE_SIMPSON, mesh=mesh, handle_acceleration=20.0
    )
    transcription = Transcription(setup.problem, rollout="discrete")
    for guess in (random_start(setup, 0), random_start(setup, 3), dtw_start(setup)):
        z = transcription.initial_vector(guess)
        assert np.all(z[transcription.layout.u[0]] == 0.0)
        assert transcription.linear_rows.violation(z) == 0.0
        assert transcription.constraint_violation(z) < 1e-6  # the discrete rollout is on the defects too
    with pytest.raises(InputError, match="handle-acceleration"):
        build_puppet_problem(builtin_dancer(), 1.0, 11, handle_acceleration=-1.0)


@pytest.mark.parametrize("rate", [None, 1.0], ids=["free", "rate-bound"])
def test_the_kkt_residual_vanishes_at_a_converged_answer_and_not_at_the_start(rate):
    # The full-space KKT residual of the NLP (least-squares multipliers, the active input-rate rows' with the
    # right sign, IPOPT's scaling): at a Gauss-Newton answer converged to a predicted decrease of 1e-10 it is
    # below 1e-6 with and without the bound (measured 5.5e-7 and 8.1e-7, from 0.22 at the start; with the
    # bound 39 row sides active).  Counting the rows through the barrier's gradient instead had left 2.8e-6.
    problem = oscillator_problem(R_v=0.2, u_rate_max=rate)
    transcription = Transcription(problem)
    engine = transcription.gauss_newton()
    z0 = engine.rollout(transcription.initial_vector())
    run = engine.solve(z0, GaussNewtonOptions(tolerance=1e-10, max_iterations=500))
    assert run.status is SolveStatus.CONVERGED, run.message
    at_start, at_answer = engine.kkt_residual(z0), engine.kkt_residual(run.z)
    assert at_start["scaled"] > 1e-2
    assert at_answer["scaled"] <= 1e-6 and at_answer["violation"] <= 1e-8
    assert at_answer["wrong_sign"] == 0.0 and (at_answer["active_rows"] > 0) == (rate is not None)
