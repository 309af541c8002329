"""Example 2.2: the damped oscillator (6) with a linear time warp ``w = xi tau`` tracking ``cos(omega_r tau)``.

The cost is the paper's (7) (``TrackingProblem(effort="system_time_average")``):
tracking error averaged over reference time, effort averaged over system time.
In steady state, with ``y o w = a cos(omega_r tau)``, it reduces to (11)::

    C(a, xi) = Q/2 (a - 1)^2 + R_u/2 a^2 g(omega_r / xi),
    g(w) = |h(i w)|^-2 = (omega0^2 - w^2)^2 + 4 zeta^2 omega0^2 w^2.

Minimising over ``a`` first, ``a* = Q / (Q + R_u g)`` and ``C* = (Q R_u / 2) g / (Q + R_u g)``,
which increases with ``g``; so the joint optimum over ``(a, xi)`` minimises ``g``, at
``w^2 = omega0^2 (1 - 2 zeta^2)`` (``zeta < 1/sqrt 2``)::

    xi* = omega_r / (omega0 sqrt(1 - 2 zeta^2))          (derived here)

whereas the paper prints ``omega_r / (omega0 sqrt(1 - zeta^2))`` (the damped natural
frequency, not the peak of ``|h|``).

The transcription's trapezoidal collocation with knot spacing ``h`` is the bilinear
(Tustin) transform: at reference frequency ``omega_r`` the discrete system responds as
the continuous one at ``(2/h) tan(omega_r h / 2)``.  The trapezoid sums of the sampled
squared sinusoids over whole periods are exact, so the transcription's own optimum is::

    xi*_h = xi* tan(omega_r h / 2) / (omega_r h / 2)     (-> xi* as h -> 0)

which is reported next to the continuous closed forms.  The horizon is a whole number
of reference periods, so the steady state dominates; the free input removes the
initial transient (and relaxes at the free end) at a cost bounded in T, which shifts the
optimal xi by O(1/T): measured -5.8e-3 relative at zeta = 0.5 over 20 periods, halving
with each doubling of T (``horizon_rows``); 1e-4 at zeta = 0.3.

Solver: SNOPT.  One parameter ``xi`` couples every collocation defect; on this
problem SNOPT converges in ~25 major iterations (3 s at 401 knots) while IPOPT took
913 iterations (69 s).

Every answer (each row and horizon row) is re-simulated by the referee (:mod:`workbench.referee.report`,
docs/referee.md): ``resim_*``, ``growth_rate``, ``feedback_ratio`` in its row, the least faithful row's
at the top level (``referee_answer``), one warning line on stderr for a row that misses the bars; the
answers as data in ``solution.npz`` (label ``answer_label``).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from workbench.errors import InputError, StudyError
from workbench.optim.costate import fonc_residual
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import InitialGuess
from workbench.optim.transcription import SOLVERS, Transcription
from workbench.referee.report import refereed, save_answers
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json
from workbench.systems.examples import DampedOscillator
from workbench.warps.time import LinearWarp

__all__ = [
    "Ex22Config",
    "xi_closed_form_paper",
    "xi_closed_form_derived",
    "xi_closed_form_trapezoid",
    "steady_state_cost",
    "run",
    "report",
    "main",
]

_ZETA_BELOW = 1.0 / math.sqrt(2.0)


def _check_underdamped(zeta: float) -> None:
    if not 0.0 <= zeta < 1.0 / math.sqrt(2.0):
        raise InputError(f"zeta = {zeta}: the closed form needs 0 <= zeta < 1/sqrt(2) (|h| has a peak)")


def xi_closed_form_paper(zeta: float, omega0: float, omega_r: float) -> float:
    """The paper's ``xi* = omega_r / (omega0 sqrt(1 - zeta^2))`` (text after eq. 11)."""
    return omega_r / (omega0 * math.sqrt(1.0 - zeta**2))


def xi_closed_form_derived(zeta: float, omega0: float, omega_r: float) -> float:
    """The maximiser of ``|h(i omega_r / xi)|``: ``xi* = omega_r / (omega0 sqrt(1 - 2 zeta^2))``."""
    _check_underdamped(zeta)
    return omega_r / (omega0 * math.sqrt(1.0 - 2.0 * zeta**2))


def xi_closed_form_trapezoid(zeta: float, omega0: float, omega_r: float, h: float) -> float:
    """The optimum of the trapezoid-collocated problem with knot spacing ``h`` [s]: ``xi* tan(omega_r h/2)/(omega_r h/2)``."""
    half = omega_r * h / 2.0
    return xi_closed_form_derived(zeta, omega0, omega_r) * math.tan(half) / half


def steady_state_cost(xi: float, zeta: float, omega0: float, omega_r: float, Q: float, R_u: float) -> float:
    """``min_a C(a, xi)`` of (11) = ``(Q R_u / 2) g / (Q + R_u g)``, ``g = |h(i omega_r/xi)|^-2``."""
    w = omega_r / xi
    g = (omega0**2 - w**2) ** 2 + 4.0 * zeta**2 * omega0**2 * w**2
    return 0.5 * Q * R_u * g / (Q + R_u * g)


