"""A matrix of distances between motions, one independent Dask task per pair (``workbench.study.cluster``).

``pairwise_distances(references, signals=None, method="warped", ...)`` returns ``D`` with
``D[i, j] = distance(references[i], signals[j])`` (:func:`workbench.compare.distances.distance`:
reference ``i``, re-timed signal ``j``).  With ``signals=None`` it is the square matrix of
the set with itself: the diagonal is 0 by definition (not solved) and, for a symmetric
method (``euclidean``, or ``symmetric=True``), only ``i < j`` is solved and mirrored.
A pair whose task fails is NaN in ``D`` and listed in ``failures``; a pair whose solve did not
converge (``DistanceResult.converged`` False: an iteration limit, a stall, an infeasible warp) keeps
its value in ``D`` (an upper bound at best) and is listed in ``unconverged``, never silently.
The warped distance's default solver is the DP one (:mod:`workbench.compare.warp_dp`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from workbench.compare.distances import METHODS, distance
from workbench.errors import InputError
from workbench.study.cluster import connect, run_tasks

__all__ = ["PairwiseResult", "pairwise_distances", "pair_task"]


@dataclass
class PairwiseResult:
    """Fields: ``D`` (n_ref, n_sig) distances (NaN where failed); ``exact`` the same for the
    warped method's exact re-evaluation (else equal to ``D``); ``seconds`` wall time;
    ``pairs`` tasks run; ``failures`` ``[(i, j, error)]``; ``unconverged`` ``[(i, j, status, message)]``
    of the pairs whose solve did not converge; ``solver_success`` fraction of solved pairs that
    converged."""

    D: np.ndarray
    exact: np.ndarray
    seconds: float
    pairs: int
    failures: list = field(default_factory=list)
    solver_success: float = 1.0
    unconverged: list = field(default_factory=list)

    @property
    def num_unconverged(self) -> int:
        return len(self.unconverged)


def pair_task(argument: tuple) -> dict:
    """One pair on a worker: ``(a, b, method, symmetric, options)`` -> the distance's dict."""
    a, b, method, symmetric, options = argument
    result = distance(a, b, method=method, symmetric=symmetric, **options)
    return {
        "value": result.value,
        "exact": result.exact,
        "success": result.converged,
        "status": result.status,
        "message": result.message,
        "seconds": result.seconds,
    }


def pairwise_distances(
    references: Sequence,
    signals: Sequence | None = None,
    method: str = "warped",
    symmetric: bool = False,
    scheduler: str | None = None,
    workers: int = 2,
    client=None,
    progress=None,
    **options,
) -> PairwiseResult:
    """Distances of every (reference, signal) pair on Dask; ``options`` go to the warped distance.

    ``client``: an open ``distributed.Client`` to reuse; else ``connect(scheduler, workers)``.
    ``progress(done, total)`` is called after every finished pair.
    """
    if method not in METHODS:
        raise InputError(f"unknown distance method {method!r}; choose one of {list(METHODS)}")
    refs = [np.asarray(r, float) for r in references]
    square = signals is None
    sigs = refs if signals is None else [np.asarray(s, float) for s in signals]
    if not refs or not sigs:
        raise InputError("pairwise_distances needs at least one motion on each side")
    mirrored = square and (symmetric or method == "euclidean")
    pairs = [
        (i, j)
        for i in range(len(refs))
        for j in range(len(sigs))
        if not (square and i == j) and not (mirrored and j < i)
    ]
    D = np.full((len(refs), len(sigs)), np.nan)
    exact = np.full_like(D, np.nan)
    if square:
        np.fill_diagonal(D, 0.0)
        np.fill_diagonal(exact, 0.0)
    failures = []
    successes = []
    unconverged = []

    def store(index, record):
        i, j = pairs[index]
        if record["status"] != "ok":
            failures.append((i, j, record["error"]))
        else:
            value = record["result"]
            e = value["exact"] if value["exact"] is not None else value["value"]
            D[i, j], exact[i, j] = value["value"], e
            if mirrored:
                D[j, i], exact[j, i] = value["value"], e
            successes.append(bool(value["success"]))
            if not value["success"]:
                unconverged.append((i, j, value["status"], value["message"]))
        if progress is not None:
            progress(len(successes) + len(failures), len(pairs))

    arguments = [(refs[i], sigs[j], method, symmetric, options) for i, j in pairs]
    start = time.perf_counter()
    if client is not None:
        run_tasks(client, pair_task, arguments, store)
    else:
        with connect(scheduler, workers=workers) as own:
            run_tasks(own, pair_task, arguments, store)
    return PairwiseResult(
        D=D,
        exact=exact,
        seconds=time.perf_counter() - start,
        pairs=len(pairs),
        failures=failures,
        unconverged=sorted(unconverged),
        solver_success=float(np.mean(successes)) if successes else 0.0,
    )
