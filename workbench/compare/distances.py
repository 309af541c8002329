"""Distances between two motions: the warped distance of (1)/(5), discrete DTW and Euclidean, on one scale.

A motion is samples ``(K,)`` or ``(K, p)`` at times ``(K,)`` [s] (default: uniform on
``[0, 1]``, so that every distance below is a mean squared difference).

**The scale** (as in ``studies/ex23.py``): the integral over the reference's time of
the squared difference, ``int_0^T ||y(w(tau)) - r(tau)||^2 dtau`` [s * (motion units)^2],
by the trapezoid rule on the reference's grid.

* :func:`warped_distance` ``(a, b)``: ``r = a`` is the reference, ``y = b`` the signal of
  the signal-generator system (19)-(20) (``SignalGenerator.from_samples(times, b)``, so
  its output under a time warp is ``b o w``).  The distance is the optimal cost of (1)
  with the regularisation of (5)::

      D_w(a, b) = min_w  int_0^T ||b(w(tau)) - s(a(tau))||^2 + R_v (w'(tau) - 1)^2 dtau  [+ (37)]

  ``w(0) = 0``, ``v_min <= w' <= v_max``, ``w(T)`` free (the signal holds its end value
  beyond its last sample).  Two solvers (``solver=``):

  - ``"dp"`` (the default, :mod:`workbench.compare.warp_dp`): dynamic programming on a
    ``(tau, w)`` grid for the global basin, then projected Newton on the continuous
    piecewise-linear warp (one node per reference sample) with exact derivatives.  ``b``
    is the linear interpolant of its samples, the tracking integral the trapezoid rule on
    the reference's samples, the ``R_v`` integral exact; the distance *is* that cost at the
    returned warp (``exact == value``).
  - ``"snopt"``, ``"ipopt"``, ``"gauss_newton"``: the reference-time transcription
    (nonparametric ``v = w'`` on ``num_knots`` uniform knots; the signal generator's
    natural cubic spline of ``b``).  With ``affine=True`` the reference is warped too, ``s(r) = M r + z``
  (36), with the regulariser (37) (``AffineWarp``).  ``D_w(a, a) = 0`` (``w = id``,
  ``s = id``); ``D_w`` is not symmetric (``w`` re-times b only).  The symmetric variant
  (``symmetric=True``) is ``(D_w(a, b) + D_w(b, a)) / 2``.
  The transcription's tracking term integrates the collocated state ``x ~ b(w)``; its
  result also carries ``exact``, the same cost with ``b`` evaluated exactly at the solved
  ``w`` (the trapezoid collocation lets ``x`` drift from ``b(w)`` on coarse knots).
  A result whose solve did not converge (or whose warp is not feasible) says so:
  ``converged`` False, ``status`` the :class:`~workbench.optim.status.SolveStatus` value,
  ``message`` why.
* :func:`dtw_distance`: dtaidistance's DTW path between the raw samples, its squared
  differences weighted as in ex23 (every reference sample j carries its trapezoid weight,
  shared equally by the c_j signal samples the path pairs with it).  Symmetric when both
  motions share one grid of uniform steps (the weight sharing then treats a and b
  alike only approximately, so ``symmetric=True`` averages both directions too).
* :func:`euclidean_distance`: ``int ||a - b||^2 dtau`` with b interpolated onto a's grid; symmetric.

Solver choice, measured (docs/compare.md, ``make bench-compare``): the DP solver takes
milliseconds per pair at 150 samples; the transcription (SNOPT from a DTW warm start, 40
knots, tolerance 1e-3) ~0.5-1 s per GunPoint pair, IPOPT hundreds of iterations.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np

from workbench.compare.warp_dp import DPSettings, dp_warped_distance
from workbench.errors import DimensionError, InputError
from workbench.optim.problem import TrackingProblem
from workbench.optim.reference import Reference
from workbench.optim.solution import InitialGuess, TrackingSolution
from workbench.optim.transcription import Transcription
from workbench.systems.examples import SignalGenerator
from workbench.warps.affine import AffineWarp

__all__ = [
    "Motion",
    "DistanceResult",
    "WarpedDistanceSettings",
    "as_motion",
    "warped_distance",
    "dtw_distance",
    "euclidean_distance",
    "distance",
    "METHODS",
    "dtw_path",
]

METHODS = ("warped", "dtw", "euclidean")


@dataclass(frozen=True)
class Motion:
    """A sampled motion.

    Fields: ``times`` (K,) strictly increasing [s], shifted to start at 0; ``values`` (K, p).
    """

    times: np.ndarray
    values: np.ndarray
    name: str = "motion"

    @property
    def dimension(self) -> int:
        return int(self.values.shape[1])

    @property
    def weights(self) -> np.ndarray:
        """(K,) trapezoid weights on ``times`` [s]."""
        h = np.diff(self.times)
        w = np.zeros(self.times.size)
        w[:-1] += h / 2
        w[1:] += h / 2
        return w


def as_motion(samples, times=None, name: str = "motion") -> Motion:
    """Validate ``samples`` (K,) or (K, p) and ``times`` (K,) (None: uniform on [0, 1])."""
    if isinstance(samples, Motion):
        return samples
    values = np.asarray(samples, dtype=float)
    if values.ndim == 1:
        values = values[:, None]
    if values.ndim != 2 or values.shape[0] < 4:
        raise DimensionError(f"{name}: samples must be (K,) or (K, p) with K >= 4, got shape {np.shape(samples)}")
    if not np.all(np.isfinite(values)):
        k = int(np.argwhere(~np.isfinite(values))[0][0])
        raise InputError(f"{name}: sample {k} is not finite")
    K = values.shape[0]
    t = np.linspace(0.0, 1.0, K) if times is None else np.asarray(times, dtype=float)
    if t.shape != (K,):
        raise DimensionError(f"{name}: times has shape {t.shape}, expected ({K},) to match the samples")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError(f"{name}: times must be finite and strictly increasing")
    return Motion(times=t - t[0], values=values, name=name)


def _pair(a, b, times):
    """Both motions; ``times`` is one (K,) grid for both, or a pair ``(times_a, times_b)``."""
    if isinstance(times, (tuple, list)) and len(times) == 2 and not np.isscalar(times[0]):
        ta, tb = times
    else:
        ta = tb = times
    ma, mb = as_motion(a, ta, "a"), as_motion(b, tb, "b")
    if ma.dimension != mb.dimension:
        raise DimensionError(f"a has dimension {ma.dimension} but b has {mb.dimension}")
    return ma, mb


@dataclass
class DistanceResult:
    """One distance between two motions, on the scale of the module docstring.

    Fields:
        value: the distance [s * units^2] (for ``warped``: the optimal cost of (1)/(5)).
        method: ``warped``, ``dtw`` or ``euclidean``.
        tracking: its tracking part; time_warp: the ``R_v (v-1)^2`` part; output_warp: (37).
        exact: warped only, the cost with ``b`` evaluated exactly at the solved ``w`` (the DP solver:
            equal to ``value``, which is that cost).
        converged: the solve certified its optimum (both directions' when symmetric) and the warp is
            feasible; a False result is an upper bound at best, never a distance to report silently.
        success: the same as ``converged`` (the older name).
        status, message, iterations: the solver's report (warped only: ``status`` the
            :class:`~workbench.optim.status.SolveStatus` value, or both directions' joined by ``/`` when
            they differ; "converged"/""/None for DTW and Euclidean, computed exactly).
        seconds: wall time of the computation.
        symmetric: whether value averages both directions.
    """

    value: float
    method: str
    tracking: float
    time_warp: float = 0.0
    output_warp: float = 0.0
    exact: float | None = None
    success: bool = True
    status: str = "converged"
    message: str = ""
    iterations: int | None = None
    seconds: float = 0.0
    symmetric: bool = False
    extra: dict = field(default_factory=dict)
    converged: bool = True

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class WarpedDistanceSettings:
    """Settings of :func:`warped_distance`.

    Fields:
        R_v: weight of ``(v - 1)^2`` in (5), per second (dimensionless v).
        solver: ``"dp"`` (:mod:`workbench.compare.warp_dp`, the default) or a transcription solver
            (``"snopt"``, ``"ipopt"``, ``"gauss_newton"``).
        num_knots: N uniform knots of the transcription on the reference's ``[0, T]`` (transcription only).
        v_min, v_max: bounds on ``v = w'`` (v_max None: unbounded).
        affine: add the affine output warp (36) with regulariser (37), weights alpha, beta, gamma.
        warm_start: ``"dtw"`` (``v`` from the DTW path, see :func:`dtw_warp_rate`, or the identity if
            that costs less) or ``"identity"`` (transcription only).
        tolerance, max_iterations: None: the solver's default (dp: 1e-6 and 100 Newton iterations,
            :class:`~workbench.compare.warp_dp.DPSettings`; transcription: 1e-3 and 150).
        time_limit [s]: see ``Transcription.solve`` (transcription only).
        dp_nodes, dp_resolution, dp_v_max, max_alternations: the DP solver's grid and alternations
            (:class:`~workbench.compare.warp_dp.DPSettings`).
    """

    R_v: float = 1e-2
    num_knots: int = 40
    v_min: float = 0.05
    v_max: float | None = None
    affine: bool = False
    alpha: float = 0.0
    beta: float = 0.1
    gamma: float = 0.1
    warm_start: str = "dtw"
    solver: str = "dp"
    tolerance: float | None = None
    max_iterations: int | None = None
    time_limit: float | None = None
    dp_nodes: int = 400
    dp_resolution: float = 2.0
    dp_v_max: float = 4.0
    max_alternations: int = 30


SOLVERS = ("dp", "snopt", "ipopt", "gauss_newton")
TRANSCRIPTION_DEFAULTS = {"tolerance": 1e-3, "max_iterations": 150}


def dtw_path(a: Motion, b: Motion) -> np.ndarray:
    """dtaidistance's DTW path (L, 2) of pairs ``(i into b, j into a)``."""
    from dtaidistance import dtw, dtw_ndim

    if a.dimension == 1:
        # use_c: the C library is ~150x faster than dtaidistance's default pure-Python path here.
        path = dtw.warping_path(np.ascontiguousarray(b.values[:, 0]), np.ascontiguousarray(a.values[:, 0]), use_c=True)
    else:
        path = dtw_ndim.warping_path(np.ascontiguousarray(b.values), np.ascontiguousarray(a.values), use_c=True)
    return np.asarray(path, dtype=int)


