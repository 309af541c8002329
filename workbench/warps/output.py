"""What every output warp offers the transcription (paper section 3, eqs. 34-35).

An *output warp* is a homeomorphism ``s = phi_s(c)`` of the output space
``R^p`` chosen by the parameters ``c`` (nc,).  The reference the system tracks
is ``r = s o r_bar`` and the tracking part of the cost (34), in quadrature form
over the reference samples ``r_bar_k`` with weights ``w_k``, is::

    J_track(c) = sum_k w_k ||y_k - s_c(r_bar_k)||_Q^2,   ||e||_Q^2 = e^T Q e.

Both warps of the paper (affine, eq. 36; piecewise affine, eq. 47) are *linear
in c* for fixed samples, ``s_c(r_bar_k) = A[k] @ c + b[k]``
(:meth:`OutputWarp.linear_map`), so the transcription keeps ``J_track`` quadratic
in ``c``.

The shared interface (each concrete warp is a small frozen dataclass):

==========================================  ======================================
``num_parameters``                          nc
``output_dimension``                        p
``initial_parameters() -> (nc,)``           the identity warp
``apply(c, r_bar (N, p)) -> (N, p)``        ``s_c(r_bar_k)``
``linear_map(r_bar) -> (A (N,p,nc), b)``    ``s_c(r_bar_k) = A[k] @ c + b[k]``
``regularizer(c) -> (value, grad (nc,))``   ``J_outwarp`` (37) or (48)
``tracking_cost(c, r_bar, y, Q, w)``        ``J_track`` above
``tracking_gradient(c, r_bar, y, Q, w)``    (40)-(41) or (51), shape (nc,)
``bijectivity(c) -> BijectivityReport``     the simplex orientation test
``is_bijective(c) -> bool``                 ``bijectivity(c).bijective``
==========================================  ======================================
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass

import numpy as np

from workbench.errors import DimensionError, InputError
from workbench.systems.base import check_finite

__all__ = [
    "OutputWarp",
    "BijectivityReport",
    "check_samples",
    "check_weight_matrix",
]


@dataclass(frozen=True)
class BijectivityReport:
    """Whether a warp stayed a bijection, simplex by simplex.

    For each p-simplex ``i`` the *signed volume ratio* is
    ``det(E_R^i) / det(E_S^i)`` with ``E^i = [v_1 - v_0, ..., v_p - v_0]`` the
    edge matrix of the output (R) and input (S) simplex: the determinant of the
    affine map on that simplex.  An affine warp is one "simplex" with ratio
    ``det(M)``.

    Fields:
        bijective: the warp's verdict (see the warp's ``bijectivity`` docstring).
        min_volume_ratio: smallest signed volume ratio (dimensionless when input
            and output share units); negative means some simplex flipped.
        num_flipped: simplices whose orientation reversed (ratio < 0, not collapsed).
        num_collapsed: simplices whose output has (numerically) zero volume.
        num_simplices: simplices tested.
    """

    bijective: bool
    min_volume_ratio: float
    num_flipped: int
    num_collapsed: int
    num_simplices: int

    def as_dict(self) -> dict:
        """Plain types, for ``write_json``."""
        d = asdict(self)
        d["bijective"] = bool(d["bijective"])
        d["min_volume_ratio"] = float(d["min_volume_ratio"])
        return d


def check_samples(name: str, r_bar, p: int) -> np.ndarray:
    """``r_bar`` as a finite float array of shape (N, p); (p,) is accepted as N = 1."""
    array = check_finite(name, r_bar)
    if array.ndim == 1 and array.shape[0] == p:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != p:
        raise DimensionError(f"{name} has shape {np.shape(r_bar)}, expected (N, {p})")
    return array


def check_weight_matrix(name: str, Q, p: int) -> np.ndarray:
    """A symmetric (p, p) weight matrix (``Q`` of (34), ``K`` of (48)).

    Symmetry is required because the gradients (40), (41), (49)-(51) are written
    for ``||e||_Q^2 = e^T Q e`` with ``Q = Q^T`` (``2 Q e``, not ``(Q + Q^T) e``).
    """
    array = check_finite(name, Q)
    if array.shape != (p, p):
        raise DimensionError(f"{name} has shape {array.shape}, expected ({p}, {p})")
    scale = max(1.0, float(np.max(np.abs(array))))
    if np.max(np.abs(array - array.T)) > 1e-12 * scale:
        raise InputError(f"{name} must be symmetric")
    return array


class OutputWarp(ABC):
    """Base class of the output warps; concrete warps are frozen dataclasses."""

    @property
    @abstractmethod
    def num_parameters(self) -> int:
        """nc, the length of the parameter vector ``c``."""

    @property
    @abstractmethod
    def output_dimension(self) -> int:
        """p, the dimension of the output space the warp acts on."""

    @abstractmethod
    def initial_parameters(self) -> np.ndarray:
        """The parameters of the identity warp, shape (nc,)."""

    @abstractmethod
    def apply(self, c, r_bar) -> np.ndarray:
        """``s_c(r_bar_k)`` for each row of ``r_bar`` (N, p); returns (N, p)."""

    @abstractmethod
    def linear_map(self, r_bar) -> tuple[np.ndarray, np.ndarray]:
        """``(A (N, p, nc), b (N, p))`` with ``s_c(r_bar_k) = A[k] @ c + b[k]`` for every c."""

    @abstractmethod
    def regularizer(self, c) -> tuple[float, np.ndarray]:
        """``(J_outwarp(c), grad (nc,))``."""

    @abstractmethod
    def tracking_gradient(self, c, r_bar, y, Q, weights) -> np.ndarray:
        """Gradient of :meth:`tracking_cost` with respect to ``c``, shape (nc,)."""

    @abstractmethod
    def bijectivity(self, c) -> BijectivityReport:
        """The bijectivity test of the warp with parameters ``c``."""

    def is_bijective(self, c) -> bool:
        """``bijectivity(c).bijective``."""
        return bool(self.bijectivity(c).bijective)

    # --- shared helpers -------------------------------------------------
    def check_parameters(self, c) -> np.ndarray:
        """``c`` as a finite float vector of length nc, or a clear error."""
        array = check_finite("c (output-warp parameters)", c)
        if array.shape != (self.num_parameters,):
            raise DimensionError(
                f"c (output-warp parameters) has shape {array.shape}, expected ({self.num_parameters},)"
            )
        return array

    def check_initial_parameters(self, c, field: str = "InitialGuess.c") -> np.ndarray:
        """An initial ``c`` (given as ``field``) checked like :meth:`check_parameters`, and also invertible.

        A warp that has collapsed (a singular ``M``, a flat simplex) is no homeomorphism (36), its
        conditioning term (37) is infinite, and a solver started there either ignores it (SNOPT with
        a zero conditioning weight) or fails with no word of the reason (Gauss-Newton's cost 1e20):
        so it is refused here, naming ``field``, before any solve.  A reflection (``det M < 0``) or
        flipped simplices are accepted: a warm start may legitimately carry them.
        """
        try:
            c = self.check_parameters(c)
        except InputError as error:
            raise type(error)(f"{field}: {error}") from None
        report = self.bijectivity(c)
        if report.num_collapsed:
            what = (
                f"the affine map M is singular (det M = {report.min_volume_ratio:.3g})"
                if report.num_simplices == 1
                else f"{report.num_collapsed} of its {report.num_simplices} simplices have collapsed"
            )
            raise InputError(f"{field}: the initial output warp is not invertible: {what}")
        try:
            self.regularizer(c)
        except InputError as error:
            raise InputError(f"{field}: the output-warp regulariser is undefined at the initial c: {error}") from None
        return c

    def check_tracking_arguments(self, c, r_bar, y, Q, weights):
        """Validated ``(c, r_bar (N, p), y (N, p), Q (p, p), weights (N,))``."""
        p = self.output_dimension
        c = self.check_parameters(c)
        r_bar = check_samples("r_bar", r_bar, p)
        y = check_samples("y", y, p)
        if y.shape != r_bar.shape:
            raise DimensionError(f"y has shape {y.shape} but r_bar has shape {r_bar.shape}")
        Q = check_weight_matrix("Q", Q, p)
        weights = check_finite("weights", weights)
        if weights.shape != (r_bar.shape[0],):
            raise DimensionError(f"weights has shape {weights.shape}, expected ({r_bar.shape[0]},)")
        if np.any(weights < 0):
            raise InputError(
                f"weights must be non-negative (quadrature weights); weights[{int(np.argmin(weights))}] < 0"
            )
        return c, r_bar, y, Q, weights

    def tracking_cost(self, c, r_bar, y, Q, weights) -> float:
        """``sum_k w_k ||y_k - s_c(r_bar_k)||_Q^2``: the quadrature of the first integrand term of (34)."""
        c, r_bar, y, Q, weights = self.check_tracking_arguments(c, r_bar, y, Q, weights)
        e = y - self.apply(c, r_bar)
        return float(np.einsum("k,ki,ij,kj->", weights, e, Q, e))
