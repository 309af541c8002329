"""The puppet imitates a dancer (paper section 3.3): the problem, its initial guesses, and the multi-start.

The marionette (:class:`~workbench.marionette.Marionette`, 30 states, 8 inputs, 20 outputs)
tracks the dancer's ten projected points with a nonparametric time warp and one affine
output warp of the plane shared by all ten points (six parameters, eqs. 36-37), jointly,
in one :class:`~workbench.transcription.Transcription`.

Before the affine warp, the dancer is brought to the puppet's size by a fixed similarity
(:func:`normalise_dancer`): scaled by the ratio of the figures' heights and shifted so that
its mean pelvis sits on the puppet's hanging pelvis.  The affine warp then starts at the
identity and (37) measures how far it had to move from that.

Initial guesses (Fig. 6): ``K`` random handle motions from a space of sinusoids
(:func:`sinusoid_inputs`, seeded), each with the identity warps; and one start whose time
warp comes from a DTW alignment of the reference against the puppet's own swing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from workbench.affine_warp import AffineWarp
from workbench.body_plan import NUM_POINTS, POINT_NAMES, ROOT
from workbench.errors import InputError
from workbench.marionette import Marionette, NUM_P, NUM_Q
from workbench.marionette_sim import hanging_equilibrium
from workbench.marker_trajectory import MarkerTrajectory
from workbench.problem import TrackingProblem
from workbench.reference import Reference
from workbench.rollout import simulate_on_knots
from workbench.solution import InitialGuess
from workbench.time_warps import NonparametricWarp

__all__ = [
    "PuppetWeights",
    "DEFAULT_HANDLES",
    "normalise_dancer",
    "build_puppet_problem",
    "sinusoid_inputs",
    "dtw_time_warp",
    "figure_height",
    "tracking_error",
    "REACH_TOLERANCE",
]

#: an answer whose points end, in RMS over knots and points, farther than this fraction of the puppet's
#: height from the output-warped dancer is reported as out of the puppet's reach.  The default study
#: ends at 0.15: its hands hang from their strings above its shoulders where the dancer's are lower.
REACH_TOLERANCE = 0.25

#: string-end positions (p1x, p1z, ..., p4x, p4z) [m] the puppet hangs from at rest:
#: p1 above the left hand, p2 above the right hand, p3/p4 above the knees.
DEFAULT_HANDLES = np.array([0.18, 0.55, -0.18, 0.55, 0.10, 0.22, -0.10, 0.22])


@dataclass
class PuppetWeights:
    """Weights of the puppet problem (eqs. 5, 34, 37), with the units that make each term a cost.

    Fields:
        Q: per output coordinate [1/(m^2 s)]: tracking of each point's x and z.
        R_u: per handle-velocity coordinate [s/m^2 per s].
        R_v: time-warp regularisation [1/s].
        alpha, beta, gamma: affine warp regulariser (37): conditioning, distance of M from I,
            and ``|z|^2`` [1/m^2].
    """

    Q: float = 10.0
    R_u: float = 0.02
    R_v: float = 0.5
    alpha: float = 1e-3
    # beta = gamma = 1 let the warp lift the whole dancer 0.22 m onto the puppet (cost 0.05) instead of
    # the puppet moving like her: RMS distance to the *unwarped* dancer 0.20 m; with these, 0.095 m
    # (measured on starts 0 and 1, 120 iterations), tracking the warped dancer as closely (0.07 m).
    beta: float = 5.0
    gamma: float = 20.0

    def check(self) -> None:
        for name, value in self.__dict__.items():
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"weight {name} must be finite and >= 0, got {value}")
        if self.Q <= 0:
            raise InputError("weight Q must be > 0")


def figure_height(points: np.ndarray) -> float:
    """Head height above the lower foot [m], median over frames; ``points`` (N, 10, 2)."""
    feet = np.minimum(points[:, 8, 1], points[:, 9, 1])
    return float(np.nanmedian(points[:, 0, 1] - feet))


def tracking_error(points: np.ndarray, target: np.ndarray, tau: np.ndarray, height: float) -> dict:
    """How far the puppet's points end from the (warped) dancer's: ``points``, ``target`` (N, 10, 2) [m].

    Returns ``rms`` (over knots and points) and ``max`` distances [m], the point and time [s] of the
    largest, ``relative_rms = rms / height`` and ``reachable = relative_rms <= REACH_TOLERANCE``.

    >>> tau = np.array([0.0, 1.0])
    >>> points = np.zeros((2, 10, 2)); target = np.zeros((2, 10, 2)); target[1, 0] = [0.3, 0.4]
    >>> e = tracking_error(points, target, tau, height=1.0)
    >>> round(e["max"], 12), e["worst_point"], e["worst_time"], round(e["rms"], 12)
    (0.5, 'head', 1.0, 0.111803398875)
    """
    distance = np.linalg.norm(np.asarray(points, float) - np.asarray(target, float), axis=2)  # (N, 10)
    k, i = np.unravel_index(int(np.argmax(distance)), distance.shape)
    rms = float(np.sqrt(np.mean(distance**2)))
    return {"rms": rms, "max": float(distance[k, i]), "worst_point": POINT_NAMES[i], "worst_time": float(tau[k]),
            "relative_rms": rms / height, "reachable": bool(rms / height <= REACH_TOLERANCE)}


def normalise_dancer(dancer: MarkerTrajectory, puppet_points: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Scale and shift the dancer to the puppet's size: returns ``(points (N, 10, 2), scale, shift (2,))``.

    ``puppet_points`` (10, 2) is the hanging puppet.  ``points = scale * dancer + shift``.
    """
    points = dancer.points
    if not np.all(np.isfinite(points)):
        frame = int(np.flatnonzero(~np.all(np.isfinite(points.reshape(len(points), -1)), axis=1))[0])
        raise InputError(f"{dancer.source}: frame {frame} has a missing or non-finite marker")
    scale = figure_height(puppet_points[None]) / figure_height(points)
    shift = puppet_points[ROOT] - scale * points[:, ROOT].mean(axis=0)
    return scale * points + shift, float(scale), shift


