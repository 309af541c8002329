"""The Gauss-Newton SQP: the program it solves is the transcription's, and it finds that program's optima.

Cross-checks: constraint values against Drake's own evaluation of the ``MathematicalProgram``;
Jacobian and gradient against central differences (fixed seeds); the rollout against the costate
solver's forward pass; optima against closed forms and against SNOPT and IPOPT on the same program,
with active input, state, ``F`` and time-warp bounds (a box on theta, and general rows).
"""

import re

import numpy as np
import pytest

from tests.test_transcription import oscillator_problem, ramp_generator
from workbench.errors import InputError, SolverError
from workbench.mocap.builtin import builtin_dancer
from workbench.optim.costate import CostateSolver, Point
from workbench.optim.gauss_newton import GaussNewtonOptions, GaussNewtonRun, GaussNewtonSQP
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription, solve
from workbench.puppet.problem import build_puppet_problem, random_start
from workbench.warps.time import BSplineWarp, LinearWarp, PolynomialWarp


@pytest.fixture(scope="module")
def puppet():
    """A small puppet program (0.5 s, 11 knots): stiff strings, nonlinear outputs, an affine output warp."""
    setup = build_puppet_problem(builtin_dancer(), 0.5, 11)
    transcription = Transcription(setup.problem, rollout="discrete")
    return setup, transcription, GaussNewtonSQP(transcription)


def perturbed(transcription, setup, seed, scale=1e-3):
    z = transcription.initial_vector(random_start(setup, seed))
    rng = np.random.default_rng(seed)
    return z + scale * rng.standard_normal(z.size) * (1 + np.abs(z))


def test_constraints_are_the_programs_equality_constraints(puppet):
    # At a point off the dynamics, sum c_i^2 over the program's equality constraints (all but the bounding
    # boxes, which hold x_0 and t_0 and are not perturbed here) as Drake evaluates them equals |c|^2 here.
    setup, transcription, gn = puppet
    z = perturbed(transcription, setup, seed=1)
    L = transcription.layout
    z0 = transcription.initial_vector(random_start(setup, 1))
    z[L.x[0]], z[L.t[0]] = z0[L.x[0]], 0.0
    prog = transcription.prog
    total = 0.0
    count = 0
    values = []
    for binding in prog.GetAllConstraints():
        evaluator = binding.evaluator()
        lower, upper = evaluator.lower_bound(), evaluator.upper_bound()
        if "BoundingBox" in type(evaluator).__name__ or not np.array_equal(lower, upper):
            continue
        value = prog.EvalBinding(binding, z) - lower
        total += float(value @ value)
        count += value.size
        values.extend(value)
    c = gn.constraints(z)
    assert count == c.size == gn.num_constraints
    # Same numbers summed in another order: relative 1e-12; and the same multiset of |c_i| (so no row is
    # replaced by another of equal norm), to the same precision.
    assert float(c @ c) == pytest.approx(total, rel=1e-12)
    np.testing.assert_allclose(np.sort(np.abs(c)), np.sort(np.abs(values)), rtol=1e-10, atol=1e-14)
    assert float(c @ c) > 1e-6  # the check is not vacuous: the point is well off the dynamics


def _check_jacobian_blocks(gn, z, seed):
    c, J = gn.constraints_jacobian(z)
    direction = np.random.default_rng(seed).standard_normal(z.size) * (1 + np.abs(z))
    eps = 1e-6
    fd = (gn.constraints(z + eps * direction) - gn.constraints(z - eps * direction)) / (2 * eps)
    # Central differences: O(eps^2 |c^(3)|) truncation plus O(1e-16 |c| / eps) rounding.  Each block
    # (defects, residuals, time recursion) against its own scale, so the large residual rows (forces ~1e3
    # on the puppet) cannot hide an error in the small defect rows: 1e-6 of the block's largest derivative.
    blocks = np.split(np.arange(c.size), [gn.num_defects, gn.num_defects + gn.num_residuals])
    for name, rows in zip(("defects", "residuals", "time"), blocks):
        scale = np.max(np.abs(fd[rows]))
        assert scale > 0, name
        np.testing.assert_allclose((J @ direction)[rows], fd[rows], atol=1e-6 * scale, rtol=0, err_msg=name)


