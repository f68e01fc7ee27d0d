"""The BLAS thread limit of the refinements. SciPy's solves on tall, thin Jacobians (30,000 x 6) run faster on
one BLAS thread than on a many-core host's default. The limit is process-wide and, with OpenBLAS's own
threads, only the thread that set it may lift it (threadpoolctl's rule), so of refinements running at once
in several threads only the first sets and lifts it; the others run on whatever they find."""
from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

from threadpoolctl import threadpool_limits

_lock = threading.Lock()
_running = 0


@contextmanager
def blas_threads(count: int | None) -> Iterator[None]:
    """Run the block with the BLAS libraries (NumPy's and SciPy's OpenBLAS) on `count` threads, the caller's
    setting back afterwards; None, or another block already running: as they are."""
    global _running
    with _lock:
        first = _running == 0
        _running += 1
    try:
        if first and count is not None:
            with threadpool_limits(limits=count, user_api="blas"):
                yield
        else:
            yield
    finally:
        with _lock:
            _running -= 1
