"""Run a function in several threads at once and bring every result and exception back to the test.

An ``assert`` (or any exception) inside a plain ``threading.Thread`` is only reported as a warning and the
test passes; :func:`run_in_threads` re-raises the first exception in the calling thread, and a thread still
running after the timeout fails the test instead of leaving it waiting.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor, wait
from typing import Any, TypeVar

T = TypeVar("T")


def run_in_threads(target: Callable[..., T], calls: Sequence[tuple[Any, ...]], timeout: float = 120.0) -> list[T]:
    """``target(*args)`` for each ``args`` in ``calls``, all started together (one thread each); the results
    in the order of ``calls``. The first exception a call raised is raised here."""
    pool = ThreadPoolExecutor(max_workers=len(calls), thread_name_prefix="test")
    try:
        futures = [pool.submit(target, *args) for args in calls]
        _, not_done = wait(futures, timeout=timeout)
        assert not not_done, f"{len(not_done)} of {len(calls)} threads still running after {timeout} s"
        return [f.result() for f in futures]
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