@pytest.mark.parametrize("seed", [2, 3])
def test_jacobian_matches_central_differences_on_the_puppet(puppet, seed):
    setup, transcription, gn = puppet
    _check_jacobian_blocks(gn, perturbed(transcription, setup, seed), seed)


def test_jacobian_matches_central_differences_with_inputs_time_and_a_parametric_warp():
    # The oscillator's residual R = F - f(x, u) uses u; the ramp generator's uses t; the polynomial warp
    # gives dense rows of B: the columns the puppet never exercises.
    problems = (
        oscillator_problem(R_v=0.2, time_warp=PolynomialWarp(2)),
        TrackingProblem(
            ramp_generator(),
            Reference.from_function(lambda tau: 1.5 * tau, 2.0, 21),
            x0=[0.0],
            R_v=0.3,
            time_warp=PolynomialWarp(2),
            num_knots=21,
        ),
    )
    for problem in problems:
        transcription = Transcription(problem)
        gn = GaussNewtonSQP(transcription)
        assert gn.uses_u or gn.uses_t
        z = transcription.initial_vector()
        z = z + 0.05 * np.random.default_rng(11).standard_normal(z.size)
        _check_jacobian_blocks(gn, z, 12)


def test_gradient_matches_central_differences_with_a_linear_output_and_effort():
    transcription = Transcription(oscillator_problem(R_v=0.2))
    gn = GaussNewtonSQP(transcription)
    z = transcription.initial_vector() + 0.1 * np.random.default_rng(13).standard_normal(transcription.prog.num_vars())
    _, gradient, _ = gn.cost_derivatives(z)
    direction = np.random.default_rng(14).standard_normal(z.size)
    eps = 1e-6
    fd = (transcription.cost(z + eps * direction) - transcription.cost(z - eps * direction)) / (2 * eps)
    assert gradient @ direction == pytest.approx(fd, rel=1e-7)


@pytest.mark.parametrize("seed", [4, 5])
def test_gradient_matches_central_differences_of_the_programs_cost(puppet, seed):
    setup, transcription, gn = puppet
    z = perturbed(transcription, setup, seed)
    value, gradient, _ = gn.cost_derivatives(z)
    assert value == pytest.approx(transcription.cost(z), rel=1e-13)
    direction = np.random.default_rng(seed).standard_normal(z.size)
    eps = 1e-6
    fd = (transcription.cost(z + eps * direction) - transcription.cost(z - eps * direction)) / (2 * eps)
    assert gradient @ direction == pytest.approx(fd, rel=1e-7)


def test_gauss_newton_hessian_is_exact_for_a_quadratic_cost():
    # Linear output, no input, a nonparametric warp with R_v: the cost is quadratic in z, so the
    # Gauss-Newton Hessian is its Hessian: H d equals the central difference of the gradient exactly.
    reference = Reference.from_function(lambda tau: 1.5 * tau, 2.0, 21)
    problem = TrackingProblem(ramp_generator(), reference, x0=[0.0], R_v=0.3, num_knots=21)
    transcription = Transcription(problem)
    gn = GaussNewtonSQP(transcription)
    z = transcription.initial_vector() + 0.1 * np.random.default_rng(6).standard_normal(transcription.prog.num_vars())
    _, gradient, H = gn.cost_derivatives(z)
    direction = np.random.default_rng(7).standard_normal(z.size)
    fd = (gn.cost_derivatives(z + direction)[1] - gn.cost_derivatives(z - direction)[1]) / 2
    np.testing.assert_allclose(H @ direction, fd, atol=1e-12)


