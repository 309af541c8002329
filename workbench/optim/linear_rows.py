"""General linear rows ``lower <= A z <= upper`` of a transcribed program, and the input-rate bound that makes them.

A program's bounding boxes bound one variable each; a servo's acceleration limit couples two
inputs and two times.  With the inputs ``u_j`` on the scheme's points and the system times
``t_j = w(tau_j)`` both decision variables, the bound ``|du/dt| <= a`` on the chord between
consecutive points is linear::

    -inf <= u_{j+1,i} - u_{j,i} - a_i (t_{j+1} - t_j) <= 0
       0 <= u_{j+1,i} - u_{j,i} + a_i (t_{j+1} - t_j) <= inf          j = 0..N-2, i = 0..m-1

so ``2 (N - 1) m`` rows of four entries each.  On the trapezoid (``u`` linear between knots) and
in system time this is the rate bound exactly; on Hermite-Simpson the points are the knots and
midpoints, so it bounds each half-interval's chord (the quadratic's end slopes may exceed it by
up to a factor of three where it bends: the summary's peak is measured on the same chords).

The transcription adds the rows to the Drake program as one sparse linear constraint (SNOPT and
IPOPT see them as linear rows), and the Gauss-Newton SQP holds them in its active set with the
warp's rows (:mod:`workbench.optim.gauss_newton`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["LinearRows", "input_rate_rows", "clip_to_rate"]


@dataclass(frozen=True, eq=False)
class LinearRows:
    """Rows ``lower <= A z <= upper`` over the whole decision vector ``z``.

    Fields: ``A`` (r, num_vars) CSR; ``lower``, ``upper`` (r,) (``-inf``/``inf`` for a one-sided row);
    ``labels`` (r,) what each row bounds, for messages (``"u[3] rate, points 7-8"``); ``weights`` (r,) the
    reference time [s] each row stands for (its interval), so that a barrier ``sum_r weights_r log s_r`` on
    the rows approximates an integral and reads the same on every mesh (None: ones).
    """

    A: sp.csr_matrix
    lower: np.ndarray
    upper: np.ndarray
    labels: tuple[str, ...] = ()
    weights: np.ndarray | None = None

    @classmethod
    def empty(cls, num_vars: int) -> LinearRows:
        return cls(sp.csr_matrix((0, num_vars)), np.zeros(0), np.zeros(0), (), np.zeros(0))

    @property
    def row_weights(self) -> np.ndarray:
        return np.ones(self.num_rows) if self.weights is None else np.asarray(self.weights, float)

    @property
    def num_rows(self) -> int:
        return int(self.A.shape[0])

    def violations(self, z: np.ndarray) -> np.ndarray:
        """(r,) how far each row is outside its bounds at ``z`` (0 inside)."""
        if not self.num_rows:
            return np.zeros(0)
        values = self.A @ np.asarray(z, float)
        with np.errstate(invalid="ignore"):
            return np.maximum(np.maximum(self.lower - values, values - self.upper), 0.0)

    def violation(self, z: np.ndarray) -> float:
        """The largest violation of any row at ``z`` (0 inside every row)."""
        return float(np.max(self.violations(z), initial=0.0))

    def worst(self, z: np.ndarray) -> str:
        """``"<label>: <violation>"`` of the worst row at ``z``, for an error message."""
        violations = self.violations(z)
        r = int(np.argmax(violations))
        return f"{self.labels[r] if self.labels else f'row {r}'} by {violations[r]:.3g}"


def input_rate_rows(
    u_index: np.ndarray, t_index: np.ndarray, rate_max: np.ndarray, num_vars: int, tau: np.ndarray | None = None
) -> LinearRows:
    """The rows of ``|u_{j+1,i} - u_{j,i}| <= rate_max_i (t_{j+1} - t_j)`` (module docstring).

    ``u_index`` (N, m) and ``t_index`` (N,) are the positions of ``u`` and ``t`` in ``z``; ``rate_max``
    (m,) in input units per second of system time (``inf`` leaves that input's rate free); ``tau`` (N,)
    the points, for the rows' weights (their intervals ``tau_{j+1} - tau_j``; None: ones).  Rows come
    in pairs per interval and input: the upper side (``<= 0``) then the lower one (``>= 0``).

    >>> rows = input_rate_rows(np.array([[0], [1]]), np.array([2, 3]), np.array([2.0]), 4)
    >>> rows.A.toarray()
    array([[-1.,  1.,  2., -2.],
           [-1.,  1., -2.,  2.]])
    >>> rows.violation(np.array([0.0, 1.0, 0.0, 0.25]))  # |du| = 1 > 2 x 0.25
    0.5
    """
    u_index = np.asarray(u_index, int)
    t_index = np.asarray(t_index, int).reshape(-1)
    N, m = u_index.shape
    rate_max = np.broadcast_to(np.asarray(rate_max, float), (m,))
    inputs = np.flatnonzero(np.isfinite(rate_max))
    if N < 2 or inputs.size == 0:
        return LinearRows.empty(num_vars)
    j = np.repeat(np.arange(N - 1), inputs.size)  # (pairs,) the interval of each (interval, input) pair
    i = np.tile(inputs, N - 1)
    a = rate_max[i]
    columns = np.stack([u_index[j + 1, i], u_index[j, i], t_index[j + 1], t_index[j]], axis=1)  # (pairs, 4)
    upper_side = np.stack([np.ones_like(a), -np.ones_like(a), -a, a], axis=1)
    lower_side = np.stack([np.ones_like(a), -np.ones_like(a), a, -a], axis=1)
    pairs = j.size
    rows = np.repeat(np.arange(2 * pairs), 4)
    data = np.stack([upper_side, lower_side], axis=1).reshape(-1)  # row 2k upper side, 2k+1 lower side
    cols = np.repeat(columns, 2, axis=0).reshape(-1)
    A = sp.csr_matrix((data, (rows, cols)), shape=(2 * pairs, num_vars))
    lower = np.tile([-np.inf, 0.0], pairs)
    upper = np.tile([0.0, np.inf], pairs)
    labels = tuple(
        f"u[{ii}] rate {side}, points {jj}-{jj + 1}"
        for jj, ii in zip(j, i)
        for side in ("above +rate_max", "below -rate_max")
    )
    weights = np.ones(2 * pairs) if tau is None else np.repeat(np.diff(np.asarray(tau, float))[j], 2)
    return LinearRows(A, lower, upper, labels, weights)


def clip_to_rate(u: np.ndarray, t: np.ndarray, rate_max: np.ndarray | float, margin: float = 0.98) -> np.ndarray:
    """``u`` (N, m) with every chord's rate brought within ``margin rate_max``, forward from ``u_0``.

    ``u'_{j+1} = u'_j + clip(u_{j+1} - u'_j, -r_j, r_j)``, ``r_j = margin rate_max (t_{j+1} - t_j)``: the
    nearest input, greedily, that is strictly inside the input-rate rows (a barrier's start must be), e.g.
    an answer interpolated onto a finer mesh, whose sub-chords of a quadratic may be steeper than its chords.

    >>> clip_to_rate(np.array([[0.0], [1.0], [1.0]]), np.array([0.0, 0.1, 0.2]), np.array([2.0]), margin=1.0)[:, 0]
    array([0. , 0.2, 0.4])
    """
    u = np.array(u, dtype=float, copy=True)
    dt = np.diff(np.asarray(t, float))
    rate_max = np.broadcast_to(np.asarray(rate_max, float), (u.shape[1],))
    for j in range(dt.size):
        limit = margin * rate_max * dt[j]
        u[j + 1] = u[j] + np.clip(u[j + 1] - u[j], -limit, limit)
    return u
