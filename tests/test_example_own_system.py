"""The own-system example (examples/own_system.py): a hand-written cart-pole, its Jacobians, its physics, the recovery.

The cart-pole is checked three independent ways before it is used: its hand-written Jacobians
against central differences (a fixed seed), its equations against Lagrangian mechanics (momentum and
energy balances hold identically), and its ``f`` against Drake's ``MultibodyPlant`` of the same SDF.
Then the ``--quick`` run must recover the known warp ``w*`` to within the error that trapezoidal
collocation alone causes, and that error must be O(h^2).
"""

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

# ``examples`` is a folder of the project, not an installed package (pyproject lists workbench and
# studies only): ``python -m pytest`` from the root finds it, a bare ``pytest`` may not.
PROJECT_ROOT = Path(__file__).resolve().parents[1]
if str(PROJECT_ROOT) not in sys.path:
    sys.path.insert(0, str(PROJECT_ROOT))

from test_referee_in_studies import check_refereed  # noqa: E402

from examples import own_system  # noqa: E402
from examples.own_system import (  # noqa: E402
    CartPole,
    ImplicitCartPole,
    OwnSystemConfig,
    cart_pole_dynamics,
    cart_pole_system,
    drake_cart_pole_system,
)
from workbench import InputError  # noqa: E402

PARAMS = CartPole()


def central_differences(function, point, step=1e-6):
    point = np.asarray(point, float)
    columns = []
    for i in range(point.size):
        e = np.zeros_like(point)
        e[i] = step
        columns.append((np.asarray(function(point + e)) - np.asarray(function(point - e))) / (2 * step))
    return np.array(columns).T