def sinusoid_inputs(tau: np.ndarray, rng: np.random.Generator, amplitude: float = 0.06,
                    frequencies=(0.2, 0.8)) -> np.ndarray:
    """A random handle-velocity trajectory ``u`` (N, 8) [m/s] from a space of sinusoids.

    Each handle coordinate moves as ``a sin(2 pi f tau + phi)`` with ``a ~ U(0, amplitude)``,
    ``f ~ U(frequencies)`` Hz and ``phi ~ U(0, 2 pi)``; its velocity is the derivative.
    """
    a = rng.uniform(0.0, amplitude, NUM_P) * np.array([1.0, 0.5] * 4)
    f = rng.uniform(*frequencies, NUM_P)
    phi = rng.uniform(0.0, 2 * np.pi, NUM_P)
    # Velocity of a sin(2 pi f tau + phi) - a sin(phi): the handle starts where it hangs.
    return (a * 2 * np.pi * f) * np.cos(2 * np.pi * f * tau[:, None] + phi)


def dtw_time_warp(reference: np.ndarray, motion: np.ndarray, tau: np.ndarray, v_min: float, v_max: float) -> np.ndarray:
    """``v`` (N,) from a DTW alignment (dtaidistance) of ``reference`` (N, p) against ``motion`` (N, p).

    The path pairs reference sample ``i`` with motion sample ``j(i)``; ``w(tau_i) = tau_{j(i)}``,
    smoothed and differentiated, clipped to ``[v_min, v_max]``.
    """
    from workbench.compare import Motion, dtw_path

    # dtw_path(a, b) pairs (index into b, index into a); a = the reference, b = the motion.
    path = dtw_path(Motion(tau, reference, "reference"), Motion(tau, motion, "motion"))
    counts = np.bincount(path[:, 1], minlength=len(tau))
    j_of_i = np.bincount(path[:, 1], weights=path[:, 0], minlength=len(tau)) / counts
    w = np.interp(j_of_i, np.arange(len(tau)), tau)
    kernel = np.ones(9) / 9
    w_smooth = np.convolve(np.pad(w, 4, mode="edge"), kernel, mode="valid")
    return np.clip(np.gradient(w_smooth, tau), v_min, v_max)


@dataclass
class PuppetSetup:
    """The problem plus what the study needs to draw it."""

    problem: TrackingProblem
    system: Marionette
    x0: np.ndarray
    dancer_points: np.ndarray  # (N_knots, 10, 2) normalised dancer on the knots
    scale: float
    shift: np.ndarray
    acknowledgement: Optional[str] = None
    source: str = "builtin"


