"""Bad input is refused up front with one line naming the field, function or file (issue 12).

Each test provokes one defect that used to surface late or raw (a numpy broadcast error, an
integrator's "Required step size ...", SNOPT's kInvalidInput, a solve on a singular warp, a
mass printed as Drake's replacement value) and checks the exception type and that the message
names what is wrong.
"""

import numpy as np
import pytest

from workbench.errors import DimensionError, InputError, ModelError, SolverError, WorkbenchError
from workbench.marionette.model import DEFAULT_MARIONETTE_SDF, load_marionette_parameters
from workbench.optim.costate import CostateSolver, initial_point
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.rollout import simulate_on_knots
from workbench.optim.solution import InitialGuess
from workbench.optim.transcription import solve
from workbench.systems.base import FunctionSystem
from workbench.systems.examples import DampedOscillator
from workbench.warps.affine import AffineWarp

REFERENCE = Reference.from_function(lambda tau: np.cos(tau), 2.0, 21)


def oscillator(x):
    return np.array([x[1], -x[0]])


def problem_of(system, **kwargs):
    base = dict(x0=[1.0, 0.0], num_knots=11)
    base.update(kwargs)
    return TrackingProblem(system, REFERENCE, **base)


def one_line(error) -> str:
    text = str(error.value)
    assert "\n" not in text, text
    assert isinstance(error.value, WorkbenchError)
    return text


# --- 1. shapes of a user system's functions ------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (
            dict(f_fn=lambda x, u, t: np.array([x[1], -x[0], 0.0]), C=[[1.0, 0.0]]),
            r"f_fn returned shape \(3,\), expected \(2,\)",
        ),
        (dict(f_fn=lambda x, u, t: oscillator(x), h_fn=lambda x: x), r"h_fn returned shape \(2,\), expected \(1,\)"),
        (
            dict(f_fn=lambda x, u, t: oscillator(x), h_fn=lambda x: x[:1], h_jac=lambda x: np.eye(2)),
            r"h_jac returned shape \(2, 2\), expected \(1, 2\)",
        ),
        (
            dict(
                f_fn=lambda x, u, t: oscillator(x),
                C=[[1.0, 0.0]],
                f_jac=lambda x, u, t: (np.eye(3), np.zeros((2, 1)), np.zeros(2)),
            ),
            r"f_jac's f_x returned shape \(3, 3\), expected \(2, 2\)",
        ),
        (
            dict(
                f_fn=lambda x, u, t: oscillator(x),
                C=[[1.0, 0.0]],
                f_jac=lambda x, u, t: (np.eye(2), np.zeros((2, 3)), np.zeros(2)),
            ),
            r"f_jac's f_u returned shape \(2, 3\), expected \(2, 1\)",
        ),
    ],
)
def test_wrong_shape_of_a_user_function_is_refused_at_construction(kwargs, match):
    system = FunctionSystem(2, 1, 1, **kwargs)
    with pytest.raises(DimensionError, match=match) as error:
        problem_of(system)
    one_line(error)


def test_a_singleton_axis_is_still_accepted():
    # (n, 1) for f_u with one input and a scalar for a single output were always reshaped silently.
    system = FunctionSystem(
        2,
        1,
        1,
        f_fn=lambda x, u, t: oscillator(x) + [0.0, u[0]],
        h_fn=lambda x: x[0],
        f_jac=lambda x, u, t: (np.array([[0.0, 1.0], [-1.0, 0.0]]), np.array([0.0, 1.0]), np.zeros(2)),
    )
    problem_of(system)


def test_a_user_function_that_raises_is_named():
    system = FunctionSystem(2, 1, 1, f_fn=lambda x, u, t: np.array([x[1]]) + np.ones(3)[:, None], C=[[1.0, 0.0]])
    with pytest.raises(DimensionError, match="f_fn returned shape") as error:
        problem_of(system)
    one_line(error)
    broken = FunctionSystem(2, 1, 1, f_fn=lambda x, u, t: x @ np.ones((3, 3)), C=[[1.0, 0.0]])
    with pytest.raises(
        InputError, match=r"evaluating f and its Jacobians at the initial state x0 = \[1, 0\].*ValueError"
    ):
        problem_of(broken)


# --- 2. non-finite dynamics --------------------------------------------------------------------
def test_nan_at_the_initial_state_is_refused_at_construction():
    system = FunctionSystem(2, 1, 1, f_fn=lambda x, u, t: np.array([x[1], np.nan]), C=[[1.0, 0.0]])
    with pytest.raises(InputError, match=r"f returned NaN at the initial state x0 = \[1, 0\]") as error:
        problem_of(system)
    one_line(error)
    nan_output = FunctionSystem(2, 1, 1, f_fn=lambda x, u, t: oscillator(x), h_fn=lambda x: np.sqrt(-x[:1]))
    with np.errstate(invalid="ignore"), pytest.raises(InputError, match="h returned NaN"):
        problem_of(nan_output)


