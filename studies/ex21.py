"""Example 2.1: recover ``w*(tau) = tau^2 / 2 pi`` by comparing ``r(tau) = sin(tau^2 / 2 pi)`` with ``y(t) = sin t``.

The comparison goes through the signal generator (19)-(20): its output under a
time warp is ``y o w``, so the warped tracking problem (5) is the time-warping
problem (1) regularised by ``R_v``.  Solved twice: with the nonparametric warp (the
general method; ``max_abs_warp_error``) and with the quadratic polynomial warp (26),
whose family contains ``w*``.

    python -m studies.ex21 --out DIR [--solver dp|transcription] [--knots N] [--R_v W] [--v-min V]
                           [--tolerance TOL] [--reference-samples M] [--signal-samples L] [--quick]

``--solver dp`` (the default): the comparison solver :mod:`workbench.compare.warp_dp` (DP on a
``(tau, w)`` grid, then projected Newton) on ``r`` sampled at ``--reference-samples`` points and
``y = sin`` sampled at ``--signal-samples`` points of ``[0, 2 pi]`` (linearly interpolated); its
warp is then carried to the transcription's ``--knots`` (``v = w'`` by central differences, ``x = y(w)``)
so that the first-order conditions (12)-(13) (``fonc_residual``) and the referee judge it as they
judge a transcription answer.  ``--solver transcription``: the nonparametric transcription, IPOPT
finding the optimum's neighbourhood and SNOPT polishing it (see ``solve_nonparametric``; 41 s
measured).  ``solver`` in the summary names the one used.

Both answers are re-simulated by the referee (:mod:`workbench.referee.report`, docs/referee.md: open
loop, in 0.5 s windows, closed loop, from a perturbed start; the generator has no input, so the closed
loop is the open loop): ``resim_*``, ``growth_rate``, ``feedback_ratio`` (the nonparametric answer's at
the top level, the polynomial one's under ``polynomial``), one warning line on stderr if one misses the
bars; both answers as data in ``solution.npz`` (``interpolation`` names what lies between knots).
"""

from __future__ import annotations

import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from workbench.compare.warp_dp import DPSettings, dp_warped_distance
from workbench.errors import StudyError
from workbench.optim.costate import fonc_residual
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import InitialGuess
from workbench.optim.transcription import Transcription
from workbench.referee.report import refereed, save_answers
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json
from workbench.systems.examples import SignalGenerator
from workbench.warps.time import NonparametricWarp, PolynomialWarp


@dataclass
class Ex21Config:
    """Settings of the study (defaults: the README's numbers)."""

    solver: str = field(
        default="dp",
        metadata=option(
            "the nonparametric solve: the comparison solver (DP + projected Newton) or the transcription "
            "(IPOPT, then SNOPT)",
            choices=("dp", "transcription"),
        ),
    )
    knots: int = field(default=401, metadata=option("knots of the transcription on tau in [0, 2 pi] s", minimum=3))
    # small: the warp is set by the tracking term, R_v only regularises
    R_v: float = field(default=1e-6, metadata=option("time-warp weight R_v of (5)", minimum=0.0))
    # w*'(0) = 0, so the bound must sit close to 0
    v_min: float = field(default=1e-4, metadata=option("lower bound of the warp rate v = w'", above=0.0))
    tolerance: float = field(
        default=1e-10,
        metadata=option(
            "optimality tolerance of both solves (IPOPT, then SNOPT; the polynomial warp: SNOPT)", above=0.0
        ),
    )
    reference_samples: int = field(
        default=2001,
        metadata=option("samples of the reference r(tau) on [0, 2 pi] s (linearly interpolated between)", minimum=2),
    )
    signal_samples: int = field(
        default=4001,
        metadata=option("samples of y(t) = sin t on [0, 2 pi] s for --solver dp (linearly interpolated)", minimum=4),
    )

    @classmethod
    def quick(cls) -> Ex21Config:
        return cls(knots=121, tolerance=1e-9)


def w_star(tau: np.ndarray) -> np.ndarray:
    return tau**2 / (2 * np.pi)


