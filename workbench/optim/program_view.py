"""A typed, read-only view of a transcription's program: what a structure-exploiting solver needs, and nothing else.

:class:`~workbench.optim.gauss_newton.GaussNewtonSQP` solves the same program SNOPT and IPOPT get
through Drake (``workbench/optim/transcription.py``), but by its structure: it needs the layout of
the decision vector, the blocks of the constraints (the implicit form ``A_x, A_u, A_F, R``, the
warp matrices ``B``, ``D``, the collocation scheme's defect terms), the cost's data (``Q``, ``R_u``,
``R_v``, the quadrature weights, the output warp's affine map ``A_out c + b_out``) and the simple and
general bounds.  :class:`ProgramView` holds exactly that, and :func:`program_view` is the one place
that reads a transcription's attributes to build it (``layout``, ``form``, ``tau``, ``B``, ``D``,
``weights``, ``A_out``, ``b_out``, ``prog``, ``problem``, ``bounds()``, ``target()``, ``cost()``,
``constraint_violation()``), so that a change of the transcription's internals has one place to
follow here, and the solver never tests a warp's class: the time warp answers
:meth:`~workbench.warps.time.TimeWarp.theta_bounds` (a box on ``theta``, or general rows).

Shapes: ``N`` knots, ``n`` states, ``m`` inputs, ``nF`` auxiliary values ``F`` of the implicit
form, ``p`` outputs, ``nθ`` warp parameters, ``nc`` output-warp parameters, ``num_vars`` the length
of the decision vector ``z``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from workbench.optim.linear_rows import LinearRows
from workbench.optim.schemes import CollocationScheme
from workbench.systems.base import ControlSystem, ImplicitForm
from workbench.warps.time import WarpBounds

if TYPE_CHECKING:  # the transcription imports the solver that imports this module: no runtime import
    from workbench.optim.transcription import Transcription

# ``program_view`` (the function) is not re-exported: the package attribute ``workbench.optim.program_view``
# is this module once it is imported, so a lazy re-export of the function would be shadowed by it.
__all__ = ["DecisionLayout", "ProgramView"]


def _frozen(array, dtype=float) -> np.ndarray:
    """A read-only copy: the view cannot be changed through its arrays, nor change with the transcription."""
    out = np.array(array, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class DecisionLayout:
    """Indices of each block of the decision vector ``z`` (integer arrays, read-only).

    Fields:
        x: (N, n) states; u: (N, m) inputs (an (N, 0) array without inputs); F: (N, nF) auxiliary
        values; t: (N,) system times ``w(tau_k)``; theta: (nθ,) time-warp parameters;
        c: (nc,) output-warp parameters, None without an output warp.
    """

    x: np.ndarray
    u: np.ndarray
    F: np.ndarray
    t: np.ndarray
    theta: np.ndarray
    c: np.ndarray | None

    @classmethod
    def of(cls, x, u, F, t, theta, c=None) -> DecisionLayout:
        """The layout of these index arrays, copied read-only."""
        return cls(
            x=_frozen(x, int),
            u=_frozen(u, int),
            F=_frozen(F, int),
            t=_frozen(t, int),
            theta=_frozen(theta, int),
            c=None if c is None else _frozen(c, int),
        )


@dataclass(frozen=True, eq=False)
class ProgramView:
    """The program of a transcription as a solver sees it (all arrays read-only copies).

    Dimensions: ``N``, ``n``, ``m``, ``nF``, ``num_vars``; ``layout`` (:class:`DecisionLayout`).

    Discretisation: ``tau`` (N,) knots of reference time [s], ``h`` (N-1,) their spacings,
    ``scheme`` the collocation scheme (its ``defect_terms(tau)`` give the defects' coefficients and its
    ``stages``/``solve_stage`` the causal Newton of any forward pass), ``form`` the implicit form
    ``dx/dt = A_x x + A_u u + A_F F``, ``R(x, u, t, F) = 0`` of the system, ``B`` (N, nθ) and
    ``D`` (N-1, nθ) the time warp's matrices (``v = B theta``, ``t_{k+1} - t_k = D_k theta``),
    ``x0`` (n,) the initial state.

    Cost (5)/(34)/(37): ``system`` (for ``h``, its Jacobian and a linear ``output_matrix``),
    ``weights`` (N,) the quadrature weights, ``Q`` (p, p), ``R_u`` (m, m), ``R_v`` [1/s],
    ``tracking_scale`` (``1/T`` for the averaged cost (7), else 1), ``effort`` (``"paper5"`` or
    ``"system_time_average"``), ``duration`` ``T`` [s], ``A_out`` (N, p, nc) and ``b_out`` (N, p)
    the warped reference ``A_out[k] c + b_out[k]``, ``output_warp`` (None or the warp, for its
    regulariser (37)).

    Bounds: ``lower``, ``upper`` (num_vars,) the program's simple bounds (``x_0``, ``t_0``, inputs,
    states, ``F``, ``c`` and a nonparametric ``v``); ``warp_bounds`` the rate bounds
    ``v_min <= B theta <= v_max`` as the time warp states them (a box on ``theta`` or rows);
    ``linear_rows`` the program's other linear rows over ``z`` (the input-rate bound,
    :mod:`workbench.optim.linear_rows`; none without one).

    Callables: ``cost(z)`` the program's cost by its own quadrature, ``cost_terms(e, u, v)`` its
    tracking/effort/time-warp terms, ``target(c)`` (N, p) the warped reference, and
    ``constraint_violation(z)`` the largest violation of any of the program's constraints (Drake's
    evaluation, for checks).
    """

    N: int
    n: int
    m: int
    nF: int
    num_vars: int
    layout: DecisionLayout
    tau: np.ndarray
    h: np.ndarray
    scheme: CollocationScheme
    form: ImplicitForm
    B: np.ndarray
    D: np.ndarray
    x0: np.ndarray
    system: ControlSystem
    weights: np.ndarray
    Q: np.ndarray
    R_u: np.ndarray
    R_v: float
    tracking_scale: float
    effort: str
    duration: float
    A_out: np.ndarray
    b_out: np.ndarray
    output_warp: Any | None
    lower: np.ndarray
    upper: np.ndarray
    warp_bounds: WarpBounds
    linear_rows: LinearRows
    cost: Callable[[np.ndarray], float]
    cost_terms: Callable[[np.ndarray, np.ndarray, np.ndarray], dict]
    target: Callable[[np.ndarray | None], np.ndarray]
    constraint_violation: Callable[[np.ndarray], float]

    @property
    def num_theta(self) -> int:
        return int(self.B.shape[1])


def program_view(transcription: Transcription) -> ProgramView:
    """The :class:`ProgramView` of ``transcription``: the one place that reads a transcription's attributes.

    The collocation scheme is the problem's (the one its defects were built with).  The rate bounds come
    from ``problem.time_warp.theta_bounds(tau, v_min, v_max)``; when they are a box on ``theta`` they are
    also merged into ``lower``/``upper`` (the transcription may state them as rows), so a solver holds
    them as simple bounds.
    """
    pb = transcription.problem
    system = pb.system
    tau = _frozen(transcription.tau)
    N, n, m = int(pb.num_points), int(system.num_states), int(system.num_inputs)
    form = transcription.form
    layout = transcription.layout  # already read-only (DecisionLayout.of)
    # The transcription asked the warp once; a box is among the program's bounding boxes, so in bounds().
    warp_bounds = transcription.warp_bounds
    lower, upper = transcription.bounds()
    return ProgramView(
        N=N,
        n=n,
        m=m,
        nF=int(form.num_auxiliary),
        num_vars=int(transcription.prog.num_vars()),
        layout=layout,
        tau=tau,
        h=_frozen(np.diff(tau)),
        scheme=pb.scheme,
        form=form,
        B=_frozen(transcription.B),
        D=_frozen(transcription.D),
        x0=_frozen(pb.x0),
        system=system,
        weights=_frozen(transcription.weights),
        Q=_frozen(pb.Q),
        R_u=_frozen(pb.R_u),
        R_v=float(pb.R_v),
        tracking_scale=float(pb.tracking_scale),
        effort=str(pb.effort),
        duration=float(pb.duration),
        A_out=_frozen(transcription.A_out),
        b_out=_frozen(transcription.b_out),
        output_warp=pb.output_warp,
        lower=_frozen(lower),
        upper=_frozen(upper),
        warp_bounds=warp_bounds,
        linear_rows=transcription.linear_rows,
        cost=transcription.cost,
        cost_terms=pb.quadrature_cost_terms,
        target=transcription.target,
        constraint_violation=transcription.constraint_violation,
    )