@pytest.mark.parametrize("seed", [8, 9])
def test_gauss_newton_hessian_is_exact_along_the_output_warp(puppet, seed, monkeypatch):
    # The warped target is affine in c, so the tracking cost is quadratic in c and its x-gradient linear in c:
    # along a direction in c alone the Gauss-Newton Hessian's columns (H_xc, H_cc) are the cost gradient's exact
    # derivative, on every row.  The regulariser (37) is left out on both sides (its Hessian is clipped PSD);
    # the bar is the central difference's roundoff (gradients ~1e3, eps 1e-4).
    setup, transcription, gn = puppet
    L = gn.layout
    assert L.c is not None and L.c.size > 1
    monkeypatch.setattr(gn, "_regularizer", lambda c: (0.0, np.zeros(c.size), np.zeros((c.size, c.size))))
    z = perturbed(transcription, setup, seed, scale=1e-2)
    _, _, H = gn.cost_derivatives(z)
    direction = np.zeros(z.size)
    direction[L.c] = np.random.default_rng(seed).standard_normal(L.c.size)
    eps = 1e-4
    fd = (gn.cost_derivatives(z + eps * direction)[1] - gn.cost_derivatives(z - eps * direction)[1]) / (2 * eps)
    scale = np.max(np.abs(fd))
    assert scale > 0 and np.max(np.abs(fd[L.c])) > 1e-3 * scale  # both blocks carry the direction
    np.testing.assert_allclose(H @ direction, fd, rtol=0, atol=1e-8 * scale)


def test_rollout_is_feasible_and_is_the_costate_forward_pass(puppet):
    setup, transcription, gn = puppet
    z = perturbed(transcription, setup, seed=8, scale=1e-4)
    rolled = gn.rollout(z)
    assert rolled is not None
    # Newton stops at 1e-12 (1 + |x|); the residual rows carry forces of the stiff strings, so 1e-9.
    assert np.max(np.abs(gn.constraints(rolled))) < 1e-9
    L = transcription.layout
    point = Point(rolled[L.u], rolled[L.theta], rolled[L.c])
    x = CostateSolver(setup.problem).simulate(point).x
    # Two Newton solves of the same trapezoid steps, explicit (f = M^-1 ...) and implicit (R = 0).
    np.testing.assert_allclose(rolled[L.x], x, atol=1e-8)


def test_linear_warp_matches_its_closed_form():
    # As tests/test_transcription.py: xi* = (2 S + R_v T) / (S + R_v T) for r = 2 tau, y o w = xi tau.
    T, R_v = 2.0, 0.5
    reference = Reference.from_function(lambda tau: 2 * tau, T, 5)
    problem = TrackingProblem(ramp_generator(), reference, x0=[0.0], R_v=R_v, time_warp=LinearWarp(), num_knots=21)
    S = np.sum(problem.quadrature_weights * problem.tau**2)
    tolerance = 1e-12
    solution = solve(problem, solver="gauss_newton", tolerance=tolerance)
    assert solution.success, solution.message
    xi_closed = (2 * S + R_v * T) / (S + R_v * T)
    # A quadratic in xi with Hessian H = 2 (S + R_v T): at an error e the step's predicted decrease is
    # g^2 / (H + delta) ~ H e^2, and convergence is declared once it is below tolerance (1 + J), so
    # |e| <= sqrt(tolerance (1 + J) / H) (5e-7 here; measured 7e-8).
    H = 2 * (S + R_v * T)
    assert solution.theta[0] == pytest.approx(xi_closed, abs=np.sqrt(tolerance * (1 + solution.cost) / H))


@pytest.mark.parametrize("v_max", [None, 1.1])
def test_agrees_with_snopt_on_the_oscillator(v_max):
    # The same program, two solvers: the optimal costs agree; with v_max = 1.1 the bound is active
    # (the unconstrained optimum has v up to ~1.3) and both hold it.
    problem = oscillator_problem(R_v=0.2, v_max=v_max)
    transcription = Transcription(problem)
    snopt = transcription.solve(solver="snopt", tolerance=1e-9)
    ours = transcription.solve(solver="gauss_newton", tolerance=1e-10, max_iterations=500)
    assert snopt.success, snopt.message
    assert ours.success, ours.message
    # Both certified to ~1e-9 on a smooth problem: the costs agree to 1e-6 relative.
    assert ours.cost == pytest.approx(snopt.cost, rel=1e-6)
    assert ours.max_constraint_violation < 1e-8
    if v_max is not None:
        assert np.max(ours.v) <= v_max + 1e-12
        assert np.max(ours.v) == pytest.approx(v_max)


