"""The main study, `--quick`: it must lower the cost, keep the warps valid and write every output, and
re-simulate every start's answer on the referee (Drake's multibody marionette, issue 15)."""

import dataclasses
import json
import math

import numpy as np
import pytest

from studies import puppet
from workbench.referee.report import faithfulness_warning
from workbench.referee.trajectory import INTERPOLATION

# The quick run's starts stop at 60 major iterations; the best must have lowered the cost by this factor at least
# (measured: 5.8 -> 2.4 on the built-in dancer), so that a regression that stops descending is caught.
COST_REDUCTION = 0.8


def run_quick(tmp_path, *extra):
    out = tmp_path / "puppet"
    assert puppet.main(["--quick", "--out", str(out), *extra]) == 0
    return out, json.loads((out / "summary.json").read_text())


def check_outputs(out, summary):
    for name in ("fig6.png", "fig7.png", "fig8.png", "puppet.html", "summary.json", "solution.npz"):
        assert (out / name).is_file() and (out / name).stat().st_size > 1000, name
    html = (out / "puppet.html").read_text()
    assert '<script src="http' not in html  # self-contained: plays offline
    starts = summary["starts"]
    assert len(starts) == 3  # two random sinusoid starts and the DTW warm start
    best = starts[summary["best_start"]]
    solved = [s for s in starts if s.get("final_cost") is not None]
    assert len(solved) >= 2, [s["message"] for s in starts]  # a failed start is reported, the others go on
    assert best["final_cost"] < COST_REDUCTION * min(s["initial_cost"] for s in solved)
    assert summary["time_warp_strictly_increasing"]
    assert summary["affine_map_nonsingular"]
    assert abs(np.linalg.det(np.array(best["M"]))) > 0.1
    assert summary["tracking_error"]["rms"] >= 0 and "worst_point" in summary["tracking_error"]
    # where the error lies: after the start transient (an RMS of its own) and the start's share of the whole
    error = summary["tracking_error"]
    assert 0 <= error["start_share"] <= 1 and np.isfinite(error["rms_after_start"])
    for key in ("initial_cost", "final_cost", "cost_terms", "iterations", "seconds", "status", "M", "z"):
        assert key in best
    check_answers(out, summary)
    check_refinement(summary, best)
    kkt = summary["kkt_residual"]
    assert kkt == best["kkt_residual"] and all(math.isfinite(kkt[k]) for k in ("stationarity", "scaled", "violation"))
    assert kkt["violation"] < 1e-6  # the answer is on its dynamics; its stationarity is what is unconverged
    return html


def check_refinement(summary, best):
    """The refinement table: the best answer on its mesh, and re-solved on one twice as fine from itself."""
    refinement = summary["refinement"]
    if not summary["settings"]["refine"]:
        assert refinement is None
        return
    coarse, fine = refinement["coarse"], refinement["fine"]
    assert "error" not in fine, fine.get("error")
    assert coarse["num_knots"] == summary["num_knots"] and fine["num_knots"] == 2 * coarse["num_knots"] - 1
    assert coarse["cost"] == best["final_cost"]
    for key in ("warm_start_cost", "warm_start_violation", "rolled_out_cost", "cost"):
        assert math.isfinite(fine[key]), key
    # The re-solve starts at the interpolated answer, off the finer mesh's defects by the coarse scheme's local
    # error, and ends on them.
    assert fine["warm_start_violation"] > fine["max_constraint_violation"]
    assert fine["max_constraint_violation"] < 1e-6
    assert refinement["relative_change"] == pytest.approx(
        abs(fine["cost"] - coarse["cost"]) / coarse["cost"], rel=1e-12
    )


def check_answers(out, summary):
    """``solution.npz``: every solved start's answer on its knots, and what is assumed between them."""
    assert summary["interpolation"] == INTERPOLATION and summary["solution_file"] == "solution.npz"
    solved = [s for s in summary["starts"] if s.get("M") is not None]
    labels = summary["solution_labels"]
    assert labels == [f"start_{s['index']}_{s['kind']}" for s in solved]
    N = summary["num_points"]
    with np.load(out / "solution.npz") as data:
        assert str(data["interpolation"]) == INTERPOLATION
        for label, start in zip(labels, solved):
            shapes = {name: data[f"{label}/{name}"].shape for name in ("tau", "t", "x", "u", "v", "theta", "c")}
            assert shapes["tau"] == shapes["t"] == shapes["v"] == (N,)
            assert shapes["x"] == (N, 30) and shapes["u"] == (N, 8) and shapes["c"] == (6,), shapes
            assert np.all(np.diff(data[f"{label}/t"]) > 0)  # system time, the warp strictly increasing
            assert float(data[f"{label}/cost"]) == start["final_cost"]
            M, z = np.asarray(start["M"]), np.asarray(start["z"])
            assert np.allclose(np.sort(data[f"{label}/c"]), np.sort(np.r_[M.ravel(), z]))


