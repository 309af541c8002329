"""Control systems ``dx/dt = f(x, u, t)``, ``y = h(x)`` as the transcription sees them (paper eq. 2).

A :class:`ControlSystem` gives values and Jacobians in one call, in double
precision, so that the optimiser's constraint callbacks stay small and fast
(DEVELOPERS.md: a Python callback costs ~70 us plus ~0.1-0.2 us per Jacobian
entry, whatever it computes).

Two ways to state the dynamics, one interface:

* explicit: ``f(x, u, t)`` and its Jacobians (:meth:`ControlSystem.f_jacobians`);
* implicit-affine (:meth:`ControlSystem.implicit_form`): ``dx/dt = A_x x + A_u u + A_F F``
  where the ``n_F`` auxiliary values ``F`` solve ``R(x, u, t, F) = 0`` and ``R`` is
  affine in ``F`` with invertible ``dR/dF``.  A mechanical system uses ``F`` = the
  generalized accelerations and ``R = M(q) F + c(q, nu) - tau(q, nu, p)`` (inverse
  dynamics), so no mass matrix is ever inverted inside the optimiser.  The explicit
  form is the default implicit form ``A_F = I``, ``R = F - f(x, u, t)``.

Shapes: ``x`` (n,), ``u`` (m,), ``t`` scalar, ``y`` (p,), ``f_x`` (n, n),
``f_u`` (n, m), ``f_t`` (n,), ``h_x`` (p, n).  ``m`` may be 0 (the signal generator).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from workbench.errors import DimensionError, InputError, WorkbenchError

__all__ = [
    "ControlSystem",
    "ImplicitForm",
    "FunctionSystem",
    "check_finite",
]


def check_finite(name: str, value: np.ndarray) -> np.ndarray:
    """Return ``value`` as a float array, or raise :class:`InputError` naming ``name``."""
    array = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))
        raise InputError(f"{name} has non-finite entries (first at index {tuple(bad[0])})")
    return array


def format_vector(value, precision: int = 4) -> str:
    """A vector on one line (at most 8 entries shown), for error messages; internal, not in ``__all__``."""
    return np.array2string(
        np.asarray(value, dtype=float).ravel(),
        separator=", ",
        threshold=8,
        edgeitems=3,
        max_line_width=10**6,
        formatter={"float_kind": lambda v: f"{v:.{precision}g}"},
    )


def _conforms(array: np.ndarray, shape: tuple) -> bool:
    """``array`` has ``shape`` up to axes of length 1 (a (n, 1) f_u for m = 1, a (1,) y as a scalar).

    The workbench has always reshaped such values silently; anything else is a wrong shape.
    """
    if array.shape == tuple(shape):
        return True
    if array.size != int(np.prod(shape)):
        return False
    return array.size == 0 or np.squeeze(array).shape == tuple(d for d in shape if d != 1)


def _shaped(system: str, function: str, value, shape: tuple) -> np.ndarray:
    """``value`` as a float array of ``shape``, or a :class:`DimensionError` naming ``function``.

    Without it a wrong shape surfaces as a numpy broadcast or reshape error far from its cause.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise DimensionError(
            f"{system}: {function} returned {type(value).__name__} that is not a numeric array "
            f"of shape {tuple(shape)}: {error}"
        ) from error
    if not _conforms(array, shape):
        raise DimensionError(f"{system}: {function} returned shape {array.shape}, expected {tuple(shape)}")
    return array.reshape(shape)