@pytest.mark.parametrize("bounds", [{"F_max": 1.0}, {"x_min": [-0.6, -np.inf]}, {"u_min": -0.3, "u_max": 0.3}])
def test_agrees_with_snopt_and_ipopt_when_input_state_or_F_bounds_are_active(bounds):
    # These bounds act on variables the rollout recomputes (x, F) or on the inputs themselves; each binds
    # at the optimum (checked below), and the two solvers must agree on the same program.
    # The program is not convex: with x_min SNOPT stops at a neighbouring point 5e-5 higher (1.621103) than
    # IPOPT and Gauss-Newton (1.621019), so the reference is the better of the two library solvers.
    problem = oscillator_problem(R_v=0.2, **bounds)
    transcription = Transcription(problem)
    references = [transcription.solve(solver=name, tolerance=1e-10) for name in ("snopt", "ipopt")]
    # IPOPT may end at its acceptable level (1e-6) rather than 1e-10: usable (stalled), not converged.
    assert references[0].success and references[1].status.usable, [r.message for r in references]
    best = min(r.cost for r in references)
    ours = transcription.solve(solver="gauss_newton", tolerance=1e-10, max_iterations=500)
    assert ours.success, ours.message
    assert ours.cost == pytest.approx(best, rel=1e-6)
    assert ours.max_constraint_violation < 1e-8
    unbounded = Transcription(oscillator_problem(R_v=0.2)).solve(solver="snopt", tolerance=1e-9)
    assert unbounded.cost < best - 1e-4  # the bound does bind


@pytest.mark.parametrize("bounds", [{"F_max": 1.0}, {"x_min": [-0.6, -np.inf]}, {"u_min": -0.3, "u_max": 0.3}])
def test_a_bound_that_cuts_a_step_is_held_there_and_does_not_cut_the_next(bounds, capsys):
    # On the infeasible path, the chord corrections after a step cut by a bound used to move that variable back
    # off it; it was released, and the next step met the same bound again a few 1e-3 further on (on these three
    # programs 17, 6 and 8 such repeats, in 54, 27 and 94 iterations; none, in 37, 26 and 84, with the bound held).
    transcription = Transcription(oscillator_problem(R_v=0.2, **bounds))
    references = [transcription.solve(solver=name, tolerance=1e-10) for name in ("snopt", "ipopt")]
    ours = transcription.solve(
        solver="gauss_newton",
        tolerance=1e-10,
        max_iterations=500,
        solver_options={"rollout": False, "verbose": True},
    )
    assert ours.success, ours.message
    assert ours.cost == pytest.approx(min(r.cost for r in references), rel=1e-6)  # the same optimum
    steps = [line for line in capsys.readouterr().out.splitlines() if re.search(r": a = [^ ]+ .*, cost ", line)]
    cut_by = [found.group(1) if (found := re.search(r"bound of ([^)]+)\)", line)) else None for line in steps]
    assert any(cut_by)  # bounds do cut steps here
    assert [a for a, b in zip(cut_by, cut_by[1:]) if a is not None and a == b] == []