def build_problem(config: Ex21Config, warp) -> TrackingProblem:
    generator = SignalGenerator.from_function(np.sin, np.cos, lambda t: -np.sin(t), name="y(t) = sin t")
    reference = Reference.from_function(
        lambda tau: np.sin(w_star(tau)), 2 * np.pi, config.reference_samples, name="r(tau) = sin(tau^2/2pi)"
    )
    return TrackingProblem(
        generator,
        reference,
        x0=generator.initial_state,
        Q=1.0,
        R_v=config.R_v,
        time_warp=warp,
        num_knots=config.knots,
        v_min=config.v_min,
    )


def solve_dp(config: Ex21Config):
    """The comparison solver on the samples of ``r`` and ``y``; returns the problem on ``config.knots``
    knots, the DP answer carried to them as a :class:`TrackingSolution`, the solve's seconds (without the
    one-off load of the compiled kernels, returned last), its result and the reference's sample times."""
    tau = np.linspace(0.0, 2 * np.pi, config.reference_samples)
    t = np.linspace(0.0, 2 * np.pi, config.signal_samples)
    settings = DPSettings(R_v=config.R_v, v_min=config.v_min, tolerance=config.tolerance)
    loading = time.perf_counter()  # the compiled kernels load from numba's disk cache on first use (~0.3 s)
    dp_warped_distance(np.zeros(4), np.zeros(4))
    kernel_load_seconds = time.perf_counter() - loading
    started = time.perf_counter()
    result = dp_warped_distance(np.sin(w_star(tau)), np.sin(t), tau, t, settings)
    seconds = time.perf_counter() - started
    problem = build_problem(config, NonparametricWarp())
    transcription = Transcription(problem)
    knots = problem.tau
    w_knots = np.interp(knots, tau, result.w)
    v = np.maximum(np.gradient(w_knots, knots), config.v_min)
    z = transcription.initial_vector(InitialGuess(v=v, x=np.sin(w_knots)[:, None]))
    solution = transcription._solution(
        z, "dp", result.status, result.message, result.iterations, seconds, float("nan"), [], []
    )
    return problem, solution, seconds, result, tau, kernel_load_seconds


def solve_nonparametric(config: Ex21Config):
    """IPOPT finds the optimum's neighbourhood fast on this sparse problem; SNOPT then polishes it.

    The warp is weakly determined where ``y' = 0`` (the tracking error is quartic in the warp error
    at the peaks of ``sin``), so a tight final tolerance is what brings the error below 1e-3.
    """
    transcription = Transcription(build_problem(config, NonparametricWarp()))
    first = transcription.solve(solver="ipopt", tolerance=config.tolerance)
    polished = transcription.solve(InitialGuess(x=first.x, v=first.v), solver="snopt", tolerance=config.tolerance)
    if not polished.success and first.success:
        return transcription.problem, first, first.solve_seconds
    return transcription.problem, polished, first.solve_seconds + polished.solve_seconds