RESIMULATIONS = ("resim_open_loop", "resim_windowed", "resim_closed_loop")
PLANT_CHECKS = ("resim_closed_loop_perturbed", "resim_closed_loop_k1_plus_5pct", "resim_closed_loop_k1_minus_5pct")
NUMBERS = ("cost", "reported_cost", "cost_relative_error", "rms_drift", "max_drift", "tracking_error", "accuracy")


def check_referee(summary, plant_checks):
    """Every solved start's re-simulations with finite numbers (the plant checks on the best start only), the
    best's at the top level as well."""
    starts = [s for s in summary["starts"] if s.get("M") is not None]
    for start in starts:
        where = f"start {start['index']}"
        checked = plant_checks and start["index"] == summary["best_start"]
        keys = RESIMULATIONS + (PLANT_CHECKS if checked else ())
        assert "referee_error" not in start, start.get("referee_error")
        for key in keys:
            entry = start[key]
            for field in NUMBERS:
                assert math.isfinite(entry[field]), (where, key, field, entry[field])
            assert entry["completed"] and not entry["message"], (where, key, entry["message"])
            assert entry["integrator"].startswith("Drake Simulator") and "runge_kutta5" in entry["integrator"]
            assert entry["accuracy"] == 1e-10 and entry["drift_unit"].startswith("m")
            assert entry["reported_cost"] == start["final_cost"]
        for key in PLANT_CHECKS if not checked else ():
            assert key not in start
        assert (start.get("plant_check_seconds", 0.0) > 0) == checked
        assert math.isfinite(start["growth_rate"]) and math.isfinite(start["feedback_ratio"])
        assert start["feedback_ratio"] == start["resim_closed_loop"]["feedback_ratio"] > 0
        assert start["referee_seconds"] > 0
        # The physics: these motions are unstable (perturbations grow e^(6 t) and faster along the quick
        # answers, a factor 1e4 over the 1.5 s), so open loop the strings' unresolved modes grow into
        # 5-6 cm RMS; the TVLQR, a stabilising feedback along the answer, keeps the same inputs within a
        # few mm.  Closed loop lands closer, at every knot's worst point as in RMS (measured: 1.9-4.4 mm
        # against 48-64 mm RMS, 6-20 mm against 187-234 mm at most).
        assert start["growth_rate"] > 1.0
        for field in ("rms_drift", "max_drift"):
            assert start["resim_closed_loop"][field] < 0.5 * start["resim_open_loop"][field], (where, field)
        assert start["resim_closed_loop"]["cost_relative_error"] < start["resim_open_loop"]["cost_relative_error"]
        line = start["faithfulness_warning"]
        assert line == faithfulness_warning(start, f"puppet: start {start['index']} ({start['kind']})")
    best = summary["starts"][summary["best_start"]]
    keys = RESIMULATIONS + (PLANT_CHECKS if plant_checks else ())
    for key in keys + ("growth_rate", "feedback_ratio", "cost_scale", "output_scale", "faithfulness_warning"):
        assert summary[key] == best[key], key
    assert summary["referee_answer"] == f"start_{best['index']}_{best['kind']}"
    assert summary["referee_warnings"] == ([best["faithfulness_warning"]] if best["faithfulness_warning"] else [])
    assert summary["figures_puppet"] == "resim_closed_loop"
    # The referee's time is apart from the solves': max_start_seconds is the slowest solve's, as before.
    assert summary["max_start_seconds"] == max(s.get("seconds", 0.0) for s in summary["starts"])
    assert 0 < summary["referee_wall_seconds"] < summary["total_seconds"]


