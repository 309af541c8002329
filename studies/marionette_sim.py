"""Study: the marionette hangs, then its handles move and it swings (paper section 3.3).

``python -m studies.marionette_sim --out results/marionette_sim`` writes

* ``marionette.html``: a self-contained meshcat animation (no server needed);
* ``marionette_frames.png``: a strip of frames of the same run;
* ``trajectory.npz``: ``times`` (N,), ``states`` (N, 30);
* ``summary.json``: ``equilibrium_residual`` (largest generalized force at the solved
  hanging equilibrium, N or N m), ``energy_drift`` (max |E(t) - E(0)| / |E(0)| over a
  passive run with ``mu = 0`` and fixed string ends, DOP853 at rtol 1e-11),
  ``sim_seconds_per_second`` (Drake ``Simulator`` on the swinging run), and the checks.
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass, field

import numpy as np

from workbench.errors import InputError, StudyError
from workbench.marionette.model import DEFAULT_MARIONETTE_SDF
from workbench.marionette.simulation import (
    handle_path,
    hanging_equilibrium,
    simulate_marionette,
    simulate_marionette_ivp,
)
from workbench.marionette.system import NUM_P, Marionette
from workbench.plots.marionette import plot_marionette_strip
from workbench.plots.meshcat_marionette import record_marionette_html
from workbench.study.cli import option, study_main, validate_config
from workbench.study.output import check_output_folder, study_output_dir, write_json

CAPTION = (
    "Marionette after Kingston & Egerstedt, 'Time and Output Warping of Control Systems', section 3.3: "
    "ten point masses, nine rods, four exponentially stiffening strings."
)


@dataclass
class MarionetteSimConfig:
    """Settings of the run (SI units).

    ``p0`` (8,): string ends p1..p4 the puppet first hangs from; after ``hold_seconds`` they
    move as ``p0 + amplitude * (sin(2 pi frequency t + phase) - sin(phase))`` until ``duration``,
    so ``duration`` must exceed ``hold_seconds`` (else the handles never move: nothing swings).
    """

    sdf: str = field(default=str(DEFAULT_MARIONETTE_SDF), metadata=option("the marionette's SDF model file"))
    p0: tuple[float, ...] = field(
        default=(0.18, 0.55, -0.18, 0.55, 0.10, 0.22, -0.10, 0.22),
        metadata=option("string ends the puppet first hangs from: 8 numbers p1x p1z ... p4x p4z", unit="m"),
    )
    amplitude: tuple[float, ...] = field(
        default=(0.03, 0.04, 0.03, 0.04, 0.03, 0.05, 0.03, 0.05),
        metadata=option("amplitudes of the handles' sinusoids: 8 numbers (or one for all)", unit="m"),
    )
    phase: tuple[float, ...] = field(
        default=(0.0, 0.0, 0.0, np.pi, 0.0, np.pi / 2, 0.0, 3 * np.pi / 2),
        metadata=option("phases of the handles' sinusoids: 8 numbers (or one for all)", unit="rad"),
    )
    # below the ~0.7 Hz sideways pendulum mode, which would flip the puppet over
    frequency: float = field(default=0.5, metadata=option("frequency of the handles' sinusoids", unit="Hz", above=0.0))
    hold_seconds: float = field(
        default=1.0, metadata=option("time the puppet hangs still before the handles move", unit="s", above=0.0)
    )
    duration: float = field(
        default=6.0, metadata=option("length of the run, hold included (> --hold-seconds)", unit="s", above=0.0)
    )
    frame_dt: float = field(default=1.0 / 30.0, metadata=option("time between frames", unit="s", above=0.0))
    accuracy: float = field(default=1e-8, metadata=option("Drake integrator target accuracy", above=0.0, below=1.0))
    energy_seconds: float = field(
        default=2.0, metadata=option("length of the passive, undamped energy run", unit="s", above=0.0)
    )
    energy_kick: float = field(
        default=0.5,
        metadata=option("standard deviation of the passive run's initial velocities", unit="rad/s, m/s", minimum=0.0),
    )
    seed: int = field(default=4, metadata=option("seed of the passive run's initial velocities", minimum=0))
    equilibrium_tol: float = field(
        default=1e-8,
        metadata=option("largest generalized force accepted at the hanging equilibrium", unit="N, N m", above=0.0),
    )
    energy_tol: float = field(
        default=1e-4, metadata=option("largest relative energy drift the check accepts", above=0.0)
    )
    strip_frames: int = field(default=8, metadata=option("frames in marionette_frames.png", minimum=1))

    @classmethod
    def quick(cls) -> MarionetteSimConfig:
        """1 s: half a second hanging, half a second swinging; a 0.5 s energy run (the slow part: DOP853)."""
        return cls(duration=1.0, hold_seconds=0.5, energy_seconds=0.5)

    def check(self) -> None:
        if len(self.p0) != NUM_P:
            raise InputError(f"--p0 must be {NUM_P} numbers (p1x p1z ... p4x p4z), got {len(self.p0)}")
        for name in ("amplitude", "phase"):
            if len(getattr(self, name)) not in (1, NUM_P):
                raise InputError(f"--{name} must be {NUM_P} numbers or one, got {len(getattr(self, name))}")
        if not self.duration > self.hold_seconds:
            raise InputError(
                f"--duration ({self.duration:g} s) must exceed --hold-seconds ({self.hold_seconds:g} s): "
                "the handles move only after the hold"
            )
        for name in ("duration", "energy_seconds"):
            if self.frame_dt > getattr(self, name):
                raise InputError(
                    f"--frame-dt ({self.frame_dt:g} s) must not exceed --{name.replace('_', '-')} "
                    f"({getattr(self, name):g} s)"
                )


def _paths(config: MarionetteSimConfig):
    p0 = np.asarray(config.p0, float)
    p_move, u_move = handle_path(p0, config.amplitude, config.frequency, config.phase)
    hold = config.hold_seconds

    def p(t):
        return p0 if t < hold else p_move(t - hold)

    def u(t):
        return np.zeros(8) if t < hold else u_move(t - hold)

    return p, u


def run(config: MarionetteSimConfig, out) -> dict:
    """Hang, check energy, swing; write the HTML, the strip, ``trajectory.npz`` and ``summary.json`` into ``out``.

    Raises :class:`StudyError` after writing when a check fails (e.g. the puppet did not swing).
    """
    validate_config(config)
    check_output_folder(out)
    system = Marionette(config.sdf)
    p0 = np.asarray(config.p0, float)
    equilibrium = hanging_equilibrium(system, p0, tol=config.equilibrium_tol)

    # passive, undamped run: energy must be conserved
    undamped = Marionette(parameters=system.parameters.replace(mu=0.0))
    rng = np.random.default_rng(config.seed)
    x_kick = equilibrium.state.copy()
    x_kick[11:22] = rng.normal(size=11) * config.energy_kick
    passive = simulate_marionette_ivp(undamped, x_kick, lambda t: np.zeros(8), config.energy_seconds, config.frame_dt)
    energies = np.array([undamped.energy(x) for x in passive.states])
    energy_drift = float(np.max(np.abs(energies - energies[0])) / abs(energies[0]))

    # the show: hang, then swing, in the Drake Diagram
    p_of_t, u_of_t = _paths(config)
    show = simulate_marionette(system, equilibrium.state, u_of_t, config.duration, config.frame_dt, config.accuracy)
    handle_error = float(max(np.abs(show.p[i] - p_of_t(t)).max() for i, t in enumerate(show.times)))
    points = np.stack([system.points(q) for q in show.q])
    sway = float(np.ptp(points[:, 5, 0]))  # pelvis sideways travel, m
    still = float(np.abs(points[show.times < config.hold_seconds] - points[0]).max())

    summary = {
        "equilibrium_residual": equilibrium.residual,
        "equilibrium_min_stiffness": equilibrium.min_stiffness,
        "equilibrium_q": equilibrium.q,
        "energy_drift": energy_drift,
        "energy_initial_J": energies[0],
        "sim_seconds_per_second": show.sim_seconds_per_second,
        "sim_wall_seconds": show.wall_seconds,
        "passive_sim_seconds_per_second": passive.sim_seconds_per_second,
        "handle_tracking_error_m": handle_error,
        "pelvis_sway_m": sway,
        "motion_during_hold_m": still,
        "checks": {
            "equilibrium_residual <= tol": equilibrium.residual <= config.equilibrium_tol,
            "energy_drift <= tol": energy_drift <= config.energy_tol,
            "stable equilibrium (min stiffness > 0)": equilibrium.min_stiffness > 0,
            "swings (pelvis sway > 1 cm)": sway > 0.01,
        },
        "config": asdict(config),
        "parameters": {
            "masses_kg": system.parameters.masses,
            "rods_m": system.parameters.rods,
            "rest_lengths_m": system.parameters.rest_lengths,
            "k1_J": system.parameters.k1,
            "k2_per_m2": system.parameters.k2,
            "mu": system.parameters.mu,
        },
    }
    with study_output_dir(out, "marionette_sim") as folder:
        record_marionette_html(folder / "marionette.html", show.times, show.q, show.p, caption=CAPTION, system=system)
        plot_marionette_strip(
            folder / "marionette_frames.png",
            show.times,
            points,
            show.p.reshape(-1, 4, 2),
            num_frames=config.strip_frames,
            title="marionette_sim: hanging, then the handles move",
        )
        np.savez_compressed(folder / "trajectory.npz", times=show.times, states=show.states)
        write_json(folder / "summary.json", summary)
    failed = [name for name, ok in summary["checks"].items() if not ok]
    if failed:
        raise StudyError(f"checks failed: {', '.join(failed)} (see {out}/summary.json)")
    return summary


def report(summary: dict, out) -> str:
    return (
        f"marionette_sim: equilibrium residual {summary['equilibrium_residual']:.3g}, energy drift "
        f"{summary['energy_drift']:.3g}, pelvis sway {summary['pelvis_sway_m']:.3g} m, "
        f"{summary['sim_seconds_per_second']:.3g} sim s per s -> {out}"
    )


def main(argv=None) -> int:
    return study_main("studies.marionette_sim", MarionetteSimConfig, run, argv, report=report, description=__doc__)


if __name__ == "__main__":
    sys.exit(main())