def plot(path, problem, solution, polynomial_solution):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tau = solution.tau
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    axes[0].plot(tau, problem.reference_on_knots()[:, 0], "k", lw=2, label="r(τ) = sin(τ²/2π)")
    axes[0].plot(tau, np.sin(solution.w), "C1--", lw=1.5, label="y∘w (nonparametric)")
    axes[0].plot(tau, np.sin(tau), "C7:", label="y(τ) unwarped")
    axes[0].set_xlabel("reference time τ [s]")
    axes[0].legend(loc="lower left")
    axes[0].set_title("Example 2.1: signals")
    axes[1].plot(tau, w_star(tau), "k", lw=2, label="w*(τ) = τ²/2π")
    axes[1].plot(tau, solution.w, "C1--", lw=1.5, label="w, nonparametric")
    axes[1].plot(polynomial_solution.tau, polynomial_solution.w, "C2:", lw=1.5, label="w, polynomial (26), N_v = 2")
    axes[1].set_xlabel("reference time τ [s]")
    axes[1].set_ylabel("system time t = w(τ) [s]")
    axes[1].set_title(f"warp: max |w − w*| = {np.abs(solution.w - w_star(tau)).max():.1e}")
    axes[1].legend(loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run(config: Ex21Config, out) -> dict:
    """Both solves and their re-simulations; ``ex21.png``, ``solution.npz`` and ``summary.json`` into ``out``;
    returns the summary."""
    validate_config(config)
    check_output_folder(out)
    started = time.perf_counter()
    dp = None
    kernel_load_seconds = 0.0
    if config.solver == "dp":
        problem, solution, solve_seconds, dp, dp_tau, kernel_load_seconds = solve_dp(config)
        if not dp.converged:
            raise StudyError(f"the nonparametric solve failed: {dp.status}: {dp.message}")
    else:
        problem, solution, solve_seconds = solve_nonparametric(config)
        if not solution.success:
            raise StudyError(f"the nonparametric solve failed: {solution.status}: {solution.message}")
    polynomial_problem = build_problem(config, PolynomialWarp(2))
    polynomial = Transcription(polynomial_problem).solve(solver="snopt", tolerance=config.tolerance)
    if not polynomial.success:
        raise StudyError(f"the polynomial solve failed: {polynomial.status}: {polynomial.message}")
    # The answer's warp: the DP's at every reference sample (its cost is the exact cost of its problem,
    # warp_dp's docstring), or the transcription's at its knots.
    tau, w = (dp_tau, dp.w) if dp is not None else (solution.tau, solution.w)
    error = np.abs(w - w_star(tau))
    summary = {
        "solver": config.solver,
        "max_abs_warp_error": float(error.max()),
        "cost": dp.value if dp is not None else solution.cost,
        "solve_seconds": solve_seconds,
        "kernel_load_seconds": kernel_load_seconds,
        "tau_of_max_warp_error": float(tau[np.argmax(error)]),
        "nonparametric": {
            **solution.summary(),
            "solver": config.solver,
            **(
                {"converged": dp.converged, "success": dp.converged, "status": str(dp.status), "cost": dp.value}
                if dp is not None
                else {}
            ),
        },
        "polynomial": {
            "max_abs_warp_error": float(np.abs(polynomial.w - w_star(polynomial.tau)).max()),
            "xi": polynomial.theta.tolist(),
            "xi_exact": [0.0, 1.0 / (2 * np.pi)],
            **polynomial.summary(),
        },
        "settings": asdict(config),
    }
    # The paper's first-order conditions (12)-(13) at the transcription's answer.
    solution.fonc_residual = float(fonc_residual(problem, solution))
    summary["fonc_residual"] = solution.fonc_residual
    summary["nonparametric"]["fonc_residual"] = solution.fonc_residual
    # The referee (issue 15): both answers re-simulated by DOP853 (the generator has no input: the closed
    # loop is the open loop); the nonparametric answer's entries at the top level.
    warnings: list[str] = []
    summary.update(refereed(problem, solution, "ex21 nonparametric", warnings))
    summary["polynomial"].update(refereed(polynomial_problem, polynomial, "ex21 polynomial", warnings))
    summary["referee_answer"] = "nonparametric"
    summary["referee_warnings"] = warnings
    summary["solution_file"] = "solution.npz"
    summary["solution_labels"] = ["nonparametric", "polynomial"]
    with study_output_dir(out, "ex21") as folder:
        plot(folder / "ex21.png", problem, solution, polynomial)
        save_answers(folder / "solution.npz", [solution, polynomial], summary["solution_labels"])
        write_json(folder / "summary.json", summary)
    summary["total_seconds"] = time.perf_counter() - started
    return summary


def report(summary: dict, out) -> str:
    return (
        f"ex21: max |w - w*| = {summary['max_abs_warp_error']:.2e}, cost {summary['cost']:.3e}, "
        f"solve {summary['solve_seconds']:.3f} s ({summary['solver']}) -> {out}"
    )


def main(argv=None) -> int:
    return study_main("studies.ex21", Ex21Config, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