def random_points(count=6, seed=2024):
    """States over the whole swing (phi in [-pi, pi], so sin, cos and D = m_c + m_p sin^2 take every sign/size)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        x = np.array([rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi), rng.uniform(-3, 3), rng.uniform(-6, 6)])
        yield x, np.array([rng.uniform(-40, 40)])


# ------------------------------------------------------------------------------------ the system
def test_hand_written_jacobians_match_central_differences():
    system = cart_pole_system()
    for x, u in random_points():
        f, f_x, f_u, f_t = system.f_jacobians(x, u, 0.3)
        # Step 1e-6 on entries of size <= ~21 (phi'' at |u| = 40 N): truncation h^2/6 |f'''| ~ 1e-11,
        # rounding <= eps |f| / h ~ 5e-9 (measured worst 2.5e-9); atol 1e-7 is far below any wrong term.
        np.testing.assert_allclose(f_x, central_differences(lambda z: system.f(z, u, 0.3), x), rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(f_u, central_differences(lambda z: system.f(x, z, 0.3), u), rtol=1e-7, atol=1e-7)
        np.testing.assert_array_equal(f_t, np.zeros(4))  # time-invariant
        y, h_x = system.h_jacobian(x)
        np.testing.assert_allclose(h_x, central_differences(system.h, x), rtol=1e-7, atol=1e-8)
        assert f.shape == (4,) and f_x.shape == (4, 4) and f_u.shape == (4, 1) and y.shape == (2,)


def test_implicit_residual_jacobians_match_central_differences_and_give_the_same_f():
    implicit, explicit = ImplicitCartPole(), cart_pole_system()
    form = implicit.implicit_form()
    rng = np.random.default_rng(7)
    for x, u in random_points(seed=11):
        x_sub, F = x[form.state_indices], rng.normal(size=2) * 5
        R, R_x, R_u, R_t, R_F = form.residual(x_sub, u, 0.0, F)
        # |R| <= ~70 N: rounding <= eps |R| / h ~ 1.5e-8 (measured worst 4.3e-9).
        np.testing.assert_allclose(
            R_x, central_differences(lambda z: form.residual(z, u, 0.0, F)[0], x_sub), rtol=1e-7, atol=1e-6
        )
        np.testing.assert_allclose(
            R_u, central_differences(lambda z: form.residual(x_sub, z, 0.0, F)[0], u), rtol=1e-7, atol=1e-6
        )
        np.testing.assert_allclose(
            R_F, central_differences(lambda z: form.residual(x_sub, u, 0.0, z)[0], F), rtol=1e-7, atol=1e-6
        )
        # The implicit function theorem (ControlSystem.f_jacobians) must give back the explicit f exactly
        # (to the rounding of a 2 x 2 solve).
        for a, b in zip(implicit.f_jacobians(x, u, 0.0)[:3], explicit.f_jacobians(x, u, 0.0)[:3]):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-11)


def test_dynamics_obey_the_momentum_and_energy_balances():
    """Lagrangian mechanics, independent of how f was solved for the accelerations.

    Horizontal momentum ``p = (m_c + m_p) s' + m_p l phi' cos phi`` changes only by the force:
    ``dp/dt = u``; the energy ``E = T + V`` by the force's power: ``dE/dt = u s'``.  Both are
    identities in ``(x, u)``, so they hold to rounding at every state.
    """
    mc, mp, l, g = PARAMS.cart_mass, PARAMS.pole_mass, PARAMS.length, PARAMS.gravity
    for x, u in random_points(count=10, seed=5):
        _, phi, ds, dphi = x
        dds, ddphi = cart_pole_dynamics(PARAMS, x, u)[0][2:]
        dp = (mc + mp) * dds + mp * l * (ddphi * np.cos(phi) - dphi**2 * np.sin(phi))
        dE = (
            (mc + mp) * ds * dds
            + mp * l * (dds * dphi + ds * ddphi) * np.cos(phi)
            - mp * l * ds * dphi**2 * np.sin(phi)
            + mp * l**2 * dphi * ddphi
            + mp * g * l * np.sin(phi) * dphi
        )
        # Terms of size <= ~1e3 (N, W): rounding ~1e-13; a wrong sign or factor anywhere is O(1).
        assert dp == pytest.approx(u[0], abs=1e-10)
        assert dE == pytest.approx(u[0] * ds, abs=1e-9)


def test_dynamics_match_drakes_multibody_plant_of_the_same_sdf():
    drake, hand = drake_cart_pole_system(), cart_pole_system()
    for x, u in random_points(seed=3):
        for a, b in zip(drake.f_jacobians(x, u, 0.0)[:3], hand.f_jacobians(x, u, 0.0)[:3]):
            # Two exact evaluations (Drake's articulated-body algorithm, AutoDiff) of the same equations.
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-11)


def test_drake_adapter_refuses_parameters_other_than_the_sdfs():
    with pytest.raises(InputError, match="SDF's parameters"):
        drake_cart_pole_system(CartPole(length=0.6))


# ---------------------------------------------------------------------------------- the recovery
@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("own") / "own_system"
    assert own_system.main(["--quick", "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_quick_run_recovers_the_warp_to_the_collocation_error(quick_run):
    out, summary = quick_run
    assert (out / "own_system.png").stat().st_size > 1000
    assert json.loads((out / "manifest.json").read_text())["study"] == "own_system"
    assert summary["success"] and summary["status"] == "converged"
    assert summary["settings"]["knots"] == 101
    # What is left of the warp error is trapezoidal collocation's, not the solver's: the estimate
    # (g/l) h^2/12 int v*^3 (warp_error_estimate's docstring) is 1.14e-2 s here; measured 0.83 of it at
    # 101, 201 and 401 knots alike.  Within [0.5, 1.5] x estimate, and below 0.5 % of T = 4 s.
    assert 0.5 * summary["warp_error_estimate"] < summary["max_abs_warp_error"] < 1.5 * summary["warp_error_estimate"]
    assert summary["max_abs_warp_error"] < 0.02
    # w* lies in the cubic family: its coefficients come back to the same O(h^2) (measured <= 0.8 %).
    np.testing.assert_allclose(summary["xi"], summary["xi_exact"], rtol=2e-2)
    # "Tracks near zero": 0.19 mm rms (13 um at the default 401 knots) on outputs that travel 4 m.
    assert summary["tracking_rms_m"] < 1e-3
    assert summary["cost_terms"]["tracking"] < 1e-7 * summary["initial_cost"]
    # The paper's first-order conditions at the transcription's answer (measured 8e-10).
    assert summary["fonc_residual"] < 1e-6
    # The force was never given to the solver, yet it comes back (rms over the knots; 1.2 N of 30 N).
    assert summary["rms_input_error_N"] < 3.0
    # The referee: the answer is a motion the cart-pole makes (windowed drift 0.04 % of the outputs'
    # variation); the servo weighs the force by Bryson's floor, not by the regulariser R_u = 1e-6.
    check_refereed(summary, out)
    assert summary["faithfulness_warning"] is None and summary["resim_windowed"]["rms_drift_relative"] < 1e-2
    assert summary["lqr_input_weight"][0][0] > 1e3 * summary["settings"]["R_u"]


def test_the_warp_error_is_second_order_in_the_knot_spacing(quick_run, tmp_path):
    _, coarse = quick_run
    fine = own_system.run(OwnSystemConfig(knots=201), tmp_path / "fine")
    # Halving h: the collocation error falls 4x (measured 4.02); a solver or modelling error would not.
    assert 3.5 < coarse["max_abs_warp_error"] / fine["max_abs_warp_error"] < 4.5


@pytest.mark.parametrize("dynamics", ["implicit", "drake"])
def test_every_statement_of_the_cart_pole_finds_the_same_warp(quick_run, tmp_path, dynamics):
    _, explicit = quick_run
    other = own_system.run(dataclasses.replace(OwnSystemConfig.quick(), dynamics=dynamics), tmp_path / dynamics)
    assert other["success"]
    # Same program to rounding (drake), or the same optimum reached through another residual (implicit):
    # measured 1e-15 and 1e-12 s apart; 1e-7 s allows for the solvers' own stopping tolerance.
    assert other["max_abs_warp_error"] == pytest.approx(explicit["max_abs_warp_error"], abs=1e-7)
    np.testing.assert_allclose(other["xi"], explicit["xi"], rtol=1e-6)


# ------------------------------------------------------------------------------- the contract
@pytest.mark.parametrize(
    "argv, message",
    [
        (["--knots", "2"], "--knots must be >= 3 (got 2)"),
        (["--knots", "abc"], "--knots"),
        (["--warp", "spline"], "--warp"),
        (["--dynamics", "sympy"], "--dynamics"),
        (["--solver", "lbfgs"], "--solver"),
        (["--tolerance=-1e-9"], "--tolerance must be > 0"),
        (["--duration", "0"], "--duration must be > 0"),
        (["--warp-amplitude", "4"], "--warp-amplitude must be < 4"),
        (["--warp-amplitude", "3", "--v-min", "0.5"], "--warp-amplitude 3 makes w*' run over [0.25, 2.5]"),
        (["--v-max", "1.2"], "outside [--v-min, --v-max]"),
        (["--v-min", "2", "--v-max", "1"], "--v-min (2) must be below --v-max (1)"),
        (["--v-min", "0"], "--v-min must be > 0"),
        (["--Q", "0"], "--Q must be > 0"),
        (["--R-u", "-1"], "--R-u must be >= 0"),
        (["--R_v", "nan"], "--R-v"),
        (["--force-amplitude", "-1"], "--force-amplitude must be >= 0"),
        (["--initial-angle", "4"], "--initial-angle must be <= 3"),
        (["--time-limit", "0"], "--time-limit must be > 0"),
        (["--reference-samples", "1"], "--reference-samples must be >= 2"),
        (["--max-iterations", "0"], "--max-iterations must be >= 1"),
    ],
)
def test_a_bad_option_is_one_line_naming_it_and_exit_status_2(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert own_system.main(["--quick", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("own_system: error:"), err
    assert not out.exists() and not any(p.name.startswith(".never") for p in tmp_path.iterdir())


def test_an_out_folder_holding_a_users_file_is_refused_before_any_solve(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    assert own_system.main(["--quick", "--out", str(mine)]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and err.count("\n") == 1
    assert [p.name for p in mine.iterdir()] == ["notes.txt"] and (mine / "notes.txt").read_text() == "keep"


def test_run_checks_a_config_built_in_python_too(tmp_path):
    with pytest.raises(InputError, match="--knots must be >= 3"):
        own_system.run(OwnSystemConfig(knots=0), tmp_path / "never")
    with pytest.raises(InputError, match="--dynamics must be one of"):
        own_system.run(OwnSystemConfig(dynamics="sympy"), tmp_path / "never")
    assert not (tmp_path / "never").exists()


def test_help_lists_every_setting_with_its_default(capsys):
    assert own_system.main(["--help"]) == 0
    shown = " ".join(capsys.readouterr().out.split())  # argparse wraps the help lines
    for flag, default in (
        ("--knots", "401"),
        ("--warp", "polynomial"),
        ("--dynamics", "explicit"),
        ("--solver", "gauss_newton"),
        ("--tolerance", "1e-10"),
        ("--duration", "4"),
        ("--warp-amplitude", "0.75"),
        ("--force-amplitude", "20"),
        ("--Q", "10000"),
        ("--R-u", "1e-06"),
        ("--R-v", "0.0001"),
        ("--v-min", "0.2"),
        ("--v-max", "5"),
        ("--reference-samples", "2001"),
        ("--max-iterations", "200"),
        ("--initial-angle", "0"),
    ):
        assert flag in shown and f"default: {default}" in shown, flag
    assert "quick: 101" in shown
