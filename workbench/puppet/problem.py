"""The puppet imitates a dancer (paper section 3.3): the problem, its initial guesses, and the multi-start.

The marionette (:class:`~workbench.marionette.system.Marionette`, 30 states, 8 inputs, 20 outputs)
tracks the dancer's ten projected points with a nonparametric time warp and one affine
output warp of the plane shared by all ten points (six parameters, eqs. 36-37), jointly,
in one :class:`~workbench.optim.transcription.Transcription`.

Before the affine warp, the dancer is brought to the puppet's size by a fixed similarity
(:func:`normalise_dancer`): scaled by the ratio of the puppet's hanging height to the dancer's
standing height measured along her rods over the whole clip (:func:`dancer_stature`, which no
pose changes: upside down or lying she keeps her size), and shifted so that her mean pelvis in
the window sits on the puppet's hanging pelvis.  The affine warp then starts at the identity and
(37) measures how far it had to move from that.

Initial guesses (Fig. 6): ``K`` random handle motions from a space of sinusoids
(:func:`sinusoid_inputs`, seeded), each with the identity warps; and one start whose time
warp comes from a DTW alignment of the reference against the puppet's own swing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from workbench.errors import InputError
from workbench.marionette.body_plan import NUM_POINTS, POINT_NAMES, ROOT
from workbench.marionette.simulation import hanging_equilibrium
from workbench.marionette.system import NUM_P, NUM_Q, Marionette
from workbench.mocap.marker_trajectory import MarkerTrajectory
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.rollout import simulate_on_knots
from workbench.optim.schemes import TRAPEZOID, CollocationScheme
from workbench.optim.solution import InitialGuess
from workbench.study.cli import option
from workbench.warps.affine import AffineWarp
from workbench.warps.time import NonparametricWarp

__all__ = [
    "PuppetWeights",
    "DEFAULT_HANDLES",
    "normalise_dancer",
    "build_puppet_problem",
    "sinusoid_inputs",
    "start_at_rest",
    "dtw_time_warp",
    "figure_height",
    "tracking_error",
    "REACH_TOLERANCE",
    "START_TRANSIENT",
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

    Q: float = field(
        default=10.0, metadata=option("tracking weight per output coordinate", unit="1/(m^2 s)", above=0.0)
    )
    # 0.1 makes the program well posed (2026-12-24, eighth session; docs/gauss_newton.md, "A strict minimum"): with
    # 0.02 start 0 on the coarse mesh, solved to the solver's own convergence, stopped at a scaled KKT residual of
    # 1.4e-4 and, solved further, kept descending 1e-4 an iteration, every full step realising twice its model's
    # decrease (the valley flat: many handle motions dance alike); with 0.1 it reached 2.3e-7, and 4.8e-7 on the
    # default mesh from there, the imitation barely moved (0.0383 m RMS against 0.0367) and the handles were calmer
    # (peak 1.93 m/s against 2.73).  The puppet study's default since 2026-12-24 (fourteenth session:
    # studies.puppet.PuppetConfig.weights), when its starts converged in 91-111 s; the library's stays 0.02, on
    # which the small programs of the tests were measured.
    R_u: float = field(default=0.02, metadata=option("handle-velocity weight", unit="s/m^2 per s", minimum=0.0))
    R_v: float = field(default=0.5, metadata=option("time-warp regularisation weight", unit="1/s", minimum=0.0))
    alpha: float = field(default=1e-3, metadata=option("affine warp (37): conditioning weight", minimum=0.0))
    # beta = gamma = 1 let the warp lift the whole dancer 0.22 m onto the puppet (cost 0.05) instead of
    # the puppet moving like her: RMS distance to the *unwarped* dancer 0.20 m; with these, 0.095 m
    # (measured on starts 0 and 1, 120 iterations), tracking the warped dancer as closely (0.07 m).
    beta: float = field(default=5.0, metadata=option("affine warp (37): weight of |M - I|^2", minimum=0.0))
    gamma: float = field(default=20.0, metadata=option("affine warp (37): weight of |z|^2", unit="1/m^2", minimum=0.0))

    def check(self) -> None:
        for name, value in self.__dict__.items():
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"weight {name} must be finite and >= 0, got {value}")
        if self.Q <= 0:
            raise InputError("weight Q must be > 0")


def figure_height(points: np.ndarray) -> float:
    """Head height above the lower foot [m], median over frames; ``points`` (N, 10, 2).

    A pose, not a size: negative for a figure head down.  The puppet's (it hangs upright); for the
    dancer's size see :func:`dancer_stature`.
    """
    feet = np.minimum(points[:, 8, 1], points[:, 9, 1])
    return float(np.nanmedian(points[:, 0, 1] - feet))


#: [s] of reference time: the start, where the puppet hangs at rest and its servo-bounded handles (u(0) = 0,
#: |du/dt| <= 20 m/s^2) cannot yet put it in the dancer's pose; :func:`tracking_error` reports the error after
#: it apart (the best default answer of 2026-12-18: 49 % of the squared error in the first 0.5 s, measured).
START_TRANSIENT = 0.5


def tracking_error(points: np.ndarray, target: np.ndarray, tau: np.ndarray, height: float) -> dict:
    """How far the puppet's points end from the (warped) dancer's: ``points``, ``target`` (N, 10, 2) [m].

    Returns ``rms`` (over time and points: the trapezoid rule in ``tau`` over the knots, so that a graded
    mesh's fine start does not outweigh the rest of the dance; on uniform knots the ends count half) and
    ``max`` distances [m], the point and time [s] of the largest, ``relative_rms = rms / height`` and
    ``reachable = relative_rms <= REACH_TOLERANCE``; and where the error lies: ``rms_after_start``, the same
    RMS over the knots from :data:`START_TRANSIENT` on (their trapezoid weights), and ``start_share``, the
    fraction of the squared error (as ``rms`` weighs it) before then.  ``rms`` is the figure the issue judges.

    >>> tau = np.array([0.0, 1.0])
    >>> points = np.zeros((2, 10, 2)); target = np.zeros((2, 10, 2)); target[1, 0] = [0.3, 0.4]
    >>> e = tracking_error(points, target, tau, height=1.0)
    >>> round(e["max"], 12), e["worst_point"], e["worst_time"], round(e["rms"], 12)
    (0.5, 'head', 1.0, 0.111803398875)
    >>> round(e["rms_after_start"], 12), e["start_share"]
    (0.158113883008, 0.0)
    """
    distance = np.linalg.norm(np.asarray(points, float) - np.asarray(target, float), axis=2)  # (N, 10)
    k, i = np.unravel_index(int(np.argmax(distance)), distance.shape)
    tau = np.asarray(tau, float)
    h = np.diff(tau)
    weights = np.zeros(tau.size)
    weights[:-1] += h / 2
    weights[1:] += h / 2
    squared = weights * np.mean(distance**2, axis=1)
    rms = float(np.sqrt(np.sum(squared) / (tau[-1] - tau[0])))
    later = tau >= tau[0] + START_TRANSIENT
    rms_after = float(np.sqrt(np.sum(squared[later]) / np.sum(weights[later]))) if np.any(later) else float("nan")
    total = float(np.sum(squared))
    return {
        "rms": rms,
        "rms_after_start": rms_after,
        "start_share": float(np.sum(squared[~later]) / total) if total > 0 else 0.0,
        "max": float(distance[k, i]),
        "worst_point": POINT_NAMES[i],
        "worst_time": float(tau[k]),
        "relative_rms": rms / height,
        "reachable": bool(rms / height <= REACH_TOLERANCE),
    }


#: the percentile over frames of each rod's projected length taken as its length (:func:`dancer_stature`).
ROD_LENGTH_PERCENTILE = 95.0

#: a dancer whose head-pelvis-knee-foot rods measure less than this [m] is refused: no figure is that
#: small (the puppet is 0.48 m), so it is a degenerate clip (every point in one place) or a unit mistake.
MIN_STATURE = 1e-3

#: the rods of the head-pelvis-knee-foot chain: (pelvis, head), then per side (pelvis, knee), (knee, foot).
_TRUNK = (ROOT, 0)
_LEGS = (((ROOT, 6), (6, 8)), ((ROOT, 7), (7, 9)))


def _rod_length(points: np.ndarray, rod: tuple[int, int], percentile: float) -> float:
    """``percentile`` over the frames where both ends are finite of the rod's length [m]; NaN if none."""
    a, b = rod
    length = np.linalg.norm(points[:, b] - points[:, a], axis=-1)
    length = length[np.isfinite(length)]
    return float(np.percentile(length, percentile)) if length.size else float("nan")


def dancer_stature(points: np.ndarray, percentile: float = ROD_LENGTH_PERCENTILE) -> float:
    """The dancer's standing height [m] measured along her rods, whatever her pose; ``points`` (N, 10, 2) [m].

    ``S = L(pelvis, head) + 1/2 sum over the sides of [L(pelvis, knee) + L(knee, foot)]``, where ``L(a, b)``
    is the ``percentile`` (default 95) over frames of the distance between points ``a`` and ``b``
    (frames where both are finite).

    Why this is her size and not her pose:

    * A rod of the body plan joins two joints of a skeleton whose bones keep their lengths: the shank
      (knee-ankle) exactly; pelvis-knee is the hip offset ``w`` and the thigh ``t``, ``sqrt(t^2 + w^2)``
      standing, a few mm more when the hip turns (built-in dancer, in 3-D: 0.425-0.437 m); pelvis-head is
      the spine and neck, longest when they are straight.  So each rod has a length ``l`` fixed by the
      clip, attained when she stands straight.
    * The coronal projection is orthographic onto a vertical plane (``x = (p - o) . l``, ``z = p_z``,
      :mod:`workbench.mocap.coronal`), so a rod at angle ``theta`` to the plane projects to ``l cos(theta) <= l``,
      with equality in the plane; resampling onto knots (a chord between frames) can only shorten it too.
      The projected length's upper percentile over frames therefore approaches ``l`` from below as soon
      as the rod spends more than ``100 - percentile`` % of the frames near the plane (10 degrees off
      costs ``1 - cos 10 deg`` = 1.5 %).  Each rod is taken on its own: it needs to lie in the plane at
      some time, not all three at once (standing straight, facing the audience).
    * A percentile, not the maximum: the maximum is the tightest such bound for a rigid skeleton, but a
      single glitched marker frame would inflate it; the 95th percentile ignores up to 5 % of bad frames.
      Measured over whole clips it is below the maximum by 0.02 % (built-in dancer), 1.6 % (CMU 94_05
      BVH) and 1.2 % (CMU 05_02 AMC).
    * The two sides are averaged: the same bones, twice the frames.
    * Rotating or mirroring any frame in the plane keeps every distance, so ``S`` is the same upside
      down, lying down or upright; it is >= 0, and 0 only when the rods' ends coincide in every frame.
    * What it cannot see: a rod that never comes near the plane in the whole clip (a clip spent lying
      along the line of sight) is measured short by ``cos(theta)`` and the dancer comes out that much too
      large; the 3-D bone lengths would not be, but a :class:`MarkerTrajectory` carries only the plane.

    Standing straight with her legs under her, her head is ``S`` above her ankles up to the thigh rod's
    slant, ``sqrt(t^2 + w^2) - t ~ w^2 / (2 t)``: 8.6 mm, 0.5 %, for the built-in dancer (``w`` = 0.085 m,
    ``t`` = 0.4165 m), whose median head height above the lower foot is 1.633 m and ``S`` = 1.643 m.

    >>> standing = np.zeros((1, 10, 2)); standing[0, :, 1] = [1.7, 0, 0, 0, 0, 0.9, 0.5, 0.5, 0.1, 0.1]
    >>> upside_down = -standing
    >>> round(dancer_stature(standing), 12), round(dancer_stature(upside_down), 12)
    (1.6, 1.6)
    """
    points = np.asarray(points, dtype=float)
    legs = [_rod_length(points, thigh, percentile) + _rod_length(points, shank, percentile) for thigh, shank in _LEGS]
    return _rod_length(points, _TRUNK, percentile) + 0.5 * (legs[0] + legs[1])


def normalise_dancer(
    dancer: MarkerTrajectory, puppet_points: np.ndarray, clip: MarkerTrajectory | None = None
) -> tuple[np.ndarray, float, np.ndarray]:
    """Scale and shift the dancer to the puppet's size: returns ``(points (N, 10, 2), scale, shift (2,))``.

    ``dancer`` is the window to track; ``clip`` the whole recording it was cut from (default: the window
    itself), whose rods give her size; ``puppet_points`` (10, 2) [m] is the hanging puppet.
    ``points = scale * dancer + shift`` with

        ``scale = figure_height(puppet) / dancer_stature(clip)``    [m / m]
        ``shift = puppet pelvis - scale * (mean pelvis of the window)``    [m]

    The puppet hangs upright from its strings by construction, so its head height above its feet is its
    standing height; the dancer's is not (on the floor, head down, it is negative), so her standing height
    is measured along her rods (:func:`dancer_stature`), which no pose changes.  ``scale`` is a property
    of the clip: the same at every offset, positive and finite, or an :class:`InputError` naming the clip
    and the window.  For the built-in dancer ``scale`` = 0.2942 (the median head height gave 0.2959).
    """
    points = dancer.points
    clip = dancer if clip is None else clip
    window = f"window [{dancer.times[0]:.3f}, {dancer.times[-1]:.3f}] s"
    if not np.all(np.isfinite(points)):
        frame = int(np.flatnonzero(~np.all(np.isfinite(points.reshape(len(points), -1)), axis=1))[0])
        raise InputError(f"{dancer.source}: frame {frame} has a missing or non-finite marker")
    stature = dancer_stature(clip.points)
    if not (np.isfinite(stature) and stature >= MIN_STATURE):
        raise InputError(
            f"{clip.source}, {window}: the dancer's head-pelvis-knee-foot rods measure "
            f"{stature:.3g} m (need >= {MIN_STATURE} m), so she cannot be brought to the puppet's size"
        )
    puppet_height = figure_height(np.asarray(puppet_points, dtype=float)[None])
    if not (np.isfinite(puppet_height) and puppet_height > 0):
        raise InputError(f"the puppet's head is {puppet_height:.3g} m above its feet: it must hang upright")
    scale = puppet_height / stature
    shift = puppet_points[ROOT] - scale * points[:, ROOT].mean(axis=0)
    return scale * points + shift, float(scale), shift


def sinusoid_inputs(
    tau: np.ndarray, rng: np.random.Generator, amplitude: float = 0.06, frequencies: tuple[float, float] = (0.2, 0.8)
) -> np.ndarray:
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
    from workbench.compare.distances import Motion, dtw_path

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
    """The problem plus what the study needs to draw it.

    ``scale`` [-] and ``shift`` [m] are the dancer's normalisation (:func:`normalise_dancer`);
    ``source`` the clip's path (or ``"builtin"``) and ``asf`` the ASF file of an AMC clip.
    """

    problem: TrackingProblem
    system: Marionette
    x0: np.ndarray
    dancer_points: np.ndarray  # (N_knots, 10, 2) normalised dancer on the knots
    scale: float
    shift: np.ndarray
    acknowledgement: str | None = None
    source: str = "builtin"
    #: the ASF skeleton file an AMC dancer was read with (absolute path), None for a BVH or the built-in
    #: dancer: the AMC's bone names are matched against it, so the summary should say which one it was.
    asf: str | None = None


def build_puppet_problem(
    dancer: MarkerTrajectory,
    seconds: float,
    knots: int,
    weights: PuppetWeights = PuppetWeights(),
    v_min: float = 0.2,
    v_max: float = 5.0,
    start_offset: float = 0.0,
    system: Marionette | None = None,
    F_max: float = 2000.0,
    u_max: float = 3.0,
    scheme: CollocationScheme = TRAPEZOID,
    mesh: np.ndarray | None = None,
    handle_acceleration: float | None = None,
) -> PuppetSetup:
    """The puppet problem on ``[0, seconds]`` of the dancer (from ``start_offset``) with ``knots`` knots.

    ``scheme`` is the collocation scheme (:mod:`workbench.optim.schemes`), ``mesh`` optional (K,) knots
    on ``[0, seconds]`` (a graded mesh, :func:`~workbench.optim.schemes.graded_knots`; then ``knots = K``);
    the dancer is sampled at the scheme's points of the mesh (for Hermite-Simpson the midpoints too).

    ``handle_acceleration`` [m/s^2] bounds the handles' acceleration in system time, ``|du/dt| <= a`` on
    the chords between consecutive points (``TrackingProblem.u_rate_max``, :mod:`workbench.optim.linear_rows`),
    and then the handles start at rest (``u(0) = 0``), as a servo does; None (or ``inf``) bounds neither.

    The dancer's size comes from the whole clip, not the window (:func:`normalise_dancer`), so every
    window of a clip gets the same ``scale``.  ``setup.asf`` is the dancer's ``asf`` attribute when she has
    one (a clip :func:`workbench.mocap.dancer_reference.load_clip` read from an AMC), else None.
    """
    weights.check()
    if not (np.isfinite(seconds) and seconds > 0):
        raise InputError(f"--seconds must be positive, got {seconds}")
    if knots < 10:
        raise InputError(f"--knots must be at least 10 for a {seconds} s span, got {knots}")
    available = dancer.duration - start_offset
    if seconds > available + 1e-9:
        raise InputError(
            f"{dancer.source}: the clip has {available:.2f} s from {start_offset} s, "
            f"shorter than the {seconds} s asked for"
        )
    system = system or Marionette()
    equilibrium = hanging_equilibrium(system, DEFAULT_HANDLES)
    x0 = equilibrium.state
    puppet_points = system.points(equilibrium.q).reshape(NUM_POINTS, 2)
    if mesh is not None:
        mesh = np.asarray(mesh, dtype=float).reshape(-1)
        knots = int(mesh.size)
    else:
        mesh = np.linspace(0.0, seconds, knots)
    tau = scheme.points(mesh)
    window = dancer.resample(dancer.times[0] + start_offset + tau)
    points, scale, shift = normalise_dancer(window, puppet_points, clip=dancer)
    reference = Reference(tau, points.reshape(tau.size, 2 * NUM_POINTS), name=f"dancer ({dancer.source})")
    warp = AffineWarp(2, NUM_POINTS, alpha=weights.alpha, beta=weights.beta, gamma=weights.gamma)
    # Bounds that no dance needs but that keep trial points sane: the strings stiffen exponentially,
    # so an unbounded step can stretch one by centimetres and overflow the cost.  The handles may
    # move 0.6 m from rest (0.4 m held them at the bound in the 6 s default, measured).
    x_min = np.concatenate([x0[:2] - 0.5, -np.pi * np.ones(NUM_Q - 2), -60 * np.ones(NUM_Q), DEFAULT_HANDLES - 0.6])
    x_max = np.concatenate([x0[:2] + 0.5, np.pi * np.ones(NUM_Q - 2), 60 * np.ones(NUM_Q), DEFAULT_HANDLES + 0.6])
    if handle_acceleration is not None and not (handle_acceleration > 0):
        raise InputError(f"--handle-acceleration must be > 0 m/s^2 (inf for none), got {handle_acceleration}")
    bounded = handle_acceleration is not None and np.isfinite(handle_acceleration)
    problem = TrackingProblem(
        system,
        reference,
        x0=x0,
        Q=weights.Q,
        R_u=weights.R_u,
        R_v=weights.R_v,
        time_warp=NonparametricWarp(),
        output_warp=warp,
        num_knots=knots,
        v_min=v_min,
        v_max=v_max,
        x_min=x_min,
        x_max=x_max,
        F_max=F_max,
        u_min=-u_max,
        u_max=u_max,
        u_rate_max=handle_acceleration if bounded else None,
        u_initial=np.zeros(NUM_P) if bounded else None,
        # M within [-3, 3] entrywise and |z| <= 0.5 m: generous for a dance, and it keeps (37) finite.
        c_min=np.array([-3.0, -3.0, -3.0, -3.0, -0.5, -0.5]),
        c_max=np.array([3.0, 3.0, 3.0, 3.0, 0.5, 0.5]),
        scheme=scheme,
        knots=mesh,
    )
    return PuppetSetup(
        problem,
        system,
        x0,
        points,
        scale,
        shift,
        dancer.acknowledgement,
        dancer.source,
        asf=getattr(dancer, "asf", None),
    )


def start_at_rest(u: np.ndarray, tau: np.ndarray, ramp: float = 0.5) -> np.ndarray:
    """``u`` (N, m) faded in over the first ``ramp`` seconds by ``s = 3 r^2 - 2 r^3``, ``r = tau / ramp``.

    ``s(0) = s'(0) = 0``: the handles start at rest and without a jerk, and the ramp adds at most
    ``1.5 |u| / ramp`` to the acceleration (0.9 m/s^2 for the sinusoid starts' 0.3 m/s).

    >>> start_at_rest(np.ones((3, 1)), np.array([0.0, 0.25, 1.0]))[:, 0]
    array([0. , 0.5, 1. ])
    """
    r = np.clip(np.asarray(tau, float) / ramp, 0.0, 1.0)
    return np.asarray(u, float) * (r * r * (3.0 - 2.0 * r))[:, None]


def _fit_start(setup: PuppetSetup, u: np.ndarray) -> np.ndarray:
    """A start's handle velocities made to satisfy the problem's own input constraints: faded in from rest
    when the handles must start at rest (and their acceleration is bounded)."""
    pb = setup.problem
    return start_at_rest(u, pb.tau) if pb.u_initial is not None else u


def random_start(setup: PuppetSetup, seed: int) -> InitialGuess:
    """Start ``seed``: random sinusoid handle velocities, identity time and output warps."""
    rng = np.random.default_rng(seed)
    u = _fit_start(setup, sinusoid_inputs(setup.problem.tau, rng))
    return InitialGuess(u=u, v=np.ones(setup.problem.num_points))


def dtw_start(setup: PuppetSetup) -> InitialGuess:
    """The warm start: ``v`` from DTW of the reference against the puppet's swing under a gentle sway.

    The swing: the handles sway sideways together at 0.5 Hz (below the ~0.7 Hz sideways mode), so the puppet
    moves in its own rhythm; DTW then says how the dancer's time maps onto it.
    """
    pb = setup.problem
    tau = pb.tau
    u = np.zeros((pb.num_points, NUM_P))
    u[:, 0::2] = 0.08 * 2 * np.pi * 0.5 * np.cos(2 * np.pi * 0.5 * tau)[:, None]
    u = _fit_start(setup, u)
    x, _ = simulate_on_knots(setup.system, setup.x0, tau, u, np.ones(pb.num_points))
    y = np.array([setup.system.h(xk) for xk in x])
    v = dtw_time_warp(pb.reference_on_knots(), y, tau, pb.v_min, pb.v_max or 5.0)
    return InitialGuess(u=u, v=v)
