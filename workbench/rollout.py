"""Forward simulation of the reference-time system (3) on a grid of knots.

``dx/dtau = v(tau) f(x, u(tau), t)``, ``dt/dtau = v(tau)``, with ``u`` and ``v``
linear between knots.  Used for dynamically consistent initial guesses and by the
paper's indirect method (forward pass).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from workbench.errors import SolverError
from workbench.systems import ControlSystem

__all__ = ["simulate_on_knots"]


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

    Shapes: ``tau`` (N,), ``u`` (N, m), ``v`` (N,).
    """
    tau = np.asarray(tau, float)
    u = np.asarray(u, float).reshape(tau.size, system.num_inputs)
    v = np.asarray(v, float).reshape(tau.size)
    n, m = system.num_states, system.num_inputs

    def u_at(s):
        return np.array([np.interp(s, tau, u[:, j]) for j in range(m)])

    def rhs(s, z):
        vs = np.interp(s, tau, v)
        return np.concatenate([vs * system.f(z[:n], u_at(s), z[n]), [vs]])

    result = solve_ivp(rhs, (tau[0], tau[-1]), np.concatenate([np.asarray(x0, float), [0.0]]),
                       t_eval=tau, rtol=rtol, atol=atol, method=method)
    if not result.success or result.y.shape[1] != tau.size:
        raise SolverError(f"simulation of {system.name} failed: {result.message}")
    return result.y[:n].T.copy(), result.y[n].copy()