def later_nan_system():
    """Finite at x0 and t = 0 (so the problem is accepted), NaN from t = 1 s on."""
    return FunctionSystem(
        2,
        1,
        1,
        f_fn=lambda x, u, t: oscillator(x) if t < 1.0 else np.array([np.nan, 0.0]),
        C=[[1.0, 0.0]],
        time_varying=True,
    )


def test_nan_during_the_rollout_says_nan_and_where():
    problem = problem_of(later_nan_system())
    with pytest.raises(SolverError, match=r"f returned NaN at t = 1(\.0+\d*)? s .*x = \[") as error:
        simulate_on_knots(problem.system, problem.x0, problem.tau, np.zeros((11, 1)), np.ones(11))
    one_line(error)
    assert "Required step size" not in str(error.value)
    # The same through a solve: the initial guess's rollout fails before the solver starts.
    with pytest.raises(SolverError, match="f returned NaN"):
        solve(problem, solver="snopt")


def test_nan_in_the_costate_forward_pass_says_nan():
    problem = problem_of(later_nan_system())
    with pytest.raises(SolverError, match=r"forward pass of function system: f returned NaN at t = "):
        CostateSolver(problem).simulate(initial_point(problem))


# --- 3. num_knots and the other numeric fields ----------------------------------------------------
@pytest.mark.parametrize("value", ["abc", 5.5, 41.0, True, np.nan, None, [11]])
def test_num_knots_of_the_wrong_type_is_named(value):
    with pytest.raises(InputError, match=r"num_knots must be an integer >= 3") as error:
        problem_of(DampedOscillator(), num_knots=value)
    one_line(error)


@pytest.mark.parametrize("value", [2, 1, 0, -5])
def test_too_few_knots_are_named(value):
    with pytest.raises(InputError, match=rf"num_knots must be >= 3, got {value}"):
        problem_of(DampedOscillator(), num_knots=value)


def test_an_integer_num_knots_of_numpy_type_is_accepted():
    assert problem_of(DampedOscillator(), num_knots=np.int64(7)).num_knots == 7


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("R_v", "x", r"R_v must be a real number, got 'x'"),
        ("R_v", True, r"R_v must be a real number"),
        ("R_v", np.inf, r"R_v must be finite"),
        ("R_v", -1.0, r"R_v must be >= 0"),
        ("v_min", "x", r"v_min must be a real number"),
        ("v_min", np.nan, r"v_min must be finite"),
        ("v_min", 0.0, r"v_min must be > 0"),
        ("v_max", np.nan, r"v_max must be a number, not NaN"),
        ("v_max", 0.01, r"v_max = 0.01 must exceed v_min"),
        ("F_max", np.nan, r"F_max must be a number, not NaN"),
        ("F_max", "big", r"F_max must be a real number"),
        ("F_max", 0.0, r"F_max must be > 0"),
        ("u_min", "low", r"u_min must be numbers"),
        ("u_min", [0.0, 1.0], r"u_min has shape \(2,\), expected a scalar or \(1,\)"),
        ("u_max", np.nan, r"u_max has NaN entries"),
        ("x_min", [-1.0, -1.0, -1.0], r"x_min has shape \(3,\), expected a scalar or \(2,\)"),
        ("c_min", -1.0, r"c_min/c_max bound output-warp parameters, but the problem has no output_warp"),
    ],
)
def test_numeric_fields_are_checked_by_name(field, value, match):
    with pytest.raises(InputError, match=match) as error:
        problem_of(DampedOscillator(), **{field: value})
    one_line(error)


# --- 4. every lower bound at most its upper bound --------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(u_min=1.0, u_max=-1.0), r"u_min > u_max at index 0 \(1 > -1\)"),
        (dict(u_min=np.inf), r"u_min is \+inf"),
        (dict(u_max=-np.inf), r"u_max is -inf"),
        (dict(x_min=[2.0, -5.0], x_max=[1.0, 5.0]), r"x_min > x_max at index 0 \(2 > 1\)"),
        (dict(x_min=[-5.0, 1.0], x_max=[5.0, -1.0]), r"x_min > x_max at index 1"),
        (dict(output_warp=AffineWarp(1), c_min=[-1.0, 0.5], c_max=[1.0, 0.0]), r"c_min > c_max at index 1"),
    ],
)
def test_crossed_bounds_are_refused_at_construction(kwargs, match):
    with pytest.raises(InputError, match=match) as error:
        problem_of(DampedOscillator(), **kwargs)
    one_line(error)


