"""Forward simulation of the reference-time system (3) on a grid of knots.

``dx/dtau = v(tau) f(x, u(tau), t)``, ``dt/dtau = v(tau)``, with ``u`` and ``v``
linear between knots.  Used for dynamically consistent initial guesses and by the
paper's indirect method (forward pass).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from workbench.errors import SolverError
from workbench.systems.base import ControlSystem, format_vector

__all__ = ["simulate_on_knots"]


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
    rtol: float = 1e-8,
    atol: float = 1e-10,
    method: str = "RK45",
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate (3) from ``(x0, 0)``; returns ``x`` (N, n) and ``t`` (N,) on the knots.

    Shapes: ``tau`` (N,), ``u`` (N, m), ``v`` (N,).  Raises :class:`SolverError` if the
    integrator fails, saying where, and whether ``f`` returned NaN or inf.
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