@dataclass
class Ex22Config:
    """Settings of the sweep (each field's help, unit and range: ``python -m studies.ex22 --help``)."""

    zetas: tuple[float, ...] = field(
        default=(0.1, 0.3, 0.5),
        metadata=option(
            "damping ratios of the sweep, 0 <= zeta < 1/sqrt 2 (where |h| has a peak: the closed form)",
            minimum=0.0,
            below=_ZETA_BELOW,
        ),
    )
    omega_rs: tuple[float, ...] = field(
        default=(0.5, 1.0, 2.0), metadata=option("reference frequencies of the sweep", unit="rad/s", above=0.0)
    )
    omega0: float = field(default=1.0, metadata=option("natural frequency of the oscillator", unit="rad/s", above=0.0))
    periods: int = field(default=20, metadata=option("horizon T in reference periods 2 pi / omega_r", minimum=1))
    # h = 2 pi / (omega_r * this); the trapezoid correction tan(omega_r h / 2) needs omega_r h / 2 < pi / 2.
    knots_per_period: int = field(
        default=20,
        metadata=option(
            "knot intervals per reference period (the knot spacing h = 2 pi / (omega_r * this))", minimum=3
        ),
    )
    Q: float = field(default=1.0, metadata=option("tracking weight of (7)", above=0.0))
    R_u: float = field(default=1.0, metadata=option("effort weight of (7)", above=0.0))
    x0: tuple[float, ...] = field(default=(1.0, 0.0), metadata=option("initial state: position [m] and velocity [m/s]"))
    solver: str = field(default="snopt", metadata=option("the solver of every solve", choices=SOLVERS))
    tolerance: float = field(default=1e-8, metadata=option("optimality tolerance of the solver", above=0.0))
    max_iterations: int = field(default=500, metadata=option("solver iterations per solve", minimum=1))
    # None: no horizon-convergence check (the tuple options take one value at least).
    horizon_periods: tuple[int, ...] | None = field(
        default=(10, 20, 40),
        metadata=option(
            "horizons (in periods) of the horizon-convergence check at the largest zeta and the first omega_r "
            "(None: no check)",
            minimum=1,
        ),
    )

    @classmethod
    def quick(cls) -> Ex22Config:
        """One zeta (0.3) and two frequencies, a short coarse horizon: a few seconds."""
        return cls(zetas=(0.3,), omega_rs=(1.0, 2.0), periods=10, knots_per_period=20, horizon_periods=None)

    def check(self) -> None:
        if len(self.x0) != 2:
            raise InputError(f"--x0 must be 2 numbers, position and velocity (got {len(self.x0)})")


def solve_one(
    config: Ex22Config,
    zeta: float,
    omega_r: float,
    periods: int | None = None,
    *,
    label: str | None = None,
    warnings: list | None = None,
    answers: dict | None = None,
) -> dict:
    """Solve (7) for one ``(zeta, omega_r)`` and re-simulate the answer (the referee's entries in the row);
    raise :class:`StudyError` if the solver fails.  ``label`` names the answer (``answer_label``); the
    solution is put in ``answers[label]``, a warning line appended to ``warnings``."""
    periods = config.periods if periods is None else int(periods)
    T = periods * 2.0 * math.pi / omega_r
    N = periods * config.knots_per_period + 1
    # The reference is sampled 8x finer than the knots so that its linear interpolation is exact to ~1e-4.
    reference = Reference.from_function(lambda tau: np.cos(omega_r * tau), T, 8 * (N - 1) + 1, name="cos(omega_r tau)")
    problem = TrackingProblem(
        system=DampedOscillator(omega0=config.omega0, zeta=zeta),
        reference=reference,
        x0=np.asarray(config.x0, float),
        Q=config.Q,
        R_u=config.R_u,
        time_warp=LinearWarp(),
        num_knots=N,
        effort="system_time_average",
    )
    transcription = Transcription(problem)
    solution = transcription.solve(
        InitialGuess(theta=np.array([omega_r / config.omega0])),
        solver=config.solver,
        tolerance=config.tolerance,
        max_iterations=config.max_iterations,
        record_history=False,
    )
    if not solution.success:
        raise StudyError(
            f"{config.solver} failed for zeta={zeta}, omega_r={omega_r}: {solution.status}: {solution.message}"
        )
    xi = float(solution.theta[0])
    h = T / (N - 1)
    solution.fonc_residual = float(fonc_residual(problem, solution))
    row = {
        "zeta": zeta,
        "omega0": config.omega0,
        "omega_r": omega_r,
        "xi": xi,
        "xi_closed_form_paper": xi_closed_form_paper(zeta, config.omega0, omega_r),
        "xi_closed_form_derived": xi_closed_form_derived(zeta, config.omega0, omega_r),
        "xi_closed_form_trapezoid": xi_closed_form_trapezoid(zeta, config.omega0, omega_r, h),
        "cost": solution.cost,
        "steady_state_cost_at_xi": steady_state_cost(xi, zeta, config.omega0, omega_r, config.Q, config.R_u),
        "periods": periods,
        "num_knots": N,
        "horizon_seconds": T,
        "iterations": solution.iterations,
        "solve_seconds": solution.solve_seconds,
        "build_seconds": transcription.build_seconds,
        "max_constraint_violation": solution.max_constraint_violation,
        "fonc_residual": solution.fonc_residual,
    }
    label = label or f"zeta_{zeta:g}_omega_r_{omega_r:g}_periods_{periods}"
    if answers is not None:
        answers[label] = solution
    return {**row, "answer_label": label, **refereed(problem, solution, f"ex22 {label}", warnings)}