@pytest.mark.parametrize(
    "warp, bounds",
    [
        # A box on theta (B a column of ones): v_min is a simple bound on xi, held as d_xi = 0.
        (LinearWarp(), {"v_min": 0.9}),
        # General rows [1, 2 tau_k, 3 tau_k^2] xi: v_min binds inside the interval (the unbounded optimum's
        # v dips to 0.771 at tau = 1.3), v_max at the end (1.124 unbounded).
        (PolynomialWarp(3), {"v_min": 0.8, "v_max": 1.05}),
        # A b-spline whose nodes 4/3, 8/3 fall between the knots (step 0.1): its rows mix two parameters
        # (not a box); v_min binds at tau = 2.6 (0.05 xi_2 + 0.95 xi_3; 0.790 unbounded), v_max at the end.
        (BSplineWarp(4), {"v_min": 0.8, "v_max": 1.15}),
    ],
    ids=["linear-box", "polynomial-rows", "bspline-rows"],
)
def test_agrees_with_snopt_and_ipopt_when_a_time_warp_bound_is_active(warp, bounds):
    # The warp's rate bounds v_min <= B theta <= v_max bind at the optimum (checked below) and Gauss-Newton
    # holds them in its active set (simple bounds on theta for a box, KKT rows otherwise).
    problem = oscillator_problem(R_v=0.2, time_warp=warp, **bounds)
    assert warp.theta_bounds(problem.tau, problem.v_min, problem.v_max).box == isinstance(warp, LinearWarp)
    transcription = Transcription(problem)
    snopt, ipopt = (transcription.solve(solver=name, tolerance=1e-10) for name in ("snopt", "ipopt"))
    # IPOPT may stop at its acceptable level (acceptable_tol 1e-6) short of tol = 1e-10: usable, not converged.
    assert snopt.success and ipopt.status.usable, (snopt.message, ipopt.message)
    ours = transcription.solve(solver="gauss_newton", tolerance=1e-10, max_iterations=500)
    assert ours.status is SolveStatus.CONVERGED, ours.message
    assert ours.max_constraint_violation < 1e-8
    # SNOPT and Gauss-Newton both end on the constraints (violations ~1e-13) at a first-order point to
    # 1e-10: their costs agree to 1e-8 relative (measured 1e-10 at most).  IPOPT's interior-point iterate
    # misses the constraints by ~1e-8 and may stop at its acceptable level 1e-6: 1e-6 relative there
    # (measured 5e-9).
    assert ours.cost == pytest.approx(snopt.cost, rel=1e-8)
    assert ours.cost == pytest.approx(ipopt.cost, rel=1e-6)
    np.testing.assert_allclose(ours.theta, snopt.theta, atol=1e-4)
    # The bounds hold and bind.
    assert np.min(ours.v) >= problem.v_min - 1e-12
    assert np.min(ours.v) == pytest.approx(problem.v_min, abs=1e-9)
    if problem.v_max is not None:
        assert np.max(ours.v) <= problem.v_max + 1e-12
        assert np.max(ours.v) == pytest.approx(problem.v_max, abs=1e-9)
    unbounded = Transcription(oscillator_problem(R_v=0.2, time_warp=warp)).solve(solver="snopt", tolerance=1e-9)
    assert unbounded.cost < ours.cost - 1e-4


def test_warp_rows_enter_the_kkt_system_and_are_released():
    # A b-spline's rows off the nodes are not simple bounds: they are KKT rows (N of them), theta has no
    # simple bound.  From the identity warp the active set changes on the way (rows held when a step
    # meets them; one is released again by its multiplier's sign, measured at iteration 5) and must end
    # with exactly the rows the optimum holds: v_min at tau = 2.6 and v_max at the end.
    problem = oscillator_problem(R_v=0.2, time_warp=BSplineWarp(4), v_min=0.8, v_max=1.15)
    transcription = Transcription(problem)
    gn = GaussNewtonSQP.from_transcription(transcription)
    assert gn.num_rows == problem.num_knots and not np.isfinite(gn.lb[transcription.layout.theta]).any()
    run = gn.solve(transcription.initial_vector(), GaussNewtonOptions(tolerance=1e-10, max_iterations=500))
    assert run.status is SolveStatus.CONVERGED, run.message
    v = transcription.B @ run.z[transcription.layout.theta]
    on_bound = int(np.sum(np.isclose(v, 0.8, atol=1e-9)) + np.sum(np.isclose(v, 1.15, atol=1e-9)))
    assert run.num_active_bounds == on_bound == 2