def test_quick_run_on_the_builtin_dancer_is_reproducible(tmp_path, capsys):
    out, summary = run_quick(tmp_path)
    check_outputs(out, summary)
    assert not summary["settings"]["plant_checks"]  # quick: open loop, windowed, closed loop per start
    check_referee(summary, plant_checks=False)
    printed = capsys.readouterr()
    assert f"puppet: referee, best start {summary['best_start']}: open loop cost" in printed.out
    warnings = [line for line in printed.err.splitlines() if "not reproduced" in line]
    assert warnings == summary["referee_warnings"]  # one line, for the best start, if it misses a bar
    # Same seed, same machine: the same path, so the same numbers to roundoff; --no-referee skips the
    # re-simulations (and the figures show the optimiser's answer) but still writes the answers as data.  Not
    # exactly equal: when a KKT solve's refinement stalls, its fallback (GMRES or the LU) is the one measured
    # cheaper in that solve, a clock reading, and the two runs of clean-clone CI differed at 1e-12 (2.2292185474050
    # against 2.2292185474002, 2026-12-24).
    again_out, again = run_quick(tmp_path / "again", "--no-referee", "--no-refine")
    assert [s["final_cost"] for s in again["starts"]] == pytest.approx(
        [s["final_cost"] for s in summary["starts"]], rel=1e-9
    )
    for key in (*RESIMULATIONS, "growth_rate", "feedback_ratio", "referee_warnings", "referee_wall_seconds"):
        assert key not in again and all(key not in s for s in again["starts"]), key
    assert again["figures_puppet"] == "answer" and "referee_seconds" not in again["starts"][0]
    check_answers(again_out, again)
    assert "puppet: referee" not in capsys.readouterr().out


def test_the_referee_with_the_plant_checks_reports_every_closed_loop(tmp_path):
    # The quick problem with one random start and the DTW one: all six re-simulations per start.
    out = tmp_path / "checks"
    argv = ["--quick", "--starts", "1", "--plant-checks", "--no-refine", "--out", str(out)]
    assert puppet.main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    check_referee(summary, plant_checks=True)
    for key in PLANT_CHECKS:  # the perturbed start and the +-5 % strings stay under the same feedback
        assert math.isfinite(summary[key]["feedback_ratio"])
    assert summary["resim_closed_loop_perturbed"]["settings"]["start_offset_norm"] > 0
    k1 = [summary[key]["settings"]["k1"] for key in ("resim_closed_loop_k1_minus_5pct", "resim_closed_loop")]
    k1.append(summary["resim_closed_loop_k1_plus_5pct"]["settings"]["k1"])
    assert k1 == pytest.approx([0.95 * k1[1], k1[1], 1.05 * k1[1]], rel=1e-12)