def dtw_warp_rate(a: Motion, b: Motion, tau: np.ndarray, v_min: float, v_max: float | None) -> np.ndarray:
    """(N,) ``v = w'`` on the knots ``tau`` from the DTW path: ``w(t_j)`` = mean time of b's samples paired with a's j."""
    path = dtw_path(a, b)
    w = np.zeros(a.times.size)
    counts = np.zeros(a.times.size)
    np.add.at(w, path[:, 1], b.times[path[:, 0]])
    np.add.at(counts, path[:, 1], 1.0)
    w_tau = np.interp(tau, a.times, w / counts)
    v = np.gradient(w_tau, tau)
    upper = np.inf if v_max is None else v_max * (1 - 1e-6)
    return np.clip(v, v_min * (1 + 1e-6) + 1e-9, upper)


def _usable(solution: TrackingSolution) -> bool:
    """Whether a solve's point is a warp worth keeping: its status is usable (converged, or stopped by a
    limit or a stall while descending; :attr:`~workbench.optim.status.SolveStatus.usable`)."""
    return solution.status.usable


def _dp_one_way(a: Motion, b: Motion, settings: WarpedDistanceSettings) -> DistanceResult:
    start = time.perf_counter()
    chosen = {
        name: getattr(settings, name)
        for name in DPSettings.__dataclass_fields__
        if hasattr(settings, name) and getattr(settings, name) is not None
    }
    result = dp_warped_distance(a.values, b.values, a.times, b.times, DPSettings(**chosen))
    feasible = result.feasible
    return DistanceResult(
        value=result.value,
        method="warped",
        tracking=result.tracking,
        time_warp=result.time_warp,
        output_warp=result.output_warp,
        exact=result.value,
        success=result.converged and feasible,
        converged=result.converged and feasible,
        status=str(result.status),
        message=result.message,
        iterations=result.iterations,
        seconds=time.perf_counter() - start,
        extra={
            "solver": "dp",
            "max_constraint_violation": result.max_bound_violation,
            "projected_gradient": result.projected_gradient,
            "dp_cost": result.dp_cost,
            "v_range": [
                float(np.min(np.diff(result.w) / np.diff(a.times))),
                float(np.max(np.diff(result.w) / np.diff(a.times))),
            ],
            "w_T": float(result.w[-1]),
            "w": result.w,
            "M": result.M,
            "z": result.z,
        },
    )