def test_status_is_the_shared_enum():
    assert GaussNewtonRun(z=np.zeros(1), status="failed", message="", iterations=0).status is SolveStatus.FAILED
    assert not hasattr(SolveStatus, "BOUND_NOT_SUPPORTED")


def test_time_limit_is_reported(puppet):
    setup, transcription, _ = puppet
    solution = transcription.solve(random_start(setup, 0), solver="gauss_newton", max_iterations=10000, time_limit=0.05)
    assert solution.status is SolveStatus.TIME_LIMIT and solution.status.usable and not solution.success
    assert "time limit" in solution.message


def test_no_iteration_is_started_that_the_last_ones_time_says_would_end_past_the_limit(monkeypatch):
    # A puppet iteration takes 2-5 s, and a start that began one just before its 112 s limit ended at 120 s, the
    # issue's bar.  A clock that advances 1 s per cost evaluation (one at the start, one per accepted step): the
    # steps end at 2, 3 and 4 s; at 4 s, 0.5 s before the limit, the next one would end at 5 s and is not started
    # (without the check it was, and the solve ended at 5 s of its 4.5).
    from workbench.optim import gauss_newton as module

    clock = {"now": 0.0}
    original = GaussNewtonSQP._cost_derivatives

    def ticking(self, z):
        clock["now"] += 1.0
        return original(self, z)

    monkeypatch.setattr(GaussNewtonSQP, "_cost_derivatives", ticking)
    monkeypatch.setattr(module.time, "perf_counter", lambda: clock["now"])
    transcription = Transcription(oscillator_problem(R_v=0.2))
    engine = GaussNewtonSQP.from_transcription(transcription)
    options = GaussNewtonOptions(time_limit=4.5, max_iterations=1000, tolerance=1e-300, feasibility_tolerance=1e-300)
    run = engine.solve(transcription.initial_vector(), options)
    assert run.status is SolveStatus.TIME_LIMIT, run.message
    assert run.seconds_history == [0.0, 2.0, 3.0, 4.0] and run.seconds == 4.0


def test_every_accepted_step_lowers_the_cost_of_a_feasible_iterate(puppet):
    setup, transcription, _ = puppet
    solution = transcription.solve(random_start(setup, 0), solver="gauss_newton", max_iterations=15)
    costs = np.array(solution.cost_history)
    feasible = np.array(solution.violation_history) < 1e-9
    assert len(costs) == solution.iterations + 1
    # Where consecutive iterates are both on the dynamics, the merit is the cost: it must go down.
    both = feasible[1:] & feasible[:-1]
    assert both.sum() >= 10  # not vacuous: most iterates are rollouts, on the dynamics
    assert np.all(np.diff(costs)[both] < 0)
    assert solution.cost < 0.5 * solution.initial_cost
    assert solution.max_constraint_violation < 1e-6


def test_a_last_iterate_slightly_off_the_constraints_is_moved_onto_them_not_discarded(puppet):
    # A time-limited infeasible-path solve can end on an iterate 1e-7 off the dynamics: returning the best
    # feasible iterate instead threw away the last steps (the puppet's start 3: 2.674 returned, 2.322 reached).
    setup, transcription, gn = puppet

    def violation_of(z):
        return float(np.max(np.abs(gn.constraints(z))))

    z = gn.solve(transcription.initial_vector(random_start(setup, 0)), GaussNewtonOptions(max_iterations=15)).z
    assert violation_of(z) <= 1e-8
    off = z.copy()
    L = transcription.layout
    rng = np.random.default_rng(3)
    off[L.x[1:]] += 1e-6 * rng.standard_normal(L.x[1:].shape)  # x_0 is held: its bound stays exact
    violation = violation_of(off)
    assert violation > 1e-8  # not vacuous: the point misses the 1e-8 tolerance
    cost = gn.cost(off)
    worse = (cost + 1.0, z)
    moved, note, _ = gn._answer_on_constraints(off, (cost, violation, 0.0), worse, 1e-8)
    assert violation_of(moved) <= 1e-8 and "moved onto them" in note
    # The move is of the perturbation's size (1e-6), so the cost moves by about g . dz, far below 1e-3.
    assert abs(gn.cost(moved) - cost) < 1e-3
    # A cheaper feasible iterate on record is still preferred.
    better = (gn.cost(moved) - 1.0, z)
    kept, note, _ = gn._answer_on_constraints(off, (cost, violation, 0.0), better, 1e-8)
    assert kept is z and "best feasible" in note


