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

import argparse
from dataclasses import asdict, dataclass

import numpy as np

from workbench.errors import StudyError
from workbench.marionette import Marionette
from workbench.marionette_model import DEFAULT_MARIONETTE_SDF
from workbench.marionette_plot import plot_marionette_strip
from workbench.marionette_sim import handle_path, hanging_equilibrium, simulate_marionette, simulate_marionette_ivp
from workbench.meshcat_render import record_marionette_html
from workbench.study_output import study_output_dir, write_json

CAPTION = ("Marionette after Kingston & Egerstedt, 'Time and Output Warping of Control Systems', section 3.3: "
           "ten point masses, nine rods, four exponentially stiffening strings.")


@dataclass
class MarionetteSimConfig:
    """Settings of the run (SI units).

    ``p0`` (8,): string ends p1..p4 the puppet first hangs from; after ``hold_seconds`` they
    move as ``p0 + amplitude * (sin(2 pi frequency t + phase) - sin(phase))``.
    """

    sdf: str = str(DEFAULT_MARIONETTE_SDF)
    p0: tuple = (0.18, 0.55, -0.18, 0.55, 0.10, 0.22, -0.10, 0.22)
    amplitude: tuple = (0.03, 0.04, 0.03, 0.04, 0.03, 0.05, 0.03, 0.05)
    phase: tuple = (0.0, 0.0, 0.0, np.pi, 0.0, np.pi / 2, 0.0, 3 * np.pi / 2)
    frequency: float = 0.5  # Hz (below the ~0.7 Hz sideways pendulum mode, which would flip the puppet over)
    hold_seconds: float = 1.0
    duration: float = 6.0
    frame_dt: float = 1.0 / 30.0
    accuracy: float = 1e-8  # Drake integrator target accuracy
    energy_seconds: float = 2.0
    energy_kick: float = 0.5  # rad/s (and m/s) standard deviation of the initial velocities of the passive run
    seed: int = 4
    equilibrium_tol: float = 1e-8
    energy_tol: float = 1e-4
    strip_frames: int = 8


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

    with study_output_dir(out) as tmp:
        record_marionette_html(tmp / "marionette.html", show.times, show.q, show.p, caption=CAPTION, system=system)
        plot_marionette_strip(tmp / "marionette_frames.png", show.times, points, show.p.reshape(-1, 4, 2),
                              num_frames=config.strip_frames, title="marionette_sim: hanging, then the handles move")
        np.savez_compressed(tmp / "trajectory.npz", times=show.times, states=show.states)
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
            "config": {k: v for k, v in asdict(config).items()},
            "parameters": {
                "masses_kg": system.parameters.masses,
                "rods_m": system.parameters.rods,
                "rest_lengths_m": system.parameters.rest_lengths,
                "k1_J": system.parameters.k1,
                "k2_per_m2": system.parameters.k2,
                "mu": system.parameters.mu,
            },
        }
        write_json(tmp / "summary.json", summary)
    failed = [name for name, ok in summary["checks"].items() if not ok]
    if failed:
        raise StudyError(f"marionette_sim: checks failed: {', '.join(failed)} (see {out}/summary.json)")
    return summary


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/marionette_sim")
    parser.add_argument("--duration", type=float, default=MarionetteSimConfig.duration)
    args = parser.parse_args(argv)
    summary = run(MarionetteSimConfig(duration=args.duration), args.out)
    for key in ("equilibrium_residual", "energy_drift", "sim_seconds_per_second"):
        print(f"{key}: {summary[key]:.3g}")


if __name__ == "__main__":
    main()