def _warped_one_way(a: Motion, b: Motion, settings: WarpedDistanceSettings) -> DistanceResult:
    if settings.solver == "dp":
        return _dp_one_way(a, b, settings)
    start = time.perf_counter()
    tolerance = TRANSCRIPTION_DEFAULTS["tolerance"] if settings.tolerance is None else settings.tolerance
    max_iterations = (
        TRANSCRIPTION_DEFAULTS["max_iterations"] if settings.max_iterations is None else settings.max_iterations
    )
    generator = SignalGenerator.from_samples(b.times, b.values, name=f"{b.name} (signal)")
    output_warp = (
        AffineWarp(dimension=a.dimension, num_points=1, alpha=settings.alpha, beta=settings.beta, gamma=settings.gamma)
        if settings.affine
        else None
    )
    problem = TrackingProblem(
        system=generator,
        reference=Reference(a.times, a.values, name=f"{a.name} (reference)"),
        x0=generator.initial_state,
        Q=1.0,
        R_v=settings.R_v,
        output_warp=output_warp,
        num_knots=settings.num_knots,
        v_min=settings.v_min,
        v_max=settings.v_max,
    )
    transcription = Transcription(problem)
    guess: InitialGuess | None
    if settings.warm_start == "dtw":
        guess = InitialGuess(v=dtw_warp_rate(a, b, problem.tau, settings.v_min, settings.v_max))
        # DTW's staircase can be a worse start than no warp at all (a nearly aligned pair, noise):
        # start from whichever of the two has the lower cost.
        if transcription.cost(transcription.initial_vector(None)) <= transcription.cost(
            transcription.initial_vector(guess)
        ):
            guess = None
    elif settings.warm_start == "identity":
        guess = None
    else:
        raise InputError(f"warm_start must be 'dtw' or 'identity', got {settings.warm_start!r}")

    def solve(start):
        return transcription.solve(
            start,
            solver=settings.solver,
            tolerance=tolerance,
            max_iterations=max_iterations,
            time_limit=settings.time_limit,
            record_history=False,
        )

    solution = solve(guess)
    restarted = False
    if guess is not None and not _usable(solution):
        # SNOPT can stop on numerical trouble from the DTW start (seen with the affine warp, where the
        # identity start converges): try the identity too and keep the better feasible answer.
        restarted = True
        second = solve(None)
        if _usable(second) or second.cost < solution.cost:
            solution = second
    terms = solution.cost_terms
    y_exact = np.atleast_2d(generator.value(solution.w)).reshape(problem.num_knots, a.dimension)
    error = y_exact - solution.target
    exact = float(np.sum(problem.quadrature_weights * np.sum(error**2, axis=1)))
    exact += terms["time_warp"] + terms["output_warp"]
    # A solver stopped by its iteration limit still returns a feasible warp, so its cost is an upper
    # bound on the distance; converged says whether the solver also certified optimality (and the
    # constraints hold to 1e-6).
    converged = bool(solution.status.converged) and float(solution.max_constraint_violation) <= 1e-6
    return DistanceResult(
        value=float(solution.cost),
        method="warped",
        tracking=terms["tracking"],
        time_warp=terms["time_warp"],
        output_warp=terms["output_warp"],
        exact=exact,
        success=bool(solution.success),
        converged=converged,
        status=str(solution.status),
        message=solution.message,
        iterations=solution.iterations,
        seconds=time.perf_counter() - start,
        extra={
            "solver": settings.solver,
            "max_constraint_violation": float(solution.max_constraint_violation),
            "restarted": restarted,
            "v_range": [float(solution.v.min()), float(solution.v.max())],
            "w_T": float(solution.w[-1]),
            "w": solution.w,
        },
    )