@dataclass(frozen=True)
class ImplicitForm:
    """``dx/dt = A_x x + A_u u + A_F F`` with ``R(x, u, t, F) = 0`` (affine in ``F``).

    Fields:
        A_x: (n, n) matrix, A_u: (n, m), A_F: (n, n_F).
        residual: ``residual(x_sub, u, t, F) -> (R, R_x_sub, R_u, R_t, R_F)`` where
            ``x_sub = x[state_indices]``; shapes (n_F,), (n_F, len(state_indices)),
            (n_F, m), (n_F,), (n_F, n_F).
        state_indices: the entries of ``x`` that ``R`` depends on.
        uses_input / uses_time: whether ``R`` depends on ``u`` / ``t``; the
            transcription passes those variables to the callback only when true.
        residual_curvature: optional, batched over ``N`` points:
            ``residual_curvature(X_sub (N, k), U (N, m), t (N,), F (N, n_F), lam (N, n_F)) -> (N, w, w)``,
            per point the Hessian of ``lam[p]^T R`` over the residual's arguments in the order
            ``(x_sub, u if uses_input, F)`` (``w`` their count), symmetric.  The Gauss-Newton SQP's
            convexified curvature asks for it; None: it differences ``residual``'s Jacobians itself,
            one Python call per point and column.
        residual_batch: optional, batched over ``N`` points:
            ``residual_batch(X_sub (N, k), U (N, m), t (N,), F (N, n_F), jacobian) -> (R (N, n_F), blocks)``,
            ``blocks`` (N, n_F, w) per point ``[R_x_sub | R_u if uses_input | R_t if uses_time | R_F]`` when
            ``jacobian``, else None.  The Gauss-Newton SQP evaluates its constraints through it (every
            line-search trial and chord step); None: one Python call of ``residual`` per point.
    """

    A_x: np.ndarray
    A_u: np.ndarray
    A_F: np.ndarray
    residual: Callable
    state_indices: np.ndarray
    uses_input: bool
    uses_time: bool
    residual_curvature: Callable | None = None
    residual_batch: Callable | None = None

    @property
    def num_auxiliary(self) -> int:
        return int(self.A_F.shape[1])


