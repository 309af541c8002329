"""Projection of world points onto the dancer's coronal (frontal) plane.

With the pelvis heading ``psi`` (the dancer faces ``f = (cos psi, sin psi, 0)``,
their left is ``l = z x f = (-sin psi, cos psi, 0)``) a world point ``p`` maps to::

    x = (p - o) . l,    z = p_z

so ``x`` grows to the dancer's left, which is the audience's right (the body plan's
convention), and ``z`` is the height above the capture floor.  The heading is
measured from the hips: ``l ~ (left hip - right hip)`` projected on the floor.

* ``heading="follow"`` (default): ``psi(t)``, unwrapped and smoothed by a centred
  moving average over ``heading_window_s``; the plane turns with the dancer, so a
  turn or pirouette does not swap left and right (the paper projects onto the
  *dancer's* coronal plane).
* ``heading="fixed"``: one plane for the whole clip, ``fixed_heading_rad``, or when
  None the circular mean of the measured heading (an audience in front of the
  dancer's average facing).

The origin ``o`` is the pelvis's floor position: smoothed over ``travel_window_s``
when ``remove_travel`` (default; the root's travel across the floor is removed, its
faster sway kept; ``travel_window_s=0`` pins the pelvis at ``x = 0``), or the first
frame's when not (travel kept).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import InputError

__all__ = ["CoronalProjection", "pelvis_heading", "moving_average"]


def moving_average(signal: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average along axis 0 over ``window`` samples (odd; edges padded by the end values)."""
    signal = np.asarray(signal, dtype=float)
    if window <= 1:
        return signal.copy()
    half = window // 2
    padded = np.concatenate([np.repeat(signal[:1], half, axis=0), signal, np.repeat(signal[-1:], half, axis=0)])
    cumsum = np.cumsum(np.concatenate([np.zeros_like(signal[:1]), padded]), axis=0)
    return (cumsum[2 * half + 1 :] - cumsum[: -2 * half - 1]) / (2 * half + 1)


def pelvis_heading(left_hip: np.ndarray, right_hip: np.ndarray) -> np.ndarray:
    """Unwrapped heading ``psi`` (N,), radians, from hip positions (N, 3): ``f = l x z``."""
    l = np.asarray(left_hip, dtype=float) - np.asarray(right_hip, dtype=float)
    # f = l x z = (l_y, -l_x, 0)
    psi = np.arctan2(-l[:, 0], l[:, 1])
    return np.unwrap(psi)


@dataclass(frozen=True)
class CoronalProjection:
    """Coronal-plane projection settings (see the module docstring for the formula).

    Attributes:
        heading: ``"follow"`` or ``"fixed"``.
        fixed_heading_rad: the fixed plane's heading (rad); None = circular mean of the clip.
        heading_window_s: smoothing window for ``follow`` (s).
        remove_travel: subtract the pelvis's (smoothed) floor travel.
        travel_window_s: smoothing window of the travel (s); 0 removes all pelvis motion across.
    """

    heading: str = "follow"
    fixed_heading_rad: float | None = None
    heading_window_s: float = 0.5
    remove_travel: bool = True
    travel_window_s: float = 1.0

    def __post_init__(self) -> None:
        if self.heading not in ("follow", "fixed"):
            raise InputError(f"heading must be 'follow' or 'fixed', got {self.heading!r}")
        for name in ("heading_window_s", "travel_window_s"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be finite and >= 0, got {value}")
        if self.fixed_heading_rad is not None and not np.isfinite(self.fixed_heading_rad):
            raise InputError(f"fixed_heading_rad must be finite, got {self.fixed_heading_rad}")

    def headings(self, left_hip: np.ndarray, right_hip: np.ndarray, fps: float) -> np.ndarray:
        """The plane's heading per frame, (N,), radians."""
        measured = pelvis_heading(left_hip, right_hip)
        if self.heading == "follow":
            return moving_average(measured, _odd_window(self.heading_window_s, fps))
        if self.fixed_heading_rad is not None:
            return np.full_like(measured, self.fixed_heading_rad)
        mean = np.arctan2(np.mean(np.sin(measured)), np.mean(np.cos(measured)))
        return np.full_like(measured, mean)

    def project(
        self, points: np.ndarray, left_hip: np.ndarray, right_hip: np.ndarray, pelvis: np.ndarray, fps: float
    ) -> np.ndarray:
        """Planar ``(x, z)`` of world ``points`` (N, P, 3), shape (N, P, 2), metres."""
        points = np.asarray(points, dtype=float)
        psi = self.headings(left_hip, right_hip, fps)
        left = np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], axis=1)
        floor = np.asarray(pelvis, dtype=float).copy()
        floor[:, 2] = 0.0
        if self.remove_travel:
            origin = moving_average(floor, _odd_window(self.travel_window_s, fps))
        else:
            origin = np.repeat(floor[:1], len(floor), axis=0)
        x = np.einsum("npk,nk->np", points - origin[:, None, :], left)
        return np.stack([x, points[:, :, 2]], axis=2)


def _odd_window(seconds: float, fps: float) -> int:
    n = int(round(seconds * fps))
    return n + 1 if n % 2 == 0 else n
