"""A reference signal ``r : [0, T] -> R^p`` from samples, linearly interpolated (paper eq. 1).

>>> import numpy as np
>>> r = Reference(times=np.array([0.0, 1.0, 2.0]), values=np.array([[0.0], [2.0], [0.0]]))
>>> r.dimension, r.duration
(1, 2.0)
>>> r(np.array([0.5, 1.5])).ravel().tolist()
[1.0, 1.0]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from workbench.errors import DimensionError, InputError

__all__ = ["Reference"]


@dataclass(frozen=True)
class Reference:
    """Samples of a reference signal.

    Fields:
        times: (K,) strictly increasing sample times in seconds, ``times[0] = 0``
            is not required (the signal is shifted so that it starts at 0).
        values: (K, p) samples (a (K,) array is read as p = 1).
        name: for messages and figures.
    """

    times: np.ndarray
    values: np.ndarray
    name: str = "reference"

    def __post_init__(self):
        times = np.asarray(self.times, dtype=float)
        values = np.asarray(self.values, dtype=float)
        if values.ndim == 1:
            values = values[:, None]
        if times.ndim != 1 or times.size < 2:
            raise InputError(f"{self.name}: times must be a 1-D array of at least 2 samples, got shape {times.shape}")
        if values.ndim != 2 or values.shape[0] != times.size:
            raise DimensionError(
                f"{self.name}: values has shape {values.shape}, expected ({times.size}, p) to match times"
            )
        for field_name, array in (("times", times), ("values", values)):
            bad = np.argwhere(~np.isfinite(array))
            if bad.size:
                raise InputError(f"{self.name}: {field_name} has a non-finite sample at index {tuple(bad[0])}")
        steps = np.diff(times)
        if np.any(steps <= 0):
            k = int(np.argmax(steps <= 0))
            raise InputError(
                f"{self.name}: times must be strictly increasing; times[{k + 1}] = {times[k + 1]} "
                f"<= times[{k}] = {times[k]}"
            )
        object.__setattr__(self, "times", times - times[0])
        object.__setattr__(self, "values", values)

    @property
    def dimension(self) -> int:
        """The output dimension p."""
        return int(self.values.shape[1])

    @property
    def duration(self) -> float:
        """T, seconds."""
        return float(self.times[-1])

    def __call__(self, tau: np.ndarray) -> np.ndarray:
        """``r(tau)`` for tau of shape (N,), returned as (N, p); linear between samples, clamped outside."""
        tau = np.atleast_1d(np.asarray(tau, dtype=float))
        return np.stack([np.interp(tau, self.times, self.values[:, j]) for j in range(self.dimension)], axis=1)

    @classmethod
    def from_function(cls, function, duration: float, samples: int, name: str = "reference") -> Reference:
        """Sample ``function(tau) -> (N,) or (N, p)`` at ``samples`` uniform times on ``[0, duration]``."""
        if not (np.isfinite(duration) and duration > 0):
            raise InputError(f"{name}: duration must be positive and finite, got {duration}")
        times = np.linspace(0.0, duration, int(samples))
        return cls(times=times, values=np.asarray(function(times), dtype=float), name=name)
