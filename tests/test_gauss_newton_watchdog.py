"""The Gauss-Newton SQP's watchdog and its curvature switch (GaussNewtonOptions.watchdog_violation,
exact_curvature_violation): they change the path to an optimum, never the optimum.

The watchdog takes a trial the chord corrections could not bring back onto the constraints, when the objective
fell, and keeps it only if the merit has fallen after the next step (Chamberlain, Powell, Lemarechal and Pedersen
1982); a step that did not pay is undone.  The curvature switch convexifies the constraints' curvature while the
iterate is far off them.
"""

import numpy as np
import pytest

from tests.test_transcription import oscillator_problem
from workbench.errors import InputError
from workbench.mocap.builtin import builtin_dancer
from workbench.optim.gauss_newton import _KKT, GaussNewtonOptions, GaussNewtonSQP
from workbench.optim.schemes import HERMITE_SIMPSON
from workbench.optim.status import SolveStatus
from workbench.optim.transcription import Transcription
from workbench.puppet.problem import build_puppet_problem, random_start


@pytest.fixture(scope="module")
def puppet():
    """A small puppet program (1 s, 21 knots, Hermite-Simpson): stiff strings whose chord corrections fail for
    long steps, the input-rate rows as a log barrier."""
    setup = build_puppet_problem(builtin_dancer(), 1.0, 21, scheme=HERMITE_SIMPSON, handle_acceleration=20.0)
    return setup, Transcription(setup.problem, rollout="discrete")


def _solve(transcription, z0, **options):
    settings = {"rollout": False, "curvature": "exact", "max_iterations": 400, "tolerance": 1e-10} | options
    return GaussNewtonSQP(transcription).solve(z0, GaussNewtonOptions(**settings))


def test_the_watchdog_reaches_the_same_optimum_and_undoes_the_steps_that_did_not_pay(puppet):
    setup, transcription = puppet
    z0 = transcription.initial_vector(random_start(setup, 0))
    without = _solve(transcription, z0)
    watched = _solve(transcription, z0, watchdog_violation=1.0)
    for run in (without, watched):
        assert run.status is SolveStatus.CONVERGED, run.message
        assert float(np.max(np.abs(transcription.gauss_newton().constraints(run.z)))) <= 1e-8
    # Both solved to a predicted decrease of 1e-10 (1 + J): one optimum, to 1e-6 of its cost.
    without_cost, watched_cost = (transcription.cost(run.z) for run in (without, watched))
    assert watched_cost == pytest.approx(without_cost, rel=1e-6)
    # The watchdog acted here, and both of its outcomes occurred: steps kept, and steps undone.
    assert watched.watched_steps > watched.watched_undone > 0
    assert without.watched_steps == 0
    # An undone step leaves no trace in the history: one entry per accepted step, and the start.
    assert len(watched.cost_history) == watched.iterations + 1


# Thresholds between the iterates' violations on and off the constraints: from this start the second iterate is
# 2.5e-3 off (4.9e-2 with plain chord corrections, before their Anderson mixing), the later ones 1e-6-1e-10.
@pytest.mark.parametrize("threshold", [1e-5, 1e-4, 1e-3])
def test_the_constraints_curvature_is_convexified_exactly_while_the_iterate_is_off_them(puppet, threshold, monkeypatch):
    setup, transcription = puppet
    engine = GaussNewtonSQP(transcription)
    asked = []
    original = GaussNewtonSQP._curvature_entries

    def recording(self, z, lam, convexified):
        asked.append((float(np.max(np.abs(self.constraints(z)))), convexified))
        return original(self, z, lam, convexified=convexified)

    monkeypatch.setattr(GaussNewtonSQP, "_curvature_entries", recording)
    # A coarse answer read on a finer mesh starts off the dynamics; so does a start with its states perturbed (the
    # inputs left inside their rate rows).
    z0 = transcription.initial_vector(random_start(setup, 1))
    states = np.asarray(engine.layout.x).ravel()
    z0[states] += 1e-3 * np.random.default_rng(1).standard_normal(states.size) * (1 + np.abs(z0[states]))
    options = GaussNewtonOptions(
        rollout=False, curvature="exact", max_iterations=30, exact_curvature_violation=threshold
    )
    engine.solve(z0, options)
    # The first call fixes the pattern (no multipliers yet, at the start): the rule is for every later one.
    judged = asked[1:]
    assert any(flag for _, flag in judged) and any(not flag for _, flag in judged)
    assert all(flag == (violation > threshold) for violation, flag in judged)


