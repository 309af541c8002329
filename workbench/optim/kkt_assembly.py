"""The Gauss-Newton SQP's KKT matrix assembled and equilibrated in one compiled pass (numba).

:class:`workbench.optim.gauss_newton._KKT` factorises ``K = [[H + delta I, J^T], [J, 0]]`` on a sparsity pattern
fixed at its first factorisation.  Each factorisation then needs, from the triplets ``(hr, hc, hd)`` of ``H`` and
``(jr, jc, jd)`` of ``J``:

- the held variables' rows and columns zeroed (their unit diagonal makes ``d_i = 0``), the switched-off constraint
  rows zeroed (their ``-1`` diagonal makes the multiplier 0);
- the values summed onto three fixed patterns: ``K``'s upper triangle in CSC (QDLDL's input), and ``H`` and ``J`` in
  CSR (the refinement's products);
- one pass of Ruiz's symmetric equilibration, ``K~ = S K S`` with ``s_i = 1 / sqrt(max_j |K_ij|)``, and the
  regularisation ``-reg`` on ``K~``'s constraint diagonal.

In numpy that took 51 ms a factorisation on the puppet's default-mesh program (2.5 M Hessian places, 0.55 M
Jacobian entries, 75,584 rows), a quarter of QDLDL's update itself (measured); :func:`assemble_kkt` does it in
one loop over the entries.  The places are found once per pattern (:func:`workbench.optim.gauss_newton._KKT._pattern`):
``k_h[e]`` is Hessian entry ``e``'s place in ``K``'s upper triangle (-1 below the diagonal: ``H`` is symmetric and
stored whole), ``k_j[e]`` Jacobian entry ``e``'s (as ``J^T``, always above), ``k_diagonal[i]`` row ``i``'s
diagonal place; ``h_h``, ``h_diagonal`` and ``j_j`` the same in the CSR patterns of ``H`` and ``J``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["assemble_kkt"]


@njit(cache=True)
def assemble_kkt(
    hr,
    hc,
    hd,
    jr,
    jc,
    jd,
    active,
    off_rows,
    delta,
    regularisation,
    k_h,
    k_j,
    k_diagonal,
    k_indices,
    k_indptr,
    h_h,
    h_diagonal,
    j_j,
    k_values,
    h_values,
    j_values,
    scale,
):
    """Fill ``k_values`` (``K~``'s upper triangle, equilibrated and regularised), ``h_values`` (``H + delta I``),
    ``j_values`` (``J``), all masked as the module docstring says, and ``scale`` (``s``, so that ``K^-1 b = S K~^-1 S
    b``); every output is overwritten.  ``active`` (n,) and ``off_rows`` (m,) are boolean; a row whose entries are
    all zero keeps ``s_i = 1``."""
    nz = active.size
    k_values[:] = 0.0
    h_values[:] = 0.0
    j_values[:] = 0.0
    for e in range(hd.size):
        if active[hr[e]] or active[hc[e]]:
            continue
        h_values[h_h[e]] += hd[e]
        if k_h[e] >= 0:
            k_values[k_h[e]] += hd[e]
    for i in range(nz):
        value = 1.0 if active[i] else delta
        h_values[h_diagonal[i]] += value
        k_values[k_diagonal[i]] += value
    for r in range(off_rows.size):
        if off_rows[r]:
            k_values[k_diagonal[nz + r]] += -1.0
    for e in range(jd.size):
        if active[jc[e]] or off_rows[jr[e]]:
            continue
        j_values[j_j[e]] += jd[e]
        k_values[k_j[e]] += jd[e]
    size = k_indptr.size - 1
    largest = np.zeros(size)
    for column in range(size):
        for place in range(k_indptr[column], k_indptr[column + 1]):
            magnitude = abs(k_values[place])
            row = k_indices[place]
            if magnitude > largest[row]:
                largest[row] = magnitude
            if magnitude > largest[column]:
                largest[column] = magnitude
    for i in range(size):
        scale[i] = 1.0 / np.sqrt(largest[i]) if largest[i] > 0.0 else 1.0
    for column in range(size):
        for place in range(k_indptr[column], k_indptr[column + 1]):
            k_values[place] *= scale[k_indices[place]] * scale[column]
    for r in range(off_rows.size):
        if not off_rows[r]:
            k_values[k_diagonal[nz + r]] -= regularisation