def _average(first: DistanceResult, second: DistanceResult) -> DistanceResult:
    def mean(x, y):
        return None if x is None or y is None else 0.5 * (x + y)

    return DistanceResult(
        value=mean(first.value, second.value),
        method=first.method,
        tracking=mean(first.tracking, second.tracking),
        time_warp=mean(first.time_warp, second.time_warp),
        output_warp=mean(first.output_warp, second.output_warp),
        exact=mean(first.exact, second.exact),
        success=first.success and second.success,
        converged=first.converged and second.converged,
        status=first.status if first.status == second.status else f"{first.status}/{second.status}",
        message=first.message if first.message == second.message else f"{first.message} / {second.message}",
        iterations=None
        if first.iterations is None or second.iterations is None
        else first.iterations + second.iterations,
        seconds=first.seconds + second.seconds,
        symmetric=True,
        extra={"a_to_b": first.value, "b_to_a": second.value},
    )


def warped_distance(
    a,
    b,
    times=None,
    R_v: float = 1e-2,
    affine: bool = False,
    symmetric: bool = False,
    settings: WarpedDistanceSettings | None = None,
    **options,
) -> DistanceResult:
    """The warped distance ``D_w(a, b)`` (module docstring); ``options`` override :class:`WarpedDistanceSettings`.

    ``a`` is the reference, ``b`` is re-timed.  ``times``: one (K,) grid for both, or ``(times_a, times_b)``.
    The default solver is ``"dp"``; ``solver="snopt"`` (or ``"ipopt"``, ``"gauss_newton"``) selects the
    transcription.  Check ``converged`` before reporting ``value``.

    >>> import numpy as np
    >>> t = np.linspace(0.0, 1.0, 80)
    >>> r = warped_distance(np.sin(2 * np.pi * t), np.sin(2 * np.pi * t**1.3))
    >>> r.converged, r.status, r.extra["solver"], r.value == r.exact
    (True, 'converged', 'dp', True)
    """
    ma, mb = _pair(a, b, times)
    base = settings or WarpedDistanceSettings()
    fields = {**asdict(base), "R_v": R_v if settings is None else base.R_v, "affine": affine or base.affine, **options}
    unknown = set(fields) - set(WarpedDistanceSettings.__dataclass_fields__)
    if unknown:
        raise InputError(f"warped_distance: unknown option(s) {sorted(unknown)}")
    chosen = WarpedDistanceSettings(**fields)
    if not (np.isfinite(chosen.R_v) and chosen.R_v >= 0):
        raise InputError(f"R_v must be finite and >= 0, got {chosen.R_v}")
    if chosen.solver not in SOLVERS:
        raise InputError(f"solver must be one of {', '.join(SOLVERS)}, got {chosen.solver!r}")
    forward = _warped_one_way(ma, mb, chosen)
    if not symmetric:
        return forward
    return _average(forward, _warped_one_way(mb, ma, chosen))