def test_after_a_large_inertia_shift_the_curvature_is_convexified_until_the_iterate_is_back_on_the_constraints(
    puppet, monkeypatch
):
    setup, transcription = puppet
    engine = GaussNewtonSQP(transcription)
    events = []
    curvature, correct_inertia = GaussNewtonSQP._curvature_entries, _KKT.correct_inertia

    def recording_curvature(self, z, lam, convexified):
        events.append(("curvature", float(np.max(np.abs(self.constraints(z)))), convexified))
        return curvature(self, z, lam, convexified=convexified)

    def recording_inertia(self, *arguments):
        shift, tries = correct_inertia(self, *arguments)
        events.append(("shift", shift))
        return shift, tries

    monkeypatch.setattr(GaussNewtonSQP, "_curvature_entries", recording_curvature)
    monkeypatch.setattr(_KKT, "correct_inertia", recording_inertia)
    # This start's exact model needs an inertia shift of 1 at its second QP, then shifts a third as large.
    z0 = transcription.initial_vector(random_start(setup, 1))
    states = np.asarray(engine.layout.x).ravel()
    z0[states] += 1e-3 * np.random.default_rng(1).standard_normal(states.size) * (1 + np.abs(z0[states]))
    threshold, near = 0.5, 1e-3
    options = GaussNewtonOptions(
        rollout=False,
        curvature="exact",
        max_iterations=30,
        exact_curvature_shift=threshold,
        exact_curvature_violation=near,
    )
    engine.solve(z0, options)
    switch = next(i for i, event in enumerate(events) if event[0] == "shift" and event[1] > threshold)
    before = [event for event in events[1:switch] if event[0] == "curvature"]
    after = [event for event in events[switch + 1 :] if event[0] == "curvature"]
    assert before and not any(flag for _, _, flag in before)  # exact until the shift
    assert after[0][2]  # the QP's curvature rebuilt, convexified
    back = next(i for i, (_, violation, _) in enumerate(after[1:], 1) if violation <= near)
    assert all(flag for _, _, flag in after[:back])  # convexified while off the constraints
    assert not after[back][2]  # exact again once within exact_curvature_violation


@pytest.mark.parametrize(
    "field, value",
    [
        ("watchdog_violation", -1.0),
        ("watchdog_violation", np.inf),
        ("exact_curvature_violation", 0.0),
        ("exact_curvature_shift", 0.0),
        ("damping_floor", 0.0),
        ("damping_floor", np.inf),
    ],
)
def test_bad_watchdog_and_damping_options_are_refused_by_name(field, value):
    with pytest.raises(InputError, match=field):
        GaussNewtonOptions(**{field: value}).check()


def test_without_the_options_the_path_is_unchanged():
    # The defaults leave the solver as it was: an oscillator's run is the same, iterate for iterate, with the
    # options at their defaults spelled out.
    transcription = Transcription(oscillator_problem(R_v=0.2, u_rate_max=1.0))
    z0 = transcription.initial_vector()
    plain = GaussNewtonSQP(transcription).solve(z0, GaussNewtonOptions(rollout=False, curvature="exact"))
    spelled = GaussNewtonSQP(transcription).solve(
        z0,
        GaussNewtonOptions(
            rollout=False,
            curvature="exact",
            watchdog_violation=0.0,
            exact_curvature_violation=np.inf,
            damping_floor=1e-10,
        ),
    )
    assert plain.cost_history == spelled.cost_history
    np.testing.assert_array_equal(plain.z, spelled.z)
