"""Study: affine output-warp recovery (paper section 3.1): find a known map ``s_true(r) = M_true r + z_true``.

The system is the driven pendulum under a *known* constant torque ``u0`` (``u_min =
u_max = u0``) with the time warp pinned to the identity (``xi = 1``, an equality
constraint on the linear warp), so its output ``y`` is fixed by ``x0`` and the
dynamics: the only freedom left is the affine warp ``c = (M, z)`` (36).  The
reference is the pendulum's own output mapped by ``s_true^-1``::

    r_bar(tau) = M_true^-1 (y_ode(tau) - z_true),

with ``y_ode`` from an accurate ODE solve (DOP853, rtol 1e-11), so the warp that
makes the reference match the output is exactly ``s_true``.  With tiny ``alpha``,
``beta``, ``gamma`` (37) the program recovers ``(M_true, z_true)``; what is left is
the transcription's trapezoid error in ``y`` (O(h^2)), which ``knots`` controls.

A contrast run frees the input (``R_u`` small): then the pendulum can bend its output
towards a different, cheaper-to-regularise warp and the map is no longer identified
(reported as ``free_input_max_abs_M_error``, not checked).

``python -m studies.ex31 --out results/ex31 [--knots N] [--quick]`` writes ``summary.json``
(``max_abs_M_error``, ``max_abs_z_error``, the recovered and true ``M``, ``z``, the
discretisation error of ``y``), ``ex31_recovery.png`` and ``solution.npz`` (the answers as data).  The
answer (and the contrast's) is re-simulated by the referee (:mod:`workbench.referee.report`,
docs/referee.md): ``resim_*``, ``growth_rate``, ``feedback_ratio``; with the input pinned no feedback
acts, so the closed loop is the open loop.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from workbench.errors import InputError, SolverError, StudyError
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import InitialGuess, TrackingSolution
from workbench.optim.transcription import Transcription
from workbench.referee.report import refereed, save_answers
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json
from workbench.systems.examples import DrivenPendulum
from workbench.warps.affine import AffineWarp
from workbench.warps.time import LinearWarp

__all__ = ["Ex31Config", "run", "main", "report", "true_map", "pendulum_output"]


@dataclass
class Ex31Config:
    """Settings (SI units).

    System: ``DrivenPendulum(length, mass, damping)`` from ``x0`` (rad, rad/s) under the
    constant torque ``u0`` [N m] for ``duration`` s; ``length`` 4 m (natural frequency
    ~1.57 rad/s) keeps the trapezoid error of ``knots`` knots small.
    True map: rotation by ``angle`` rad, then axis scales ``scale`` (``M_true = R(angle)
    diag(scale)``), shift ``shift``.  Regulariser (37): ``alpha``, ``beta``, ``gamma``.

    ``knots`` >= 3 is what a transcription needs; the recovery meets the 1e-3 bar
    (``target_error``) only from about 300 knots (201 knots: 1.2e-3), below which the study
    writes its outputs and ends with "checks failed".
    """

    length: float = field(default=4.0, metadata=option("pendulum length", unit="m", above=0.0))
    mass: float = field(default=1.0, metadata=option("pendulum mass", unit="kg", above=0.0))
    damping: float = field(default=0.2, metadata=option("pendulum damping", unit="1/s", minimum=0.0))
    u0: float = field(default=0.5, metadata=option("the known constant torque", unit="N m"))
    x0: tuple[float, ...] = field(
        default=(1.0, 0.0), metadata=option("pendulum initial state: two numbers, angle [rad] and rate [rad/s]")
    )
    duration: float = field(default=6.0, metadata=option("length of the run", unit="s", above=0.0))
    angle: float = field(default=0.4, metadata=option("rotation of the true map M_true", unit="rad"))
    scale: tuple[float, ...] = field(
        default=(1.3, 0.8), metadata=option("axis scales of the true map M_true: two non-zero numbers")
    )
    shift: tuple[float, ...] = field(default=(0.3, -0.5), metadata=option("shift z_true of the true map: two numbers"))
    alpha: float = field(default=1e-8, metadata=option("weight alpha of the regulariser (37)", minimum=0.0))
    beta: float = field(default=1e-8, metadata=option("weight beta of the regulariser (37)", minimum=0.0))
    gamma: float = field(default=1e-8, metadata=option("weight gamma of the regulariser (37)", minimum=0.0))
    knots: int = field(
        default=801, metadata=option("knots of the fixed-input transcription", minimum=3, aliases=("--num-knots",))
    )
    solver: str = field(default="snopt", metadata=option("the solver of both programs", choices=("snopt", "ipopt")))
    tolerance: float = field(default=1e-10, metadata=option("optimality tolerance of the fixed-input solve", above=0.0))
    max_iterations: int = field(default=3000, metadata=option("solver iterations per program", minimum=1))
    #: the issue's bar for both errors
    target_error: float = field(default=1e-3, metadata=option("largest error of M and z the checks accept", above=0.0))
    contrast_R_u: float = field(
        default=1e-4, metadata=option("input weight of the free-input contrast run", minimum=0.0)
    )
    contrast: bool = field(default=True, metadata=option("run the free-input contrast"))
    #: the free-input problem is nearly degenerate (that is the point), so it gets a
    #: coarser grid and SNOPT's default-sized tolerance; ~15 s
    contrast_knots: int = field(default=201, metadata=option("knots of the free-input contrast run", minimum=3))
    contrast_tolerance: float = field(
        default=1e-6, metadata=option("optimality tolerance of the free-input contrast run", above=0.0)
    )

    @classmethod
    def quick(cls) -> Ex31Config:
        """401 knots (trapezoid error ~3e-4, still under the bar), no contrast run."""
        return cls(knots=401, contrast=False)

    def check(self) -> None:
        for name in ("x0", "scale", "shift"):
            if len(getattr(self, name)) != 2:
                raise InputError(f"--{name} must be two numbers, got {len(getattr(self, name))}")
        if 0.0 in self.scale:
            raise InputError(f"--scale must be non-zero (M_true must be invertible), got {_numbers(self.scale)}")


def _numbers(values) -> str:
    return " ".join(f"{v:g}" for v in values)


def true_map(config: Ex31Config):
    """``(M_true (2, 2), z_true (2,))``."""
    a = config.angle
    rotation = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return rotation @ np.diag(np.asarray(config.scale, float)), np.asarray(config.shift, float)


def pendulum_output(config: Ex31Config, times: np.ndarray) -> np.ndarray:
    """(N, 2) ``y = (theta, theta')`` of the pendulum under ``u0``, accurate to ~1e-10."""
    pendulum = DrivenPendulum(length=config.length, mass=config.mass, damping=config.damping)
    u = np.array([config.u0])
    sol = solve_ivp(
        lambda t, x: pendulum.f(x, u, t),
        (0.0, times[-1]),
        np.asarray(config.x0, float),
        t_eval=times,
        rtol=1e-11,
        atol=1e-12,
        method="DOP853",
    )
    if not sol.success:
        raise SolverError(f"pendulum simulation failed: {sol.message}")
    return sol.y.T


def _reference(config: Ex31Config, num_knots: int) -> Reference:
    """``r_bar = M_true^-1 (y_ode - z_true)`` sampled on ``num_knots`` uniform times."""
    M_true, z_true = true_map(config)
    tau = np.linspace(0.0, config.duration, num_knots)
    r_bar = np.linalg.solve(M_true, (pendulum_output(config, tau) - z_true).T).T
    return Reference(times=tau, values=r_bar, name="M_true^-1 (pendulum output - z_true)")


def _solve(
    config: Ex31Config, reference: Reference, warp: AffineWarp, fixed_input: bool
) -> tuple[TrackingProblem, TrackingSolution]:
    pendulum = DrivenPendulum(length=config.length, mass=config.mass, damping=config.damping)
    u0 = np.array([config.u0])
    problem = TrackingProblem(
        system=pendulum,
        reference=reference,
        x0=np.asarray(config.x0, float),
        Q=1.0,
        R_u=0.0 if fixed_input else config.contrast_R_u,
        R_v=0.0,
        time_warp=LinearWarp(),
        output_warp=warp,
        num_knots=reference.times.size,
        v_min=0.5,
        v_max=2.0,
        u_min=u0 if fixed_input else None,
        u_max=u0 if fixed_input else None,
    )
    transcription = Transcription(problem)
    transcription.prog.AddBoundingBoxConstraint(1.0, 1.0, transcription.theta)  # w(tau) = tau
    guess = InitialGuess(u=np.full((reference.times.size, 1), config.u0))
    tolerance = config.tolerance if fixed_input else config.contrast_tolerance
    solution = transcription.solve(
        guess, solver=config.solver, tolerance=tolerance, max_iterations=config.max_iterations
    )
    # SNOPT may stop at "requested accuracy could not be achieved" (info 3) at a 1e-10
    # tolerance; Drake counts that a success, and the errors below are the real test.
    if not solution.success:
        name = "fixed-input" if fixed_input else "free-input"
        raise SolverError(f"the {name} problem did not solve: {solution.solver} {solution.status}: {solution.message}")
    return problem, solution


def run(config: Ex31Config, out) -> dict:
    """Recover the map (and run the contrast); write ``summary.json`` and ``ex31_recovery.png`` into ``out``.

    Raises :class:`StudyError` after writing when a check fails (an error above ``target_error``).
    """
    validate_config(config)
    check_output_folder(out)
    M_true, z_true = true_map(config)
    reference = _reference(config, config.knots)
    r_bar = reference.values
    y_ode = pendulum_output(config, reference.times)
    warp = AffineWarp(2, alpha=config.alpha, beta=config.beta, gamma=config.gamma)

    problem, solution = _solve(config, reference, warp, fixed_input=True)
    # The referee (issue 15): the answer re-simulated (DOP853).  The input is pinned to u0, so no feedback
    # acts: the closed loop is the open loop, the perturbed one the pendulum's free response to its start.
    warnings: list[str] = []
    referee = refereed(problem, solution, "ex31 fixed input", warnings)
    answers, labels = [solution], ["fixed_input"]
    M, z = warp.split(solution.c)
    errors = {
        "max_abs_M_error": float(np.abs(M - M_true).max()),
        "max_abs_z_error": float(np.abs(z - z_true).max()),
        # the part the warp cannot remove: the transcription's y against the ODE's
        "max_abs_y_discretisation_error": float(np.abs(solution.y - y_ode).max()),
    }
    contrast = None
    if config.contrast:
        free_problem, free = _solve(config, _reference(config, config.contrast_knots), warp, fixed_input=False)
        answers.append(free)
        labels.append("free_input")
        M_free, z_free = warp.split(free.c)
        contrast = {
            "free_input_max_abs_M_error": float(np.abs(M_free - M_true).max()),
            "free_input_max_abs_z_error": float(np.abs(z_free - z_true).max()),
            "free_input_M": M_free,
            "free_input_z": z_free,
            "free_input_cost_terms": free.cost_terms,
            "R_u": config.contrast_R_u,
            "free_input_max_abs_u_minus_u0": float(np.abs(free.u - config.u0).max()),
            "num_knots": config.contrast_knots,
            **refereed(free_problem, free, "ex31 free input", warnings),
        }
    checks = {
        f"max_abs_M_error <= {config.target_error}": errors["max_abs_M_error"] <= config.target_error,
        f"max_abs_z_error <= {config.target_error}": errors["max_abs_z_error"] <= config.target_error,
        "recovered warp is bijective": warp.is_bijective(solution.c),
    }
    summary = {
        **errors,
        "M": M,
        "z": z,
        "M_true": M_true,
        "z_true": z_true,
        "bijectivity": warp.bijectivity(solution.c).as_dict(),
        "solution": solution.summary(),
        "contrast_free_input": contrast,
        "checks": checks,
        "config": asdict(config),
        **referee,
        "referee_answer": "fixed_input",
        "referee_warnings": warnings,
        "solution_file": "solution.npz",
        "solution_labels": labels,
    }

    from workbench.plots.output_warp_studies import plot_recovered_affine  # matplotlib only when writing

    with study_output_dir(out, "ex31") as folder:
        plot_recovered_affine(
            folder / "ex31_recovery.png",
            r_bar,
            solution.y,
            M,
            z,
            M_true,
            z_true,
            title=(
                f"ex31: affine recovery, max |M - M_true| = {errors['max_abs_M_error']:.1e}, "
                f"max |z - z_true| = {errors['max_abs_z_error']:.1e} ({config.knots} knots)"
            ),
        )
        save_answers(folder / "solution.npz", answers, labels)
        write_json(folder / "summary.json", summary)
    failed = [name for name, ok in checks.items() if not ok]
    if failed:
        raise StudyError(f"checks failed: {', '.join(failed)} (see {out}/summary.json)")
    return summary


def report(summary: dict, out) -> str:
    line = (
        f"ex31: max |M - M_true| {summary['max_abs_M_error']:.3g}, max |z - z_true| "
        f"{summary['max_abs_z_error']:.3g}, y discretisation error {summary['max_abs_y_discretisation_error']:.3g}"
    )
    if summary["contrast_free_input"]:
        line += f"; free input: max |M - M_true| {summary['contrast_free_input']['free_input_max_abs_M_error']:.3g}"
    return f"{line} -> {out}"


def main(argv=None) -> int:
    return study_main("studies.ex31", Ex31Config, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
