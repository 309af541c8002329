"""A dancer reference: the ten body-plan points in the coronal plane over time.

``points[k, i] = (x, z)`` of point ``m_{i+1}`` at ``times[k]``: ``x`` to the
audience's right (the dancer's left), ``z`` up, metres (``workbench.marionette.body_plan``).
The reference signal is the point-major flattening ``values[k] = (m1x, m1z, m2x,
..., m10z)``, shape (20,); it is the output the marionette tracks (paper
section 3.3, the reference ``r(t)`` of the tracking cost, eq. (9)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import DimensionError, InputError
from workbench.marionette.body_plan import NUM_POINTS

__all__ = ["MarkerTrajectory", "CMU_ACKNOWLEDGEMENT"]

#: the line every figure, animation or document made from CMU data must carry.
CMU_ACKNOWLEDGEMENT = (
    "The data used in this project was obtained from mocap.cs.cmu.edu. "
    "The database was created with funding from NSF EIA-0196217."
)


@dataclass(frozen=True)
class MarkerTrajectory:
    """Planar ten-point marker trajectory.

    Attributes:
        times: sample times, shape (N,), seconds, finite and strictly increasing.
        points: shape (N, 10, 2), metres; NaN marks a missing marker.
        source: where it came from (a path, or ``"builtin"``).
        acknowledgement: the line to show with it (CMU's for CMU data), or None.
    """

    times: np.ndarray
    points: np.ndarray
    source: str
    acknowledgement: str | None = None

    def __post_init__(self) -> None:
        times = np.asarray(self.times, dtype=float)
        points = np.asarray(self.points, dtype=float)
        if times.ndim != 1 or times.size < 1:
            raise DimensionError(f"{self.source}: times must have shape (N,) with N >= 1, got {times.shape}")
        if points.shape != (times.size, NUM_POINTS, 2):
            raise DimensionError(
                f"{self.source}: points must have shape ({times.size}, {NUM_POINTS}, 2), got {points.shape}"
            )
        if not np.all(np.isfinite(times)):
            raise InputError(
                f"{self.source}: times contain a non-finite value at index {int(np.flatnonzero(~np.isfinite(times))[0])}"
            )
        if np.any(np.diff(times) <= 0):
            k = int(np.flatnonzero(np.diff(times) <= 0)[0])
            raise InputError(f"{self.source}: times must increase strictly; times[{k + 1}] <= times[{k}]")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "points", points)

    @property
    def frames(self) -> int:
        return int(self.times.size)

    @property
    def duration(self) -> float:
        """``times[-1] - times[0]``, seconds."""
        return float(self.times[-1] - self.times[0])

    @property
    def nan_fraction(self) -> float:
        """Share of frames in which some point has a non-finite coordinate."""
        bad = ~np.all(np.isfinite(self.points.reshape(self.frames, -1)), axis=1)
        return float(np.mean(bad))

    def resample(self, knot_times: np.ndarray) -> MarkerTrajectory:
        """Linear interpolation onto ``knot_times`` (K,), which must lie within ``[times[0], times[-1]]``."""
        knots = np.asarray(knot_times, dtype=float)
        if knots.ndim != 1 or knots.size < 1:
            raise DimensionError(f"knot_times must have shape (K,) with K >= 1, got {knots.shape}")
        if not np.all(np.isfinite(knots)):
            raise InputError("knot_times contain a non-finite value")
        # a relative slack of 1e-9 of the duration absorbs round-off of knots built as t0 + k*h
        slack = 1e-9 * max(self.duration, 1.0)
        if knots.min() < self.times[0] - slack or knots.max() > self.times[-1] + slack:
            raise InputError(
                f"knot_times span [{knots.min():.6g}, {knots.max():.6g}] s, outside the reference "
                f"{self.source} [{self.times[0]:.6g}, {self.times[-1]:.6g}] s"
            )
        if np.any(np.diff(knots) <= 0):
            raise InputError("knot_times must increase strictly")
        flat = self.points.reshape(self.frames, -1)
        if self.frames == 1:
            values = np.repeat(flat, knots.size, axis=0)
        else:
            values = np.stack([np.interp(knots, self.times, flat[:, c]) for c in range(flat.shape[1])], axis=1)
        return MarkerTrajectory(knots, values.reshape(knots.size, NUM_POINTS, 2), self.source, self.acknowledgement)

    def as_reference(self) -> tuple[np.ndarray, np.ndarray]:
        """``(times (N,), values (N, 20))`` with point-major values ``(m1x, m1z, m2x, ...)``."""
        return self.times.copy(), self.points.reshape(self.frames, 2 * NUM_POINTS).copy()