def test_equal_bounds_pin_a_value_and_are_accepted():
    problem = problem_of(DampedOscillator(), u_min=0.5, u_max=0.5)
    assert problem.u_min[0] == problem.u_max[0] == 0.5


# --- 5. a singular initial affine map raises (README) -------------------------------------------
@pytest.mark.parametrize("solver, alpha", [("snopt", 0.0), ("gauss_newton", 1.0), ("gauss_newton", 0.0)])
def test_a_singular_initial_M_raises_before_the_solve(solver, alpha):
    problem = problem_of(DampedOscillator(), output_warp=AffineWarp(1, alpha=alpha))
    with pytest.raises(
        InputError,
        match=r"InitialGuess\.c: the initial output warp is not invertible: "
        r"the affine map M is singular \(det M = 0\)",
    ) as error:
        solve(problem, InitialGuess(c=[0.0, 0.3]), solver=solver)
    one_line(error)


def test_a_singular_2d_initial_M_and_a_bad_c_are_named():
    warp = AffineWarp(2)
    system = FunctionSystem(2, 1, 2, f_fn=lambda x, u, t: oscillator(x), C=np.eye(2))
    reference = Reference.from_function(lambda tau: np.stack([np.cos(tau), np.sin(tau)], axis=-1), 2.0, 21)
    problem = TrackingProblem(system, reference, x0=[1.0, 0.0], num_knots=11, output_warp=warp)
    with pytest.raises(InputError, match=r"InitialGuess\.c: .*M is singular"):
        solve(problem, InitialGuess(c=[1.0, 2.0, 2.0, 4.0, 0.0, 0.0]), solver="gauss_newton")
    with pytest.raises(DimensionError, match=r"InitialGuess\.c: c \(output-warp parameters\) has shape \(3,\)"):
        solve(problem, InitialGuess(c=[1.0, 0.0, 0.0]), solver="gauss_newton")
    with pytest.raises(InputError, match=r"InitialGuess\.c: c \(output-warp parameters\) has non-finite"):
        solve(problem, InitialGuess(c=[np.nan, 0.0, 0.0, 1.0, 0.0, 0.0]), solver="gauss_newton")
    # A reflection is invertible: accepted (the rollout and solve proceed).
    assert warp.check_initial_parameters([-1.0, 0.0, 0.0, 1.0, 0.0, 0.0]).shape == (6,)


def test_the_costate_initial_point_checks_c_too():
    problem = problem_of(DampedOscillator(), output_warp=AffineWarp(1))
    with pytest.raises(InputError, match=r"InitialGuess\.c: .*M is singular"):
        initial_point(problem, InitialGuess(c=[0.0, 0.0]))


# --- 6. an SDF mass is reported as written ----------------------------------------------------------
@pytest.mark.parametrize("written, link", [("0.1", "head_rod"), ("0", "pelvis_slider"), ("0.3", "pelvis")])
def test_a_negative_sdf_mass_is_reported_with_its_value_file_and_link(tmp_path, written, link):
    text = DEFAULT_MARIONETTE_SDF.read_text()
    needle = f"<mass>{written}</mass>"
    assert needle in text
    path = tmp_path / "negative.sdf"
    path.write_text(text.replace(needle, "<mass>-1</mass>", 1))
    with pytest.raises(ModelError, match=rf"negative\.sdf: link '{link}' has mass -1 kg") as error:
        load_marionette_parameters(path)
    one_line(error)
    assert "has 1 kg" not in str(error.value)


def test_a_non_numeric_sdf_mass_is_named(tmp_path):
    text = DEFAULT_MARIONETTE_SDF.read_text()
    path = tmp_path / "heavy.sdf"
    path.write_text(text.replace("<mass>0.1</mass>", "<mass>heavy</mass>", 1))
    with pytest.raises(ModelError, match=r"heavy\.sdf: link 'head_rod' has <mass> 'heavy', not a number"):
        load_marionette_parameters(path)


@pytest.mark.parametrize(
    "field, value",
    [("system", "oscillator"), ("reference", np.zeros((3, 1))), ("time_warp", "linear"), ("output_warp", np.eye(2))],
)
def test_fields_of_the_wrong_kind_are_named(field, value):
    kwargs = dict(system=DampedOscillator(), reference=REFERENCE, x0=[1.0, 0.0], num_knots=11)
    kwargs[field] = value
    with pytest.raises(InputError, match=rf"{field} must be") as error:
        TrackingProblem(**kwargs)
    one_line(error)
