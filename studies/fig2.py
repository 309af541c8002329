"""Study: the paper's Fig. 2, a Van der Pol oscillator's output tracked by a driven pendulum (section 3.2).

``python -m studies.fig2 --out results/fig2`` solves three warped tracking problems,
each one Drake ``MathematicalProgram`` (:class:`~workbench.optim.transcription.Transcription`):

1. **no warp**: linear time warp pinned to the identity by the equality constraint
   ``xi = 1`` added to the program, no output warp;
2. **time warp**: linear time warp ``w(tau) = xi tau`` (9) free, with ``R_v (xi - 1)^2``;
3. **time and output warp**: the same plus a piecewise-affine output warp (47) on the
   2-D output plane (Kuhn triangulation of the reference's box), regularised by the
   spring energy (48), all optimised jointly.

Each program warm-starts from the previous solution, which is feasible for it at the
same cost (``xi = 1`` is a time warp; the identity output warp has zero spring
energy), so each kind of warping can only lower the cost.

Writes ``summary.json`` (the costs ``cost_no_warp``, ``cost_time_warp``,
``cost_time_and_output_warp``, ``bijective`` and the bijectivity report, ``xi``,
solve seconds, the cost terms), ``fig2_signals.png`` (the signals before and after
warping), ``fig2_plane.png`` (the warped grid over the reference plane, as in Fig. 2
right), ``solutions.npz`` (the signals of the figures) and ``solution.npz`` (the three answers as data,
:func:`~workbench.referee.report.save_answers`).  Each answer is re-simulated by the referee
(:mod:`workbench.referee.report`, docs/referee.md): ``resim_*``, ``growth_rate``, ``feedback_ratio`` under
``solutions.NAME``, the time-and-output-warp answer's also at the top level, a warning line on stderr
for an answer that misses the bars.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from workbench.errors import InputError, SolverError, StudyError
from workbench.optim.costate import fonc_residual
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import InitialGuess, TrackingSolution
from workbench.optim.transcription import Transcription
from workbench.referee.report import refereed, save_answers
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json
from workbench.systems.examples import DrivenPendulum, VanDerPol
from workbench.warps.piecewise_affine import PiecewiseAffineWarp
from workbench.warps.time import LinearWarp

__all__ = ["Fig2Config", "run", "main", "report", "van_der_pol_reference", "COMMON_TERMS"]

#: The cost terms every one of the three programs has (the output-warp regulariser is
#: reported separately; it is 0 for the first two).
COMMON_TERMS = ("tracking", "effort", "time_warp")


@dataclass
class Fig2Config:
    """Settings of the study (SI units; the reference is dimensionless, read as rad and rad/s).

    Reference: Van der Pol (``x1' = x2``, ``x2' = mu (1 - x1^2) x2 - x1``, ``u = 0``) from
    ``vdp_x0`` for ``duration`` seconds, sampled at ``reference_samples`` points: the
    transient spirals out from near the origin onto the limit cycle (period ~6.7 s at mu = 1).

    System: the driven pendulum ``theta'' = -(g/l) sin theta - b theta' + u/(m l^2)``,
    output ``(theta, theta')``, started at the reference's initial output.  ``length``
    2.4525 m gives a small-angle natural frequency ``sqrt(g/l) = 2 rad/s``, twice the
    Van der Pol's ``1 rad/s``, so time warping has something to do.

    Cost (5)/(34): ``Q`` on the output error, ``R_u`` per (N m)^2 s, ``R_v`` per s;
    ``xi`` bounded to ``[v_min, v_max]``.  Output warp: ``cells`` x ``cells`` Kuhn grid on
    the reference box grown by ``margin``, spring weight ``spring_weight`` (48), no
    per-simplex (37) term (that term is ``p^p = 4`` per simplex at the identity, which
    would put a constant offset into the cost comparison).
    """

    mu: float = field(default=1.0, metadata=option("Van der Pol damping parameter mu", minimum=0.0))
    vdp_x0: tuple[float, ...] = field(
        default=(0.5, 0.0), metadata=option("Van der Pol initial state: two numbers x1 x2")
    )
    duration: float = field(default=12.0, metadata=option("length of the reference", unit="s", above=0.0))
    reference_samples: int = field(default=601, metadata=option("samples of the reference", minimum=2))
    length: float = field(default=2.4525, metadata=option("pendulum length", unit="m", above=0.0))
    mass: float = field(default=1.0, metadata=option("pendulum mass", unit="kg", above=0.0))
    damping: float = field(default=0.1, metadata=option("pendulum damping b", unit="1/s", minimum=0.0))
    gravity: float = field(default=9.81, metadata=option("gravity", unit="m/s^2", minimum=0.0))
    Q: float = field(default=1.0, metadata=option("weight of the output error", minimum=0.0))
    R_u: float = field(default=1e-2, metadata=option("weight of the input effort", minimum=0.0))
    R_v: float = field(default=1.0, metadata=option("weight of the time-warp rate (xi - 1)^2", minimum=0.0))
    # The no-warp program pins xi = 1, so 1 must lie in [v_min, v_max] (check()).
    v_min: float = field(default=0.2, metadata=option("lower bound of the time-warp rate xi", above=0.0))
    v_max: float = field(default=5.0, metadata=option("upper bound of the time-warp rate xi", above=0.0))
    # TrackingProblem needs at least 3 knots.
    knots: int = field(default=121, metadata=option("knots of the transcription", minimum=3))
    cells: int = field(default=4, metadata=option("cells per axis of the output warp's grid", minimum=1))
    margin: float = field(
        default=0.1,
        metadata=option("growth of the reference's box on each side, as a fraction of its extent", minimum=0.0),
    )
    spring_weight: float = field(default=5.0, metadata=option("weight of the spring energy (48)", minimum=0.0))
    solver: str = field(
        default="snopt", metadata=option("the solver of the three programs", choices=("snopt", "ipopt"))
    )
    max_iterations: int = field(default=3000, metadata=option("solver iterations per program", minimum=1))
    tolerance: float = field(default=1e-6, metadata=option("optimality tolerance of the solver", above=0.0))
    #: a cost must drop by at least this (relative) to count as "lowered": well above the
    #: solver's 1e-6 optimality tolerance, so a tie is never read as an improvement.
    min_relative_decrease: float = field(
        default=1e-3,
        metadata=option("relative drop of the cost that counts as lowered, in the checks", minimum=0.0, below=1.0),
    )

    @classmethod
    def quick(cls) -> Fig2Config:
        """Fewer knots (a test-sized run, a few seconds)."""
        return cls(knots=61)

    def check(self) -> None:
        if len(self.vdp_x0) != 2:
            raise InputError(f"--vdp-x0 must be two numbers (x1 x2), got {len(self.vdp_x0)}")
        if self.v_min >= self.v_max:
            raise InputError(f"--v-min ({self.v_min:g}) must be below --v-max ({self.v_max:g})")
        if not self.v_min <= 1.0 <= self.v_max:
            raise InputError(
                f"--v-min ({self.v_min:g}) and --v-max ({self.v_max:g}) must bracket 1: the no-warp program pins xi = 1"
            )


def van_der_pol_reference(config: Fig2Config) -> Reference:
    """The unforced Van der Pol output ``(x1, x2)`` on ``reference_samples`` times of ``[0, duration]``."""
    vdp = VanDerPol(mu=config.mu)
    times = np.linspace(0.0, config.duration, config.reference_samples)
    zero = np.zeros(1)
    sol = solve_ivp(
        lambda t, x: vdp.f(x, zero, t),
        (0.0, config.duration),
        np.asarray(config.vdp_x0, float),
        t_eval=times,
        rtol=1e-10,
        atol=1e-12,
        method="DOP853",
    )
    if not sol.success:
        raise SolverError(f"Van der Pol simulation failed: {sol.message}")
    return Reference(times=times, values=sol.y.T, name=f"Van der Pol (mu = {config.mu})")


def _check(name: str, solution: TrackingSolution) -> TrackingSolution:
    if not solution.success:
        raise SolverError(f"the {name} problem did not solve: {solution.solver} {solution.status}: {solution.message}")
    return solution


def _common_cost(solution: TrackingSolution) -> float:
    return float(sum(solution.cost_terms[k] for k in COMMON_TERMS))


def _record(solution: TrackingSolution) -> dict:
    record = solution.summary()
    record["xi"] = float(solution.theta[0])
    record["cost_without_output_regulariser"] = _common_cost(solution)
    return record


def run(config: Fig2Config, out) -> dict:
    """Solve the three programs; write ``summary.json``, the figures and ``solutions.npz`` into ``out``.

    Raises :class:`StudyError` after writing when a check fails (a warping that does not lower the
    cost, a folded output warp).
    """
    validate_config(config)
    check_output_folder(out)
    reference = van_der_pol_reference(config)
    pendulum = DrivenPendulum(length=config.length, mass=config.mass, damping=config.damping, gravity=config.gravity)
    x0 = reference.values[0].copy()

    def problem(output_warp=None) -> TrackingProblem:
        return TrackingProblem(
            system=pendulum,
            reference=reference,
            x0=x0,
            Q=config.Q,
            R_u=config.R_u,
            R_v=config.R_v,
            time_warp=LinearWarp(),
            output_warp=output_warp,
            num_knots=config.knots,
            v_min=config.v_min,
            v_max=config.v_max,
        )

    options = dict(solver=config.solver, max_iterations=config.max_iterations, tolerance=config.tolerance)

    # 1. No warp: xi = 1 exactly, by an equality constraint on the program's only time-warp parameter.
    plain = problem()
    fixed = Transcription(plain)
    fixed.prog.AddBoundingBoxConstraint(1.0, 1.0, fixed.theta)
    no_warp = _check("no-warp", fixed.solve(**options))

    # 2. Time warp only, warm-started at the no-warp solution.
    time_only = _check(
        "time-warp",
        Transcription(problem()).solve(InitialGuess(x=no_warp.x, u=no_warp.u, theta=no_warp.theta), **options),
    )

    # 3. Time and output warp, jointly, warm-started at the time-warp solution and the identity warp.
    warp = PiecewiseAffineWarp.covering(
        reference.values, config.cells, config.margin, spring_weight=config.spring_weight
    )
    joint_transcription = Transcription(problem(warp))
    joint = _check(
        "time-and-output-warp",
        joint_transcription.solve(
            InitialGuess(x=time_only.x, u=time_only.u, theta=time_only.theta, c=warp.initial_parameters()), **options
        ),
    )
    bijectivity = warp.bijectivity(joint.c)
    joint.fonc_residual = float(fonc_residual(joint_transcription.problem, joint))

    costs = {"no_warp": no_warp.cost, "time_warp": time_only.cost, "time_and_output_warp": joint.cost}
    lowered = 1.0 - config.min_relative_decrease
    checks = {
        "time warp lowers the cost": costs["time_warp"] <= lowered * costs["no_warp"],
        "output warp lowers the cost further (regulariser included)": costs["time_and_output_warp"]
        <= lowered * costs["time_warp"],
        "output warp stays bijective": bool(bijectivity.bijective),
    }
    # The referee (issue 15): each answer re-simulated (DOP853) open loop, in 0.5 s windows, under a TVLQR.
    warnings: list[str] = []
    answers = {"no_warp": no_warp, "time_warp": time_only, "time_and_output_warp": joint}
    problems = {"no_warp": plain, "time_warp": plain, "time_and_output_warp": joint_transcription.problem}
    referee = {name: refereed(problems[name], answer, f"fig2 {name}", warnings) for name, answer in answers.items()}
    summary = {
        "cost_no_warp": costs["no_warp"],
        "cost_time_warp": costs["time_warp"],
        "cost_time_and_output_warp": costs["time_and_output_warp"],
        "cost_note": (
            "each cost is its program's objective, trapezoid quadrature of (34): tracking + effort "
            "+ R_v (xi - 1)^2 T + output-warp regulariser (spring energy (48), 0 for the first two "
            "programs and at the identity warp); 'cost_without_output_regulariser' drops the last"
        ),
        "bijective": bool(bijectivity.bijective),
        "bijectivity": bijectivity.as_dict(),
        "fonc_residual": joint.fonc_residual,
        "xi_no_warp": float(no_warp.theta[0]),
        "xi_time_warp": float(time_only.theta[0]),
        "xi_time_and_output_warp": float(joint.theta[0]),
        "solve_seconds": {
            "no_warp": no_warp.solve_seconds,
            "time_warp": time_only.solve_seconds,
            "time_and_output_warp": joint.solve_seconds,
        },
        "solutions": {
            "no_warp": {**_record(no_warp), **referee["no_warp"]},
            "time_warp": {**_record(time_only), **referee["time_warp"]},
            "time_and_output_warp": {**_record(joint), **referee["time_and_output_warp"]},
        },
        "output_warp": {
            "cells_per_axis": config.cells,
            "num_parameters": warp.num_parameters,
            "box_lower": warp.triangulation.lower,
            "box_upper": warp.triangulation.upper,
            "max_vertex_displacement": float(np.abs(joint.c - warp.initial_parameters()).max()),
        },
        "checks": checks,
        "config": asdict(config),
        **referee["time_and_output_warp"],
        "referee_answer": "time_and_output_warp",
        "referee_warnings": warnings,
        "solution_file": "solution.npz",
        "solution_labels": list(answers),
    }

    from workbench.plots.output_warp_studies import plot_fig2_plane, plot_fig2_signals  # matplotlib only when writing

    with study_output_dir(out, "fig2") as folder:
        plot_fig2_signals(folder / "fig2_signals.png", reference, no_warp, time_only, joint)
        plot_fig2_plane(folder / "fig2_plane.png", warp, joint, no_warp, joint_transcription.r_bar)
        np.savez_compressed(
            folder / "solutions.npz",
            tau=joint.tau,
            r_bar=joint_transcription.r_bar,
            y_no_warp=no_warp.y,
            y_time_warp=time_only.y,
            y_time_and_output_warp=joint.y,
            target_time_and_output_warp=joint.target,
            w_time_warp=time_only.w,
            w_time_and_output_warp=joint.w,
            u_no_warp=no_warp.u,
            u_time_warp=time_only.u,
            u_time_and_output_warp=joint.u,
            c=joint.c,
        )
        save_answers(folder / "solution.npz", list(answers.values()), list(answers))
        write_json(folder / "summary.json", summary)
    failed = [name for name, ok in checks.items() if not ok]
    if failed:
        raise StudyError(f"checks failed: {', '.join(failed)} (see {out}/summary.json)")
    return summary


def report(summary: dict, out) -> str:
    return (
        f"fig2: cost no warp {summary['cost_no_warp']:.6g}, time warp {summary['cost_time_warp']:.6g}, "
        f"time and output warp {summary['cost_time_and_output_warp']:.6g}; "
        f"output warp {'bijective' if summary['bijective'] else 'NOT bijective'} -> {out}"
    )


def main(argv=None) -> int:
    return study_main("studies.fig2", Fig2Config, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
