"""The collocation scheme: one object for the transcription's defects, every forward pass and its adjoint.

In reference time the dynamics (3) are ``dx/dtau = v g``, ``g = f(x, u, t)``.  The trapezoid
rule on the knots ``tau`` (N,), ``h_k = tau_{k+1} - tau_k``, makes each interval's defect

    d_k = x_{k+1} - x_k - a_k v_k g_k - b_k v_{k+1} g_{k+1} = 0,    a_k = b_k = h_k / 2,

so :meth:`TrapezoidScheme.weights` gives ``(a, b)`` (N-1,), (N-1,), and knot ``k+1`` follows from
knot ``k`` by solving ``d_k = 0`` for ``x_{k+1}`` (implicit in ``g_{k+1}``).  That stage solve is
Newton's method, :meth:`TrapezoidScheme.solve_stage`, with the scheme's one pair of tolerances:
it stops when ``|r|_inf <= newton_rtol (1 + |x|_inf)`` and, after ``max_newton`` iterations,
accepts a residual stalled below ``stall_rtol (1 + |x|_inf)`` (the roundoff floor of the
marionette's stiff strings: 2.1e-13 measured on the puppet, 1.0e-10 on a CMU clip), else fails.
The costate solver's forward pass (explicit ``f``), the Gauss-Newton SQP's rollout (the
implicit-affine form, ``x`` and the auxiliary ``F`` together) and the transcription's discrete
initial rollout all step through it, and the costate solver's adjoint is the exact discrete
adjoint of the same weights.

>>> import numpy as np
>>> scheme = TrapezoidScheme()
>>> a, b = scheme.weights(np.array([0.0, 0.5, 1.5]))
>>> a.tolist(), b.tolist()
([0.25, 0.5], [0.25, 0.5])
>>> # x' = -x over one step of 0.1 from x = 1: x1 = (1 - 0.05) / (1 + 0.05)
>>> z, error = scheme.solve_stage(lambda z: (z - 1.0 + 0.05 + 0.05 * z, np.eye(1) * 1.05), np.ones(1))
>>> round(float(z[0]), 12) == round(0.95 / 1.05, 12) and error <= 1e-12
True
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from workbench.errors import SolverError

__all__ = ["TrapezoidScheme", "StageNotConverged", "TRAPEZOID"]


class StageNotConverged(SolverError):
    """Newton on a stage did not reach the scheme's tolerances.

    ``error`` is the residual ``|r|_inf`` it ended at; ``reason`` one of ``"non-finite"`` (a
    diverged step: the residual is NaN or inf), ``"singular"`` (the stage Jacobian is singular)
    or ``"not converged"`` (above ``stall_rtol`` after ``max_newton`` iterations), so that a
    caller can say what happened with its own context (the knot, the system).
    """

    def __init__(self, message: str, error: float, reason: str = "not converged"):
        super().__init__(message)
        self.error = error
        self.reason = reason


@dataclass(frozen=True)
class TrapezoidScheme:
    """The trapezoid rule (see the module docstring) and its stage solver's tolerances.

    Fields:
        newton_rtol: a stage is solved when ``|r|_inf <= newton_rtol (1 + |x|_inf)``;
        stall_rtol: after ``max_newton`` iterations a residual below ``stall_rtol (1 + |x|_inf)`` is
            accepted as the roundoff floor;
        max_newton: Newton iterations per stage.
    """

    newton_rtol: float = 1e-12
    stall_rtol: float = 1e-9
    max_newton: int = 30

    name = "trapezoid"

    def weights(self, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(a, b)``, each (N-1,): ``d_k = x_{k+1} - x_k - a_k v_k g_k - b_k v_{k+1} g_{k+1}``."""
        h = np.diff(np.asarray(tau, dtype=float))
        return 0.5 * h, 0.5 * h

    def defects(self, tau: np.ndarray, x: np.ndarray, vg: np.ndarray) -> np.ndarray:
        """``d`` (N-1, n) of states ``x`` (N, n) and rates ``vg = v g`` (N, n) on the knots."""
        a, b = self.weights(tau)
        return x[1:] - x[:-1] - a[:, None] * vg[:-1] - b[:, None] * vg[1:]

    def solve_stage(
        self,
        residual: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]],
        z: np.ndarray,
        scale: Callable[[np.ndarray], float] | None = None,
    ) -> tuple[np.ndarray, float]:
        """Newton on ``residual(z) -> (r, dr/dz)`` from ``z``; ``(z, |r|_inf)`` or :class:`StageNotConverged`.

        ``scale(z)`` is the ``|x|_inf`` of the tolerances (default ``|z|_inf``).  A non-finite
        residual or a singular Jacobian fails at once.
        """
        size = (lambda v: float(np.max(np.abs(v), initial=0.0))) if scale is None else scale
        error = np.inf
        for _ in range(self.max_newton):
            r, jacobian = residual(z)
            error = float(np.max(np.abs(r), initial=0.0))
            if not np.isfinite(error):
                raise StageNotConverged("non-finite residual (a diverged step)", error, "non-finite")
            if error <= self.newton_rtol * (1.0 + size(z)):
                return z, error
            try:
                z = z - np.linalg.solve(jacobian, r)
            except np.linalg.LinAlgError:
                raise StageNotConverged("singular stage Jacobian", error, "singular") from None
        r, _ = residual(z)
        error = float(np.max(np.abs(r), initial=0.0))
        if np.isfinite(error) and error <= self.stall_rtol * (1.0 + size(z)):
            return z, error
        reason = "not converged" if np.isfinite(error) else "non-finite"
        raise StageNotConverged(f"Newton did not converge (residual {error:.3g})", error, reason)


#: the scheme every solver uses today
TRAPEZOID = TrapezoidScheme()