class ControlSystem:
    """Base class: subclasses set the dimensions and implement :meth:`f_jacobians` and :meth:`h_jacobian`.

    Attributes:
        num_states (n), num_inputs (m, may be 0), num_outputs (p).
        time_varying: whether ``f`` depends on ``t`` (if not, the costate ``mu`` is 0).
        output_matrix: ``C`` (p, n) when ``h(x) = C x`` is linear, else None; a
            linear output lets the transcription keep the tracking cost quadratic.
        output_state_indices: the entries of ``x`` that ``h`` depends on.
        name: for messages.
    """

    num_states: int
    num_inputs: int
    num_outputs: int
    time_varying: bool = False
    output_matrix: np.ndarray | None = None
    name: str = "system"

    @property
    def output_state_indices(self) -> np.ndarray:
        return np.arange(self.num_states)

    # --- dynamics -------------------------------------------------------
    def f(self, x: np.ndarray, u: np.ndarray, t: float) -> np.ndarray:
        """``dx/dt``, shape (n,)."""
        return self.f_jacobians(x, u, t)[0]

    def f_jacobians(self, x, u, t):
        """``(f, f_x, f_u, f_t)`` with shapes (n,), (n, n), (n, m), (n,).

        The default derives them from :meth:`implicit_form` by the implicit
        function theorem: ``F = -R_F^{-1} R(x, u, t, 0)``, ``F_x = -R_F^{-1} R_x``.
        """
        form = self.implicit_form()
        if form is None:
            raise NotImplementedError(f"{self.name}: implement f_jacobians or implicit_form")
        x = np.asarray(x, float)
        u = np.asarray(u, float).reshape(self.num_inputs)
        idx = form.state_indices
        zero = np.zeros(form.num_auxiliary)
        R0, R_xs, R_u, R_t, R_F = form.residual(x[idx], u, t, zero)
        solve = np.linalg.solve
        F = -solve(R_F, R0)
        # R is affine in F, so R_x at the solution is R_x(F=0) + d(R_F F)/dx; re-evaluate at F.
        R1, R_xs, R_u, R_t, R_F = form.residual(x[idx], u, t, F)
        F_x = np.zeros((form.num_auxiliary, self.num_states))
        F_x[:, idx] = -solve(R_F, R_xs)
        F_u = -solve(R_F, R_u) if self.num_inputs else np.zeros((form.num_auxiliary, 0))
        F_t = -solve(R_F, R_t)
        f = form.A_x @ x + form.A_u @ u + form.A_F @ F
        f_x = form.A_x + form.A_F @ F_x
        f_u = form.A_u + form.A_F @ F_u
        f_t = form.A_F @ F_t
        return f, f_x, f_u, f_t

    def implicit_form(self) -> ImplicitForm | None:
        """The implicit-affine form; None means "use the explicit form"."""
        return None

    def f_symbolic(self, x, u, t):
        """``f`` on arrays of ``pydrake.symbolic`` expressions, or None when ``f`` cannot be written so.

        When available (and no implicit form is given) the transcription states
        ``F_k = f(x_k, u_k, t_k)`` as a Drake symbolic constraint, evaluated in C++
        with no Python callback: the small examples solve several times faster.
        """
        return None

    # --- output ---------------------------------------------------------
    def h(self, x: np.ndarray) -> np.ndarray:
        """``y``, shape (p,)."""
        return self.h_jacobian(x)[0]

    def h_jacobian(self, x):
        """``(y, h_x)`` with shapes (p,), (p, n)."""
        if self.output_matrix is None:
            raise NotImplementedError(f"{self.name}: implement h_jacobian")
        C = self.output_matrix
        return C @ np.asarray(x, float), C

    def outputs(self, X: np.ndarray, jacobian: bool = False):
        """:meth:`h` at ``N`` states ``X`` (N, n): ``Y`` (N, p), or with ``jacobian`` ``(Y, H)`` with ``H``
        (N, p, n) the :meth:`h_jacobian` at each.  The default calls :meth:`h` (or :meth:`h_jacobian`) once per state; a
        system whose solves evaluate many states overrides it with one vectorised evaluation."""
        X = np.asarray(X, float)
        if self.output_matrix is not None:
            C = np.asarray(self.output_matrix, float)
            Y = X @ C.T
            return (Y, np.broadcast_to(C, (X.shape[0],) + C.shape)) if jacobian else Y
        if not jacobian:
            return np.array([np.asarray(self.h(x), float) for x in X]).reshape(X.shape[0], self.num_outputs)
        pairs = [self.h_jacobian(x) for x in X]
        Y = np.array([np.asarray(y, float) for y, _ in pairs]).reshape(X.shape[0], self.num_outputs)
        return Y, np.array([np.asarray(h, float) for _, h in pairs]).reshape(X.shape[0], self.num_outputs, -1)

    def output_curvature(self, X: np.ndarray, G: np.ndarray) -> np.ndarray:
        """``(N, k, k)``: per point ``p`` the Hessian of ``G[p]^T h(x)`` at ``X[p]`` over
        ``x[output_state_indices]`` (``k`` of them); ``X`` (N, n), ``G`` (N, p).

        The default differences :meth:`h_jacobian` centrally (``step = 1e-5 (1 + |x_j|)``, error
        ``O(step^2)``) and symmetrises; zero for a linear output.  A system with a closed form overrides it.
        """
        X = np.asarray(X, float)
        G = np.asarray(G, float)
        out_idx = np.asarray(self.output_state_indices)
        out = np.zeros((X.shape[0], out_idx.size, out_idx.size))
        if self.output_matrix is not None:
            return out
        for k in range(X.shape[0]):
            for jpos, j in enumerate(out_idx):
                step = 1e-5 * (1 + abs(X[k, j]))
                rows = []
                for sign in (1.0, -1.0):
                    xk = X[k].copy()
                    xk[j] += sign * step
                    rows.append(G[k] @ np.asarray(self.h_jacobian(xk)[1])[:, out_idx])
                out[k, :, jpos] = (rows[0] - rows[1]) / (2 * step)
        return 0.5 * (out + np.swapaxes(out, 1, 2))

    # --- helpers --------------------------------------------------------
    def transcription_form(self) -> ImplicitForm:
        """The implicit form the transcription uses: the system's own, or ``F = f``."""
        form = self.implicit_form()
        if form is not None:
            return form
        n, m = self.num_states, self.num_inputs

        def residual(x, u, t, F):
            f, f_x, f_u, f_t = self.f_jacobians(x, u, t)
            return F - f, -f_x, -f_u, -f_t, np.eye(n)

        return ImplicitForm(
            A_x=np.zeros((n, n)),
            A_u=np.zeros((n, m)),
            A_F=np.eye(n),
            residual=residual,
            state_indices=np.arange(n),
            uses_input=m > 0,
            uses_time=self.time_varying,
        )

    def check_evaluation(self, x, u, t: float = 0.0, where: str = "") -> None:
        """Evaluate ``f``, its Jacobians, ``h`` and ``h_x`` once at ``(x, u, t)``; check shapes and finiteness.

        :class:`~workbench.optim.problem.TrackingProblem` calls it at ``(x0, u = 0, t = 0)``, so that a
        system whose functions return the wrong shape or NaN is refused in one line naming the
        function, before any solve: otherwise it surfaces as a numpy broadcast error inside a
        constraint callback, or as an integrator's "Required step size ..." with no word of NaN.
        ``where`` names the point in the messages (default: its coordinates).
        """
        n, m, p = self.num_states, self.num_inputs, self.num_outputs
        x = np.asarray(x, dtype=float).reshape(n)
        u = np.asarray(u, dtype=float).reshape(m)
        where = where or f"x = {format_vector(x)}, u = {format_vector(u)}, t = {t:g}"
        try:
            values = self.f_jacobians(x, u, t)
        except WorkbenchError:
            raise
        except Exception as error:  # a user's function: say which call failed, and where
            detail = str(error).splitlines()[0] if str(error) else ""
            raise InputError(
                f"{self.name}: evaluating f and its Jacobians at {where} failed: {type(error).__name__}: {detail}"
            ) from error
        if not isinstance(values, (tuple, list)) or len(values) != 4:
            raise DimensionError(
                f"{self.name}: f_jacobians must return (f, f_x, f_u, f_t), got {type(values).__name__}"
            )
        checked = [
            ("f", values[0], (n,)),
            ("f_x", values[1], (n, n)),
            ("f_u", values[2], (n, m)),
            ("f_t", values[3], (n,)),
        ]
        try:
            values = self.h_jacobian(x)
        except WorkbenchError:
            raise
        except Exception as error:
            detail = str(error).splitlines()[0] if str(error) else ""
            raise InputError(
                f"{self.name}: evaluating h and h_x at {where} failed: {type(error).__name__}: {detail}"
            ) from error
        if not isinstance(values, (tuple, list)) or len(values) != 2:
            raise DimensionError(f"{self.name}: h_jacobian must return (y, h_x), got {type(values).__name__}")
        checked += [("h", values[0], (p,)), ("h_x", values[1], (p, n))]
        for function, value, shape in checked:
            array = _shaped(self.name, function, value, shape)
            if not np.all(np.isfinite(array)):
                kind = "NaN" if np.any(np.isnan(array)) else "inf"
                raise InputError(f"{self.name}: {function} returned {kind} at {where}")

    def check_dimensions(self) -> None:
        for attr in ("num_states", "num_inputs", "num_outputs"):
            value = getattr(self, attr, None)
            if not isinstance(value, (int, np.integer)) or value < 0:
                raise DimensionError(f"{self.name}: {attr} must be a non-negative integer, got {value!r}")
        if self.num_states == 0 or self.num_outputs == 0:
            raise DimensionError(f"{self.name}: needs at least one state and one output")
        if self.output_matrix is not None and np.shape(self.output_matrix) != (self.num_outputs, self.num_states):
            raise DimensionError(
                f"{self.name}: output_matrix has shape {np.shape(self.output_matrix)}, "
                f"expected (num_outputs, num_states) = ({self.num_outputs}, {self.num_states})"
            )