def test_a_variable_is_named_by_its_block_and_indices(puppet):
    # The verbose line says which bound cut a step ("bound of u[12, 3]"): the name must point at that variable.
    _, transcription, gn = puppet
    L = transcription.layout
    assert gn.variable_label(int(L.u[4, 3])) == "u[4, 3]"
    assert gn.variable_label(int(L.x[0, 17])) == "x[0, 17]"
    assert gn.variable_label(int(L.t[2])) == "t[2]"
    with pytest.raises(IndexError, match="not in the decision vector"):
        gn.variable_label(gn.num_vars)


def test_bad_options_are_refused():
    transcription = Transcription(oscillator_problem())
    with pytest.raises(SolverError, match="unknown gauss_newton option 'trust'"):
        transcription.solve(solver="gauss_newton", solver_options={"trust": 1.0})
    with pytest.raises(InputError, match="damping must be finite and > 0"):
        transcription.solve(solver="gauss_newton", solver_options={"damping": -1.0})
    with pytest.raises(InputError, match="time_limit must be > 0"):
        GaussNewtonOptions(time_limit=0.0).check()
    with pytest.raises(InputError, match="armijo must lie in"):
        GaussNewtonOptions(armijo=1.5).check()
    with pytest.raises(InputError, match="barrier_model_steps must be >= 0, got -1"):
        GaussNewtonOptions(barrier_model_steps=-1).check()
    with pytest.raises(InputError, match="barrier_model_mu must be finite and > 0, got 0"):
        GaussNewtonOptions(barrier_model_mu=0.0).check()
    for factor in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(InputError, match="barrier_solved_factor must be finite and > 0"):
            GaussNewtonOptions(barrier_solved_factor=factor).check()
    for cut in (0.0, 1.5, float("nan")):
        with pytest.raises(InputError, match="barrier_model_cut must lie in"):
            GaussNewtonOptions(barrier_model_cut=cut).check()


@pytest.mark.parametrize(
    "bounds",
    [{}, {"u_rate_max": 1.0}, {"F_max": 1.0}, {"x_min": [-0.6, -np.inf]}, {"u_min": -0.3, "u_max": 0.3}],
    ids=["free", "rate-rows", "F-bound", "x-bound", "u-bounds"],
)
def test_the_tail_rule_reaches_the_same_optimum_without_trading_violation_for_cost(bounds):
    # Late in a solve, on the constraints, a trial corrected to the iterate's own violation is judged by the
    # objective alone (GaussNewtonOptions.tail_barrier).  Letting it end anywhere within the feasibility tolerance
    # instead made the x-bound oscillator trade violation for cost inside that band and cycle for 500 iterations
    # (measured); corrected to the iterate's own violation it converges, here in 18-84 iterations, at the same
    # optimum as without the rule (19-84 iterations; on the puppet's coarse mesh, 15k rows, its tail took 10
    # iterations instead of 99, docs/gauss_newton.md).
    transcription = Transcription(oscillator_problem(R_v=0.2, **bounds))
    runs = [
        transcription.solve(
            solver="gauss_newton",
            tolerance=1e-10,
            max_iterations=500,
            solver_options={"rollout": False, "tail_barrier": tail},
        )
        for tail in (-1.0, GaussNewtonOptions.tail_barrier)
    ]
    for run in runs:
        assert run.status is SolveStatus.CONVERGED, run.message
        assert run.max_constraint_violation <= 1e-8
    without, with_rule = runs
    assert with_rule.cost == pytest.approx(without.cost, rel=1e-8, abs=1e-9)