def build_puppet_problem(dancer: MarkerTrajectory, seconds: float, knots: int,
                         weights: PuppetWeights = PuppetWeights(), v_min: float = 0.2, v_max: float = 5.0,
                         start_offset: float = 0.0, system: Optional[Marionette] = None,
                         F_max: float = 2000.0, u_max: float = 3.0) -> PuppetSetup:
    """The puppet problem on ``[0, seconds]`` of the dancer (from ``start_offset``) with ``knots`` knots."""
    weights.check()
    if not (np.isfinite(seconds) and seconds > 0):
        raise InputError(f"--seconds must be positive, got {seconds}")
    if knots < 10:
        raise InputError(f"--knots must be at least 10 for a {seconds} s span, got {knots}")
    available = dancer.duration - start_offset
    if seconds > available + 1e-9:
        raise InputError(f"{dancer.source}: the clip has {available:.2f} s from {start_offset} s, "
                         f"shorter than the {seconds} s asked for")
    system = system or Marionette()
    equilibrium = hanging_equilibrium(system, DEFAULT_HANDLES)
    x0 = equilibrium.state
    puppet_points = system.points(equilibrium.q).reshape(NUM_POINTS, 2)
    tau = np.linspace(0.0, seconds, knots)
    window = dancer.resample(dancer.times[0] + start_offset + tau)
    points, scale, shift = normalise_dancer(window, puppet_points)
    reference = Reference(tau, points.reshape(knots, 2 * NUM_POINTS), name=f"dancer ({dancer.source})")
    warp = AffineWarp(2, NUM_POINTS, alpha=weights.alpha, beta=weights.beta, gamma=weights.gamma)
    # Bounds that no dance needs but that keep trial points sane: the strings stiffen exponentially,
    # so an unbounded step can stretch one by centimetres and overflow the cost.  The handles may
    # move 0.6 m from rest (0.4 m held them at the bound in the 6 s default, measured).
    x_min = np.concatenate([x0[:2] - 0.5, -np.pi * np.ones(NUM_Q - 2), -60 * np.ones(NUM_Q), DEFAULT_HANDLES - 0.6])
    x_max = np.concatenate([x0[:2] + 0.5, np.pi * np.ones(NUM_Q - 2), 60 * np.ones(NUM_Q), DEFAULT_HANDLES + 0.6])
    problem = TrackingProblem(
        system, reference, x0=x0, Q=weights.Q, R_u=weights.R_u, R_v=weights.R_v,
        time_warp=NonparametricWarp(), output_warp=warp, num_knots=knots, v_min=v_min, v_max=v_max,
        x_min=x_min, x_max=x_max, F_max=F_max, u_min=-u_max, u_max=u_max,
        # M within [-3, 3] entrywise and |z| <= 0.5 m: generous for a dance, and it keeps (37) finite.
        c_min=np.array([-3.0, -3.0, -3.0, -3.0, -0.5, -0.5]), c_max=np.array([3.0, 3.0, 3.0, 3.0, 0.5, 0.5]),
    )
    return PuppetSetup(problem, system, x0, points, scale, shift, dancer.acknowledgement, dancer.source)


def random_start(setup: PuppetSetup, seed: int) -> InitialGuess:
    """Start ``seed``: random sinusoid handle velocities, identity time and output warps."""
    rng = np.random.default_rng(seed)
    return InitialGuess(u=sinusoid_inputs(setup.problem.tau, rng), v=np.ones(setup.problem.num_knots))


def dtw_start(setup: PuppetSetup) -> InitialGuess:
    """The warm start: ``v`` from DTW of the reference against the puppet's swing under a gentle sway.

    The swing: the handles sway sideways together at 0.5 Hz (below the ~0.7 Hz sideways mode), so the puppet
    moves in its own rhythm; DTW then says how the dancer's time maps onto it.
    """
    pb = setup.problem
    tau = pb.tau
    u = np.zeros((pb.num_knots, NUM_P))
    u[:, 0::2] = 0.08 * 2 * np.pi * 0.5 * np.cos(2 * np.pi * 0.5 * tau)[:, None]
    x, _ = simulate_on_knots(setup.system, setup.x0, tau, u, np.ones(pb.num_knots))
    y = np.array([setup.system.h(xk) for xk in x])
    v = dtw_time_warp(pb.reference_on_knots(), y, tau, pb.v_min, pb.v_max or 5.0)
    return InitialGuess(u=u, v=v)