def test_quick_run_on_the_shared_bvh_clip_carries_the_acknowledgement(tmp_path, shared_mocap_dir):
    clip = shared_mocap_dir / "cmu_94_05_indian_dance_30fps.bvh"
    out, summary = run_quick(tmp_path, "--reference", str(clip), "--offset", "5", "--no-referee", "--no-refine")
    html = check_outputs(out, summary)
    assert "mocap.cs.cmu.edu" in html and "mocap.cs.cmu.edu" in summary["acknowledgement"]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--seconds", "20"], "shorter than"),
        (["--seconds", "0"], "--seconds must be > 0 s"),
        (["--knots", "5"], "--knots must be >= 10"),
        (["--starts", "0"], "--starts must be >= 1"),
        (["--time-limit", "0"], "--time-limit must be > 0 s"),
        (["--time-limit", "-3"], "--time-limit must be > 0 s"),
        (["--Q", "-1"], "--Q must be > 0"),
        (["--v-min", "6"], "--v-min (6) must be below --v-max (5)"),
        (["--asf", "some.asf"], "--asf given without --reference"),
        (["--reference", "no/such/clip.bvh"], "no/such/clip.bvh"),
        (["--mesh", "0.3"], "--mesh: '0.3' is not UNTIL:STEP"),
        (["--mesh", "0.3:0.01,0.2:0.05"], "--mesh: the segments' ends must increase"),
        (["--mesh", "0.3:-1"], "--mesh: '0.3:-1' needs a positive end and step"),
        (["--adapt-tolerance", "-1"], "--adapt-tolerance must be >= 0 m"),
        (["--adapt-after", "1"], "--adapt-after must be < 1"),
        (["--coarse-mesh", "0.3"], "--coarse-mesh: '0.3' is not UNTIL:STEP"),
        (["--coarse-mesh", "0.3:0.01,0.2:0.05"], "--coarse-mesh: the segments' ends must increase"),
        (["--coarse-share", "1"], "--coarse-share must be < 1"),
        (["--adapt-tolerance", "1e-3", "--descent-steps", "3"], "the warm-up's answer would be on the first mesh"),
    ],
)
def test_bad_settings_fail_with_one_line_and_write_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "never"
    assert puppet.main(["--quick", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists() and not any(p.name.startswith(".never") for p in tmp_path.iterdir())


@pytest.mark.parametrize(
    "argv, option",
    [
        (["--knots", "abc"], "--knots"),
        (["--R_v", "nan"], "--R-v"),
        (["--seconds", "inf"], "--seconds"),
        (["--solver", "newton"], "--solver"),
        (["--scheme", "simpson"], "--scheme"),
    ],
)
def test_malformed_options_are_one_usage_line_with_exit_status_2(tmp_path, capsys, argv, option):
    assert puppet.main(["--quick", "--out", str(tmp_path / "never"), *argv]) == 2
    err = capsys.readouterr().err
    assert option in err and err.count("\n") == 1 and err.startswith("puppet: error:")


def test_a_dancer_the_puppet_does_not_follow_is_reported_with_how_far_off_it_ends(tmp_path, capsys):
    # With Q ~ 0 nothing pays the puppet to move: it hangs still, 0.195 m RMS (40 % of its height) from the
    # dancer, beyond the 25 % the reach check allows.  The study still writes its outputs and says how far.
    out, summary = run_quick(tmp_path, "--Q", "1e-6", "--no-referee", "--no-refine")
    error = summary["tracking_error"]
    assert not error["reachable"] and error["relative_rms"] > 0.25
    printed = capsys.readouterr().out
    assert "does not reach the dancer" in printed and f"{error['rms']:.3f} m RMS" in printed


def test_quick_hermite_simpson_run_on_a_graded_mesh_reports_its_points_and_first_order_residual(tmp_path):
    out, summary = run_quick(
        tmp_path, "--scheme", "hermite_simpson", "--mesh", "0.3:0.05,1.5:0.1", "--no-referee", "--no-refine"
    )
    # 0.3 s in steps of 50 ms, then 1.2 s in steps of 100 ms: 6 + 12 intervals, 19 knots, 37 points.
    assert summary["scheme"] == "hermite_simpson"
    assert (summary["num_knots"], summary["num_points"]) == (19, 37)
    best = summary["starts"][summary["best_start"]]
    assert best["final_cost"] < COST_REDUCTION * best["initial_cost"]
    assert all(s["fonc_residual"] is None or s["fonc_residual"] >= 0 for s in summary["starts"])
    assert all(s["coarse_points"] is None for s in summary["starts"])  # --quick has no coarse stage
    assert summary["fonc_residual"] == best["fonc_residual"]
    # The handles' speeds are inputs bounded by the servo limit |u| <= 3 m/s (build_puppet_problem's u_max).
    assert 0 < summary["peak_handle_speed"] <= 3.0 + 1e-9
    assert summary["peak_joint_speed"] > 0 and summary["peak_handle_acceleration"] > 0
    assert np.load(out / "solution.npz")[f"{summary['solution_labels'][0]}/tau"].shape == (37,)


def test_the_study_solve_hands_an_unfinished_gauss_newton_answer_to_ipopt_and_keeps_the_better():
    # Gauss-Newton stopped after 5 iterations on the quick program (2.77 from 5.84, measured), then IPOPT with
    # exact Hessians from there for the rest of 20 s (with the study's warm start, whose filter is held near the
    # dynamics, it does not converge there: 1.158 after 2692 iterations in 115 s, measured).  The answer is the
    # cheaper feasible one; the solution carries both stages' histories end to end.
    from workbench.optim.status import SolveStatus
    from workbench.optim.transcription import Transcription
    from workbench.puppet.problem import random_start

    config = dataclasses.replace(puppet.PuppetConfig.quick(), max_iterations=5, ipopt_seconds=60.0)
    setup = puppet.build_setup(config)
    transcription = Transcription(setup.problem, rollout="discrete")
    solution, stages = puppet.solve_program(config, transcription, random_start(setup, 0), time_limit=20.0)
    first, second = stages
    assert (first["solver"], first["status"], first["iterations"]) == ("gauss_newton", "max_iterations", 5)
    assert second["solver"] == "casadi_ipopt" and second["iterations"] > 0, second["message"]
    assert second["status"] in ("time_limit", "converged"), second["message"]
    assert solution.solver == "gauss_newton+casadi_ipopt"
    assert solution.cost == min(first["cost"], second["cost"]) and solution.max_constraint_violation <= 1e-6
    expected = second if second["cost"] < first["cost"] else first
    assert solution.status is SolveStatus(expected["status"])
    assert solution.iterations == first["iterations"] + second["iterations"]
    assert len(solution.cost_history) == len(solution.cost_history_seconds) == len(solution.violation_history)
    assert solution.cost_history[first["iterations"]] == pytest.approx(first["cost"])
    assert np.all(np.diff(solution.cost_history_seconds) >= 0) and solution.solve_seconds <= 25.0


def test_the_refinement_keeps_the_answer_nearer_the_finer_dynamics_and_labels_one_off_them(monkeypatch, capsys):
    # The graded mesh's exact-curvature answer re-solved twice as fine: the infeasible path ended 4.1e-6 off the
    # dynamics at its time limit, and the feasible-path fallback, with 1 s left, took no step and returned the
    # interpolated states, 1.5e-2 off; the table then reported that point's cost, a -0.02 % "change" (measured).
    import types

    from workbench.optim.status import SolveStatus
    from workbench.optim.transcription import Transcription
    from workbench.puppet.problem import random_start

    config = puppet.PuppetConfig.quick()
    setup = puppet.build_setup(config)
    coarse = Transcription(setup.problem, rollout="discrete").solve(
        random_start(setup, 0), solver="gauss_newton", max_iterations=3
    )
    answers = {False: (2.0, 4.1e-6), True: (1.9, 1.5e-2)}  # path (feasible?) -> (cost, violation)

    def fake_solve_program(config, transcription, guess, time_limit, progress=None, feasible_path=None):
        cost, violation = answers[feasible_path]
        fake = types.SimpleNamespace(
            cost=cost, status=SolveStatus.TIME_LIMIT, iterations=0, max_constraint_violation=violation
        )
        return fake, []

    monkeypatch.setattr(puppet, "solve_program", fake_solve_program)
    monkeypatch.setattr(puppet, "REFINE_CHORD_REACH", np.inf)  # the infeasible path first, as on the graded mesh
    row = puppet.refine_start(config, coarse)
    assert (row["cost"], row["max_constraint_violation"]) == answers[False]
    assert row["path"].startswith("infeasible") and "1.5e-02" in row["path"]
    assert "off the dynamics by 4.1e-06: not a result" in capsys.readouterr().out


def quick_hermite_simpson(mesh: str, coarse_mesh: str, **changes):
    """The quick study on a Hermite-Simpson ``mesh`` with the coarse stage on ``coarse_mesh``."""
    return dataclasses.replace(
        puppet.PuppetConfig.quick(), scheme="hermite_simpson", knots=None, mesh=mesh, coarse_mesh=coarse_mesh, **changes
    )


def test_a_start_descends_on_the_coarse_mesh_first_and_finishes_on_its_own_mesh(capsys):
    # Mesh continuation: the quick Hermite-Simpson program on 37 points, its coarse stage on 21 (0.15 s steps).
    # The coarse answer read on the 37 points is the same motion, so about the coarse answer's cost (0.4 % apart
    # here, measured; 0.05 % on the study's meshes), but a 0.15 s step reads the motion so coarsely that it is 12
    # off the finer dynamics (the study's meshes: 0.09-0.10), past the chord corrections' reach: the second
    # stage then starts from its inputs' rollout (the feasible path), and its answer is on the finer dynamics.
    config = quick_hermite_simpson("0.3:0.05,1.5:0.1", "1.5:0.15", coarse_share=0.5, max_iterations=8, starts=1)
    record = puppet.solve_start(config, 0, "random")
    coarse_stage, fine_stage = record["stages"]
    assert coarse_stage["solver"] == "gauss_newton (coarse mesh, 21 points)" and record["coarse_points"] == 21
    assert fine_stage["solver"] == "gauss_newton"
    history = record["coarse_cost_history"]
    assert len(history) == coarse_stage["iterations"] + 1 and history[-1] < 0.5 * history[0]
    assert record["coarse_warm_start_cost"] == pytest.approx(coarse_stage["cost"], rel=0.02)
    assert record["coarse_warm_start_violation"] > puppet.COARSE_CHORD_REACH
    assert record["max_constraint_violation"] <= 1e-6 and record["final_cost"] < 0.6 * record["initial_cost"]
    assert record["tau"].shape == (37,) and record["x"].shape[0] == 37
    assert record["iterations"] == coarse_stage["iterations"] + fine_stage["iterations"]
    assert "coarse mesh (21 points)" in capsys.readouterr().out
    # Fig. 6's right panel: every entry has its time on the start's clock, the coarse stage's all before the
    # finer stage's, and none after the start ended.
    coarse_seconds, fine_seconds = record["coarse_cost_history_seconds"], record["cost_history_seconds"]
    assert len(coarse_seconds) == len(history) and len(fine_seconds) == len(record["cost_history"])
    assert np.all(np.diff(coarse_seconds) >= 0) and np.all(np.diff(fine_seconds) >= 0)
    assert 0 <= coarse_seconds[0] and coarse_seconds[-1] <= fine_seconds[0] <= fine_seconds[-1] <= record["seconds"]


def test_each_mesh_stage_solves_with_its_own_barrier_settings(monkeypatch):
    # The coarse mesh keeps the barrier model at every cut step, the default mesh only below its own cut (the
    # fields' comments: measured either way); what reaches the solver is what each field says.
    from workbench.optim.transcription import Transcription

    seen = []
    solve = Transcription.solve

    def recording(self, *args, **kwargs):
        options = kwargs["solver_options"]
        seen.append((self.problem.num_points, options["barrier_model_cut"], options["barrier_solved_factor"]))
        return solve(self, *args, **kwargs)

    monkeypatch.setattr(Transcription, "solve", recording)
    config = quick_hermite_simpson(
        "0.3:0.05,1.5:0.1",
        "1.5:0.15",
        coarse_share=0.5,
        max_iterations=2,
        starts=1,
        barrier_model_cut=0.2,
        coarse_barrier_model_cut=0.7,
        barrier_solved_factor=0.25,
        coarse_barrier_solved_factor=0.05,
    )
    puppet.solve_start(config, 0, "random")
    assert seen == [(21, 0.7, 0.05), (37, 0.2, 0.25)]
    default = puppet.PuppetConfig()
    assert (default.barrier_model_cut, default.coarse_barrier_model_cut) == (0.3, 1.0)
    assert (default.barrier_solved_factor, default.coarse_barrier_solved_factor) == (1.0, 0.1)


def test_a_coarse_mesh_no_coarser_than_the_program_is_skipped(capsys):
    config = quick_hermite_simpson("1.5:0.15", "0.3:0.05,1.5:0.1")
    from workbench.optim.transcription import Transcription

    transcription = Transcription(puppet.build_setup(config).problem, rollout="discrete")
    coarse, guess = puppet.solve_coarse(config, transcription, "the guess", "random", 0, 0.0, None, "start 0 (random)")
    assert coarse is None and guess == "the guess"
    assert "--coarse-mesh has 37 points, not fewer than 21: skipped" in capsys.readouterr().out


def test_a_start_converged_at_the_study_tolerance_is_a_first_order_point_of_its_program():
    # The solver's test is its step's predicted decrease, about the KKT residual squared over the curvature, so a
    # loose tolerance declares convergence far from a first-order point: on this 37-point program (1.5 s, the
    # study's solver settings) tolerance 1e-6 "converged" at a scaled KKT residual of 2.3e-4, the study's 1e-10 five
    # iterations later at 1.3e-9 (156 iterations, 13 s; measured).  The bar is 1e-6.
    config = quick_hermite_simpson(
        "0.3:0.05,1.5:0.1",
        "none",
        curvature="exact",
        feasible_path=False,
        barrier_model_steps=4,
        tolerance=puppet.PuppetConfig().tolerance,
        max_iterations=400,
        starts=1,
    )
    record = puppet.solve_start(config, 0, "random")
    assert record["status"] == "converged", record["message"]
    assert record["kkt_residual"]["scaled"] <= 1e-6 and record["max_constraint_violation"] <= 1e-8