def dtw_integral_cost(a: Motion, b: Motion, path: np.ndarray) -> float:
    """``sum_(i,j) in path ||b_i - a_j||^2 weight_j / c_j``, ``c_j`` the number of pairs holding a's sample j."""
    counts = np.bincount(path[:, 1], minlength=a.times.size)
    squared = np.sum((b.values[path[:, 0]] - a.values[path[:, 1]]) ** 2, axis=1)
    return float(np.sum(squared * a.weights[path[:, 1]] / counts[path[:, 1]]))


def dtw_distance(a, b, times=None, symmetric: bool = False) -> DistanceResult:
    """Discrete DTW (dtaidistance, full window) on the scale of the module docstring; ``a`` is the reference."""
    ma, mb = _pair(a, b, times)
    start = time.perf_counter()
    value = dtw_integral_cost(ma, mb, dtw_path(ma, mb))
    if symmetric:
        value = 0.5 * (value + dtw_integral_cost(mb, ma, dtw_path(mb, ma)))
    return DistanceResult(
        value=value, method="dtw", tracking=value, seconds=time.perf_counter() - start, symmetric=symmetric
    )


def euclidean_distance(a, b, times=None) -> DistanceResult:
    """``int_0^T ||a(tau) - b(tau)||^2 dtau`` on a's grid (b linearly interpolated, held past its end)."""
    ma, mb = _pair(a, b, times)
    start = time.perf_counter()
    b_on_a = np.stack([np.interp(ma.times, mb.times, mb.values[:, j]) for j in range(mb.dimension)], axis=1)
    value = float(np.sum(ma.weights * np.sum((ma.values - b_on_a) ** 2, axis=1)))
    return DistanceResult(
        value=value, method="euclidean", tracking=value, seconds=time.perf_counter() - start, symmetric=True
    )


def distance(a, b, method: str = "warped", times=None, symmetric: bool = False, **options) -> DistanceResult:
    """Dispatch on ``method`` (one of :data:`METHODS`); ``options`` go to :func:`warped_distance`."""
    if method == "warped":
        return warped_distance(a, b, times=times, symmetric=symmetric, **options)
    if options:
        raise InputError(f"method {method!r} takes no options, got {sorted(options)}")
    if method == "dtw":
        return dtw_distance(a, b, times=times, symmetric=symmetric)
    if method == "euclidean":
        return euclidean_distance(a, b, times=times)
    raise InputError(f"unknown distance method {method!r}; choose one of {list(METHODS)}")