@dataclass
class FunctionSystem(ControlSystem):
    """A system from plain Python functions (small examples, hand-written dynamics).

    ``f(x, u, t) -> (n,)`` and ``h(x) -> (p,)``.  Jacobians come from
    ``f_jac(x, u, t) -> (f_x, f_u, f_t)`` and ``h_jac(x) -> h_x`` when given, else
    by central finite differences (step ``fd_step``, relative error ~1e-10 for
    smooth O(1) functions).  ``C`` (p, n) may be given instead of ``h`` for a
    linear output.
    """

    num_states: int
    num_inputs: int
    num_outputs: int
    f_fn: Callable | None = None
    h_fn: Callable | None = None
    f_jac: Callable | None = None
    h_jac: Callable | None = None
    C: np.ndarray | None = None
    time_varying: bool = False
    name: str = "function system"
    fd_step: float = 1e-6
    output_matrix: np.ndarray | None = field(init=False, default=None)

    def __post_init__(self):
        if self.C is not None:
            self.output_matrix = np.atleast_2d(np.asarray(self.C, float))
        elif self.h_fn is None:
            raise InputError(f"{self.name}: give h_fn or C")
        if self.f_fn is None:
            raise InputError(f"{self.name}: give f_fn")
        self.check_dimensions()

    def f(self, x, u, t):
        value = self.f_fn(np.asarray(x, float), np.asarray(u, float).reshape(self.num_inputs), t)
        return _shaped(self.name, "f_fn", value, (self.num_states,))

    def f_jacobians(self, x, u, t):
        x = np.asarray(x, float)
        u = np.asarray(u, float).reshape(self.num_inputs)
        f = self.f(x, u, t)
        if self.f_jac is not None:
            n, m = self.num_states, self.num_inputs
            jacobians = self.f_jac(x, u, t)
            if not isinstance(jacobians, (tuple, list)) or len(jacobians) != 3:
                raise DimensionError(f"{self.name}: f_jac must return (f_x, f_u, f_t), got {type(jacobians).__name__}")
            f_x, f_u, f_t = jacobians
            return (
                f,
                _shaped(self.name, "f_jac's f_x", f_x, (n, n)),
                _shaped(self.name, "f_jac's f_u", f_u, (n, m)),
                _shaped(self.name, "f_jac's f_t", f_t, (n,)),
            )
        e = self.fd_step
        f_x = np.empty((self.num_states, self.num_states))
        for i in range(self.num_states):
            d = np.zeros_like(x)
            d[i] = e
            f_x[:, i] = (self.f(x + d, u, t) - self.f(x - d, u, t)) / (2 * e)
        f_u = np.empty((self.num_states, self.num_inputs))
        for i in range(self.num_inputs):
            d = np.zeros_like(u)
            d[i] = e
            f_u[:, i] = (self.f(x, u + d, t) - self.f(x, u - d, t)) / (2 * e)
        f_t = (self.f(x, u, t + e) - self.f(x, u, t - e)) / (2 * e) if self.time_varying else np.zeros(self.num_states)
        return f, f_x, f_u, f_t

    def h_jacobian(self, x):
        if self.output_matrix is not None:
            return super().h_jacobian(x)
        x = np.asarray(x, float)
        p = self.num_outputs
        y = _shaped(self.name, "h_fn", self.h_fn(x), (p,))
        if self.h_jac is not None:
            return y, _shaped(self.name, "h_jac", self.h_jac(x), (p, self.num_states))
        e = self.fd_step
        h_x = np.empty((p, self.num_states))
        for i in range(self.num_states):
            d = np.zeros_like(x)
            d[i] = e
            h_x[:, i] = (
                _shaped(self.name, "h_fn", self.h_fn(x + d), (p,)) - _shaped(self.name, "h_fn", self.h_fn(x - d), (p,))
            ) / (2 * e)
        return y, h_x
