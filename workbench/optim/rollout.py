"""Accurate re-simulation of the reference-time system (3) on a grid of knots: the continuous ODE, not the scheme.

``dx/dtau = v(tau) f(x, u(tau), t)``, ``dt/dtau = v(tau)``, with ``u`` and ``v`` linear
between knots, integrated by an adaptive Runge-Kutta method (scipy's ``solve_ivp``) to
:data:`ROLLOUT_RTOL` / :data:`ROLLOUT_ATOL`, sampled on the knots.

How it relates to the collocation scheme (:mod:`workbench.optim.schemes`): the scheme is the
*discrete* dynamics every optimiser solves (the transcription's defects, the costate solver's
forward pass and its adjoint, Gauss-Newton's rollout), with its own Newton tolerances on each
stage.  This module solves the *continuous* dynamics instead, to the integrator's tolerances,
so its knot states differ from the scheme's by the scheme's discretisation error (for the
trapezoid ``O(h^2)`` globally, ``O(h^3)`` per interval): they do not satisfy the scheme's
defects, and no gradient of this module's output is exact for the discretised cost.  It is
used where the continuous dynamics are wanted, or as the fallback where the scheme's implicit
stage cannot be solved: an initial guess's states (the transcription's
``rollout="continuous"``, or when its discrete rollout fails) and the puppet's DTW warm start.
For states on the scheme's own discrete trajectory use
:meth:`workbench.optim.costate.CostateSolver.simulate`.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from workbench.errors import SolverError
from workbench.systems.base import ControlSystem, format_vector

__all__ = ["simulate_on_knots", "ROLLOUT_RTOL", "ROLLOUT_ATOL", "ROLLOUT_METHOD"]

#: The continuous integrator's tolerances (``solve_ivp``'s per-step error control, relative and
#: absolute), not the scheme's (those are :class:`~workbench.optim.schemes.TrapezoidScheme`'s
#: ``newton_rtol``/``stall_rtol``, on the discrete defects).  The values this module has always
#: used: the integration error is then far below the trapezoid's ``O(h^2)`` discretisation error
#: at the workbench's knot spacings, so the difference to the scheme's states is the scheme's.
ROLLOUT_RTOL = 1e-8
ROLLOUT_ATOL = 1e-10
#: ``solve_ivp``'s method: explicit Runge-Kutta 4(5) (scipy's default).
ROLLOUT_METHOD = "RK45"


class _NonFinite(Exception):
    """Raised inside the right-hand side when ``f`` is NaN or inf, to stop the integrator at once.

    Left to itself the integrator cannot recover (a NaN or inf stage makes its error estimate NaN):
    it reports "Required step size is less than spacing between numbers", or, with NaN from the
    first step, its step-size update turns NaN and it never returns; neither says the dynamics were NaN.
    """

    def __init__(self, tau, t, x, u, f):
        super().__init__()
        self.tau, self.t, self.x, self.u, self.f = tau, t, x, u, f


def simulate_on_knots(
    system: ControlSystem,
    x0: np.ndarray,
    tau: np.ndarray,
    u: np.ndarray,
    v: np.ndarray,
    rtol: float = ROLLOUT_RTOL,
    atol: float = ROLLOUT_ATOL,
    method: str = ROLLOUT_METHOD,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate the continuous (3) from ``(x0, 0)``; returns ``x`` (N, n) and ``t`` (N,) on the knots.

    Shapes: ``tau`` (N,), ``u`` (N, m), ``v`` (N,).  ``rtol``, ``atol``, ``method`` are the
    continuous integrator's (see the module docstring: these states are not the scheme's).
    Raises :class:`SolverError` if the integrator fails, saying where, and whether ``f``
    returned NaN or inf.
    """
    tau = np.asarray(tau, float)
    u = np.asarray(u, float).reshape(tau.size, system.num_inputs)
    v = np.asarray(v, float).reshape(tau.size)
    n, m = system.num_states, system.num_inputs

    def u_at(s):
        return np.array([np.interp(s, tau, u[:, j]) for j in range(m)])

    def rhs(s, z):
        vs = np.interp(s, tau, v)
        us = u_at(s)
        f = np.asarray(system.f(z[:n], us, z[n]), float)
        if not np.all(np.isfinite(f)):
            raise _NonFinite(s, z[n], z[:n], us, f)
        return np.concatenate([vs * f, [vs]])

    try:
        result = solve_ivp(
            rhs,
            (tau[0], tau[-1]),
            np.concatenate([np.asarray(x0, float), [0.0]]),
            t_eval=tau,
            rtol=rtol,
            atol=atol,
            method=method,
        )
    except _NonFinite as bad:
        kind = "NaN" if np.any(np.isnan(bad.f)) else "inf"
        where = "" if np.all(np.isfinite(bad.x)) else " (the state itself is no longer finite)"
        raise SolverError(
            f"simulation of {system.name} failed: f returned {kind} at t = {bad.t:.6g} s (tau = {bad.tau:.6g} s), "
            f"x = {format_vector(bad.x)}, u = {format_vector(bad.u)}{where}"
        ) from None
    if not result.success or result.y.shape[1] != tau.size:
        # Say how far it got and how large the state had grown: a finite blow-up reads the same as stiffness.
        if result.t.size:
            reached = f" after the knot tau = {result.t[-1]:.6g} s (|x| = {np.max(np.abs(result.y[:n, -1]), initial=0.0):.3g})"
        else:
            reached = ""
        raise SolverError(f"simulation of {system.name} failed{reached}: {result.message}")
    return result.y[:n].T.copy(), result.y[n].copy()
