"""A pool of worker processes that never outlives an interrupted or failed study.

``concurrent.futures.ProcessPoolExecutor`` waits, on leaving its ``with`` block, for
the tasks already running: a SIGTERM to a study then left its workers solving for
up to a minute, and killing the parent left them orphaned with the multiprocessing
resource tracker.  :func:`process_pool` instead terminates the workers at once when
the block is left by an exception (:class:`~workbench.study.cli.Interrupted`
included), and the workers ignore SIGINT, so a Ctrl-C in a terminal (sent to the
whole process group) reaches only the parent, which stops them itself.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

__all__ = ["process_pool"]


def _worker_start(initializer: Callable[[], None] | None) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if initializer is not None:
        initializer()


@contextlib.contextmanager
def process_pool(workers: int, initializer: Callable[[], None] | None = None) -> Iterator[ProcessPoolExecutor]:
    """A ``spawn`` :class:`ProcessPoolExecutor` of ``workers`` processes, terminated if the block raises."""
    pool = ProcessPoolExecutor(
        max_workers=int(workers), mp_context=get_context("spawn"), initializer=_worker_start, initargs=(initializer,)
    )
    try:
        yield pool
    except BaseException:
        # The executor's own processes; the public API has no way to stop running tasks.
        processes = list(getattr(pool, "_processes", {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for process in processes:
            if process.is_alive():
                process.terminate()
        for process in processes:
            process.join(timeout=5.0)
            if process.is_alive():
                process.kill()
                process.join(timeout=1.0)
        raise
    pool.shutdown(wait=True)
