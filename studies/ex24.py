"""Example 2.4: the nonparametric time warp against uniform linear b-spline warps of K samples.

The problem (shared with ``benchmarks/core.py`` through :func:`make_problem`): the
damped oscillator (6) (``omega0 = 1 rad/s``, ``zeta = 0.3``) from rest, with a weak
actuator ``|u| <= 1``, tracks a chirp ``r(tau) = sin(omega_a tau + (omega_b - omega_a) tau^2 / (2 T))``
whose frequency rises from 0.6 to 2 rad/s over ``T = 20 s``, under the cost (5) with
``Q = 1``, ``R_u = 0.1``, ``R_v = 0.5``.  Above resonance the oscillator cannot follow at
full amplitude, so re-timing the reference (``v = w' > 1``: the system runs faster
through reference time, seeing lower frequencies) pays.

The b-spline warp (33) with K samples restricts ``v`` to a K-dimensional subspace, so
its optimum cannot beat the nonparametric one (up to quadrature: with breakpoints off
the knots the b-spline's ``w`` is integrated exactly, the nonparametric one by the
trapezoid rule).  The spaces for K = 4, 8, 16, 32 are not nested (their breakpoints
``T i/(K-1)`` do not refine each other), so monotonicity in K is expected, not implied.

Solver: IPOPT (the nonparametric problem has one ``v`` per knot; IPOPT's cost per
iteration grows more slowly with N than SNOPT's, see ``benchmarks/core.py``).

Every answer is re-simulated by the referee (:mod:`workbench.referee.report`, docs/referee.md):
``resim_*``, ``growth_rate``, ``feedback_ratio`` (the nonparametric answer's at the top level, each K's
in its row), a warning line on stderr for an answer that misses the bars; the answers as data in
``solution.npz``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from workbench.errors import InputError, StudyError
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.transcription import SOLVERS, Transcription
from workbench.referee.report import refereed, save_answers
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json
from workbench.systems.examples import DampedOscillator
from workbench.warps.time import BSplineWarp, NonparametricWarp, TimeWarp

__all__ = ["Ex24Config", "make_problem", "run", "report", "main"]

_V_MIN = TrackingProblem.v_min  # make_problem keeps the problem's default lower bound of v


@dataclass
class Ex24Config:
    """Settings (each field's help, unit and range: ``python -m studies.ex24 --help``)."""

    Ks: tuple[int, ...] = field(default=(4, 8, 16, 32), metadata=option("b-spline sample counts K", minimum=2))
    knots: int = field(
        default=201, metadata=option("N collocation knots on [0, T]", minimum=3, aliases=("--num-knots",))
    )
    duration: float = field(default=20.0, metadata=option("horizon T of the chirp", unit="s", above=0.0))
    omega_a: float = field(default=0.6, metadata=option("start frequency of the chirp", unit="rad/s", above=0.0))
    omega_b: float = field(default=2.0, metadata=option("end frequency of the chirp", unit="rad/s", above=0.0))
    omega0: float = field(
        default=1.0, metadata=option("natural frequency of the oscillator (6)", unit="rad/s", above=0.0)
    )
    zeta: float = field(default=0.3, metadata=option("damping ratio of the oscillator (6)", minimum=0.0))
    Q: float = field(default=1.0, metadata=option("tracking weight of (5)", minimum=0.0))
    R_u: float = field(default=0.1, metadata=option("effort weight of (5)", minimum=0.0))
    R_v: float = field(default=0.5, metadata=option("time-warp weight of (5)", minimum=0.0))
    u_bound: float = field(default=1.0, metadata=option("input bound |u| <= u_bound", unit="N", above=0.0))
    v_max: float = field(
        default=3.0, metadata=option(f"upper bound of v = w' (above the problem's v_min = {_V_MIN:g})", above=_V_MIN)
    )
    solver: str = field(default="ipopt", metadata=option("the solver of every solve", choices=SOLVERS))
    tolerance: float = field(default=1e-7, metadata=option("optimality tolerance of the solver", above=0.0))
    max_iterations: int = field(default=1000, metadata=option("solver iterations per solve", minimum=1))

    @classmethod
    def quick(cls) -> Ex24Config:
        return cls(knots=101)


def make_problem(config: Ex24Config, time_warp: TimeWarp, num_knots: int | None = None) -> TrackingProblem:
    """Example 2.4's tracking problem with ``time_warp`` on ``num_knots`` knots (default ``config.knots``)."""
    if not (config.duration > 0 and config.omega_a > 0 and config.omega_b > 0):
        raise InputError("ex24: duration, omega_a and omega_b must be > 0")
    T, a, b = config.duration, config.omega_a, config.omega_b
    # The reference is sampled at 10 points per chirp period at its highest frequency, or finer.
    samples = max(2001, int(10 * b * T))
    reference = Reference.from_function(
        lambda tau: np.sin(a * tau + (b - a) * tau**2 / (2 * T)), T, samples, name="chirp"
    )
    return TrackingProblem(
        system=DampedOscillator(omega0=config.omega0, zeta=config.zeta),
        reference=reference,
        x0=np.zeros(2),
        Q=config.Q,
        R_u=config.R_u,
        R_v=config.R_v,
        time_warp=time_warp,
        num_knots=config.knots if num_knots is None else num_knots,
        u_min=-config.u_bound,
        u_max=config.u_bound,
        v_max=config.v_max,
    )


def _solve(config: Ex24Config, warp: TimeWarp, label: str):
    """``(problem, solution)``; raises :class:`StudyError` if the solver fails."""
    problem = make_problem(config, warp)
    solution = Transcription(problem).solve(
        solver=config.solver, tolerance=config.tolerance, max_iterations=config.max_iterations, record_history=False
    )
    if not solution.success:
        raise StudyError(f"{config.solver} failed for the {label} warp: {solution.status}: {solution.message}")
    return problem, solution


def run(config: Ex24Config, out, *, progress=print) -> dict:
    """The nonparametric solve and one b-spline solve per K, each re-simulated (the referee, issue 15: the
    nonparametric answer's entries at the top level, each K's in its row); writes ``ex24_cost.png``,
    ``solution.npz`` (labels ``nonparametric``, ``K4``, ...) and ``summary.json`` into ``out``; returns
    the summary."""
    validate_config(config)
    check_output_folder(out)
    warnings: list[str] = []
    problem, nonparametric = _solve(config, NonparametricWarp(), "nonparametric")
    answers, labels = [nonparametric], ["nonparametric"]
    if progress:
        progress(f"nonparametric: cost {nonparametric.cost:.6f} [{nonparametric.solve_seconds:.1f} s]")
    rows = []
    for K in config.Ks:
        row_problem, solution = _solve(config, BSplineWarp(int(K)), f"b-spline K={K}")
        answers.append(solution)
        labels.append(f"K{int(K)}")
        rows.append(
            {
                "K": int(K),
                "cost": solution.cost,
                "solve_seconds": solution.solve_seconds,
                "iterations": solution.iterations,
                "cost_terms": solution.cost_terms,
                "v_min": float(solution.v.min()),
                "v_max": float(solution.v.max()),
                "answer_label": labels[-1],
                **refereed(row_problem, solution, f"ex24 K={K}", warnings),
            }
        )
        if progress:
            progress(f"K={K}: cost {solution.cost:.6f} [{solution.solve_seconds:.1f} s]")
    summary = {
        "config": asdict(config),
        "rows": rows,
        "nonparametric_cost": nonparametric.cost,
        "nonparametric": nonparametric.summary(),
        "nonparametric_v": nonparametric.v.tolist(),
        "tau": nonparametric.tau.tolist(),
        "identity_warp_cost": nonparametric.initial_cost,
        "solve_seconds": nonparametric.solve_seconds + sum(r["solve_seconds"] for r in rows),
        **refereed(problem, nonparametric, "ex24 nonparametric", warnings),
        "referee_answer": "nonparametric",
        "referee_warnings": warnings,
        "solution_file": "solution.npz",
        "solution_labels": labels,
    }
    from workbench.plots.examples import plot_ex24

    with study_output_dir(out, "ex24") as folder:
        plot_ex24(summary["rows"], summary["nonparametric_cost"], folder / "ex24_cost.png")
        save_answers(folder / "solution.npz", answers, labels)
        write_json(folder / "summary.json", summary)
    return summary


def report(summary: dict, out) -> str:
    costs = ", ".join(f"{r['K']}: {r['cost']:.4f}" for r in summary["rows"])
    return (
        f"ex24: cost by K ({costs}), nonparametric {summary['nonparametric_cost']:.4f}; "
        f"solve {summary['solve_seconds']:.1f} s -> {out}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    return study_main("studies.ex24", Ex24Config, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