def run(config: Ex22Config, out, *, progress=print) -> dict:
    """Every ``(zeta, omega_r)`` of the sweep and the relative errors against each closed form; writes
    ``ex22_xi.png`` and ``summary.json`` into ``out`` and returns the summary."""
    validate_config(config)
    check_output_folder(out)
    rows = []
    warnings: list[str] = []
    answers: dict = {}
    start = time.perf_counter()
    for zeta in config.zetas:
        for omega_r in config.omega_rs:
            label = f"zeta_{float(zeta):g}_omega_r_{float(omega_r):g}"
            row = solve_one(config, float(zeta), float(omega_r), label=label, warnings=warnings, answers=answers)
            for key in ("paper", "derived", "trapezoid"):
                row[f"relative_error_{key}"] = row["xi"] / row[f"xi_closed_form_{key}"] - 1.0
            rows.append(row)
            if progress:
                progress(
                    f"zeta={zeta:.2f} omega_r={omega_r:.2f}: xi={row['xi']:.5f} derived={row['xi_closed_form_derived']:.5f} "
                    f"(h-corrected {row['xi_closed_form_trapezoid']:.5f}) paper={row['xi_closed_form_paper']:.5f} "
                    f"[{row['solve_seconds']:.1f} s, {row['iterations']} it]"
                )
    horizon_rows = []
    for periods in config.horizon_periods or ():
        row = solve_one(
            config,
            float(max(config.zetas)),
            float(config.omega_rs[0]),
            periods,
            label=f"horizon_{int(periods)}",
            warnings=warnings,
            answers=answers,
        )
        row["relative_error_trapezoid"] = row["xi"] / row["xi_closed_form_trapezoid"] - 1.0
        horizon_rows.append(row)
        if progress:
            progress(
                f"horizon {periods} periods: xi={row['xi']:.5f}, relative error vs h-corrected "
                f"{row['relative_error_trapezoid']:.2e}"
            )
    worst = {key: max(abs(r[f"relative_error_{key}"]) for r in rows) for key in ("paper", "derived", "trapezoid")}
    # At the top level, the referee's entries of the least faithful answer of the sweep (largest relative
    # windowed drift); every row has its own.
    least = max(rows, key=lambda r: r["resim_windowed"]["rms_drift_relative"])
    shared = ("growth_rate", "feedback_ratio", "cost_scale", "output_scale", "interpolation", "lqr_input_weight")
    referee_keys = [key for key in least if key.startswith("resim_") or key in shared] + ["faithfulness_warning"]
    summary = {
        # no horizon check is written as an empty list of horizons, as before the config took None for it
        "config": {**asdict(config), "horizon_periods": list(config.horizon_periods or ())},
        "rows": rows,
        "horizon_rows": horizon_rows,
        "max_relative_error_paper": worst["paper"],
        "max_relative_error_derived": worst["derived"],
        "max_relative_error_trapezoid": worst["trapezoid"],
        "matches": "derived" if worst["derived"] < worst["paper"] else "paper",
        # the paper's first-order conditions at the transcription's answers (the worst of the sweep)
        "fonc_residual": max(r["fonc_residual"] for r in rows),
        "solve_seconds": sum(r["solve_seconds"] for r in rows),
        "wall_seconds": time.perf_counter() - start,
        **{key: least[key] for key in referee_keys},
        "referee_answer": least["answer_label"],
        "referee_answer_note": "the row with the largest relative windowed drift (rms_drift_relative)",
        "referee_warnings": warnings,
        # wall_seconds includes the referee, this much of it
        "referee_seconds": sum(r["referee_seconds"] for r in rows + horizon_rows),
        "solution_file": "solution.npz",
        "solution_labels": list(answers),
    }
    from workbench.plots.examples import plot_ex22

    with study_output_dir(out, "ex22") as folder:
        plot_ex22(summary["rows"], folder / "ex22_xi.png")
        save_answers(folder / "solution.npz", list(answers.values()), list(answers))
        write_json(folder / "summary.json", summary)
    return summary


def report(summary: dict, out) -> str:
    return (
        f"ex22: numbers match the {summary['matches']} closed form; max relative error derived "
        f"{summary['max_relative_error_derived']:.2e} (h-corrected {summary['max_relative_error_trapezoid']:.2e}), "
        f"paper {summary['max_relative_error_paper']:.2e} -> {out}"
    )


def main(argv: Sequence[str] | None = None) -> int:
    return study_main("studies.ex22", Ex22Config, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
