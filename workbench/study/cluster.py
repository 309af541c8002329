"""Independent tasks on Dask (``dask.distributed``): a LocalCluster of processes, or a running cluster.

``connect(scheduler=None, workers=2)`` yields a ``distributed.Client``: with no address a
``LocalCluster`` of ``workers`` single-threaded worker processes on this machine (the
solvers hold the GIL in their Python callbacks, so one thread per process); with an
address (``tcp://host:8786``) the running cluster there, or :class:`ClusterError` after
``timeout`` seconds if it cannot be reached.

``run_tasks(client, function, arguments, on_result)`` submits ``function(arguments[i])``
for every i and calls ``on_result(i, record)`` as each finishes, in completion order.
``record`` is ``{"status": "ok", "result": ...}`` or ``{"status": "failed", "error": ...}``:
an exception inside a task is caught on the worker and recorded; a worker that dies
mid-task makes the scheduler retry the task on another worker up to
``allowed_failures`` times (default 2: a worker that dies also takes down the tasks
queued on it, so one retry would fail innocent neighbours too), then the task is
recorded failed (``KilledWorker``).  The
retry count is the scheduler's setting: ours for a LocalCluster, the remote scheduler's
own ``distributed.scheduler.allowed-failures`` otherwise.
"""

from __future__ import annotations

import contextlib
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from workbench.errors import WorkbenchError

__all__ = ["ClusterError", "connect", "run_tasks", "guarded_call"]


class ClusterError(WorkbenchError):
    """The Dask scheduler cannot be reached or the cluster cannot be started."""


@contextlib.contextmanager
def connect(
    scheduler: str | None = None, workers: int = 2, timeout: float = 10.0, allowed_failures: int = 2
) -> Iterator[Any]:
    """A ``distributed.Client`` on a running cluster (``scheduler`` address) or on a new LocalCluster."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=f"{float(timeout)}s")
        except ValueError as error:  # a malformed address: no time-out needed to know
            raise ClusterError(f"bad Dask scheduler address {scheduler!r}: {error}") from None
        except (OSError, TimeoutError) as error:
            raise ClusterError(
                f"cannot reach the Dask scheduler at {scheduler!r} within {timeout:g} s: {error}"
            ) from None
        try:
            yield client
        finally:
            client.close()
        return
    if int(workers) < 1:
        raise ClusterError(f"workers must be >= 1, got {workers}")
    # allowed-failures is read by the scheduler when it starts, so set it around the cluster's creation.
    with dask.config.set(
        {"distributed.scheduler.allowed-failures": int(allowed_failures), "distributed.worker.daemon": False}
    ):
        try:
            cluster = LocalCluster(
                n_workers=int(workers), threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=40
            )
        except Exception as error:  # noqa: BLE001 - any start-up failure is reported the same way
            raise ClusterError(f"cannot start a LocalCluster of {workers} workers: {error}") from error
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            cluster.close()


def guarded_call(function: Callable, argument: Any) -> dict:
    """Run ``function(argument)`` on a worker; an exception becomes a failed record, not a lost task."""
    start = time.perf_counter()
    try:
        result = function(argument)
    except Exception as error:  # noqa: BLE001 - recorded with its traceback, the sweep goes on
        return {
            "status": "failed",
            "error": f"{type(error).__name__}: {error}",
            "traceback": traceback.format_exc(limit=8),
            "seconds": time.perf_counter() - start,
        }
    return {"status": "ok", "result": result, "seconds": time.perf_counter() - start}


def run_tasks(
    client,
    function: Callable,
    arguments: Sequence[Any],
    on_result: Callable[[int, dict], None],
    keys: Sequence[str] | None = None,
) -> None:
    """Submit every task, then hand each record to ``on_result(index, record)`` as it completes."""
    from distributed import as_completed

    futures = {}
    for index, argument in enumerate(arguments):
        key = None if keys is None else str(keys[index])
        future = client.submit(guarded_call, function, argument, key=key, pure=False)
        futures[future] = index
    try:
        for future in as_completed(list(futures)):
            index = futures[future]
            try:
                record = future.result()
            except Exception as error:  # noqa: BLE001 - KilledWorker and the like: the worker, not the task
                record = {"status": "failed", "error": f"{type(error).__name__}: {error}", "seconds": None}
            on_result(index, record)
            future.release()
    finally:
        for future in futures:
            future.cancel()
