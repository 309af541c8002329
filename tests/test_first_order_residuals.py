"""The two FONC residuals of a transcription's answer: costates integrated backward, and costates fitted.

``GaussNewtonSQP.first_order_residual`` solves the discrete costate equation exactly (backward from
``lambda(T) = 0``) and measures the gradient left; ``fitted_first_order_residual`` fits the costates to every
condition at once (least squares, the KKT residual's multipliers) and measures all that is left, both in the L2
metric.  Along a motion that is unstable
open loop the backward solve multiplies the costate rows' residual by the adjoint's growth; the fit does not.
"""

import numpy as np
import pytest

from tests.test_transcription import oscillator_problem
from workbench.optim.gauss_newton import GaussNewtonSQP
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import InitialGuess
from workbench.optim.transcription import Transcription
from workbench.systems.base import ControlSystem


class UnstableLag(ControlSystem):
    """``dx/dt = a x + u``, ``y = x``: open-loop growth ``e^(a t)`` for ``a > 0``."""

    def __init__(self, a: float):
        self.a = float(a)
        self.num_states, self.num_inputs, self.num_outputs = 1, 1, 1
        self.output_matrix = np.array([[1.0]])
        self.name = f"unstable lag a={a:g}"

    def f_jacobians(self, x, u, t):
        x, u = np.asarray(x, float), np.asarray(u, float).reshape(1)
        return self.a * x + u, np.array([[self.a]]), np.array([[1.0]]), np.zeros(1)


def lag_problem(a: float) -> TrackingProblem:
    reference = Reference.from_function(lambda tau: np.cos(1.5 * tau), 4.0, 81)
    return TrackingProblem(UnstableLag(a), reference, x0=[1.0], Q=10.0, R_u=0.1, R_v=1.0, num_knots=41)


def solved(problem, max_iterations=100):
    """``(engine, answer at its own states, the identity guess rolled out, a point midway)``."""
    transcription = Transcription(problem, rollout="discrete")
    solution = transcription.solve(solver="gauss_newton", tolerance=1e-12, max_iterations=max_iterations)
    engine = GaussNewtonSQP(transcription)
    answer = transcription.initial_vector(InitialGuess(x=solution.x, u=solution.u, theta=solution.theta))
    start = engine.rollout(transcription.initial_vector(InitialGuess()))
    midway = engine.rollout(transcription.initial_vector(InitialGuess(u=0.5 * solution.u, theta=solution.theta)))
    return engine, answer, start, midway, solution


@pytest.mark.parametrize(
    "problem",
    [oscillator_problem(R_v=1.0), lag_problem(0.5), lag_problem(3.0)],
    ids=["oscillator", "lag a=0.5", "lag a=3"],
)
def test_the_fitted_costates_leave_no_more_than_the_backward_ones(problem):
    engine, answer, start, midway, _ = solved(problem)
    # The backward costates are one candidate of the least-squares fit (they zero the state rows and leave the
    # reduced gradient in the control rows), and no bound is held at these points: in the fit's Euclidean norm its
    # minimum is at most theirs, up to the solves' roundoff.
    for z in (answer, start, midway):
        fit = engine._fitted_stationarity(z)
        fitted = np.linalg.norm(fit["residual"][fit["free"]])
        assert fitted <= np.linalg.norm(engine.reduced_gradient(z)) * (1 + 1e-9) + 1e-14


def test_at_a_first_order_point_both_vanish_on_a_stable_system():
    engine, answer, start, _, solution = solved(oscillator_problem(R_v=1.0))
    assert solution.status.value == "converged"
    # Converged to a KKT residual of ~1e-8 or below; the residuals relative to the start are far below 1e-6.
    assert engine.fitted_first_order_residual(answer, start) <= 1e-6
    assert engine.first_order_residual(answer, start) <= 1e-6


def test_along_an_unstable_motion_the_backward_residual_is_amplified_and_the_fitted_one_is_not():
    # a = 3 over 4 s: the adjoint grows ~e^12 backward.  At the converged answer (measured: the scaled KKT residual
    # 3.4e-7) the fitted residual stays at that level (2.5e-6 in its metric), the backward one is 1.5e4 times it.
    engine, answer, start, midway, solution = solved(lag_problem(3.0))
    assert solution.status.value == "converged"
    fitted, backward = engine._fitted_norm(answer), engine._projected_norm(answer)
    assert fitted <= 1e-4 * engine._fitted_norm(midway)
    assert backward >= 100 * fitted
    # On a stable lag the two stay within a small factor: the amplification is the motion's, not the method's.
    engine, answer, _, _, _ = solved(lag_problem(-1.0))
    assert engine._projected_norm(answer) <= 10 * engine._fitted_norm(answer) + 1e-12
