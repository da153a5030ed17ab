"""The kernels' threads: plain Python threads, each running a kernel that releases the GIL.

A parallel kernel takes ``share = (taken, w, workers)`` as its last argument and claims its items
through atomic counters in ``taken`` (kernels.claim), so ``run`` only starts it on `workers`
threads (this one included) and waits.  Each item is done once, by whichever thread takes it,
into outputs of its own, so the results are the same on any number of threads.

Threads instead of Numba's prange: a prange loop cannot take the named tuples the kernels pass
between stages (Numba's parallel lowering accepts only arrays and scalars), and the parallel
transformation is also the slowest part of compiling a kernel.
"""
from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np

_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_lock = threading.Lock()


def count() -> int:
    """Threads to use: SHADELAB_THREADS, else the cores this process may run on."""
    env = os.environ.get("SHADELAB_THREADS")
    if env:
        return max(1, int(env))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:          # not on Linux
        return max(1, os.cpu_count() or 1)


def workers_for(items: int, grain: int = 1) -> int:
    """How many threads `items` items are worth, at least `grain` items a thread."""
    return max(1, min(count(), items // max(grain, 1)))


def run(kernel, args: tuple, workers: int) -> None:
    """kernel(*args, share) on `workers` threads, share = (taken, w, workers); returns when all are
    done (a worker's exception is raised here)."""
    taken = np.zeros(3 * workers, np.int64)
    if workers == 1:
        kernel(*args, (taken, 0, 1))
        return
    futures = [_get_pool(workers - 1).submit(kernel, *args, (taken, w, workers)) for w in range(1, workers)]
    kernel(*args, (taken, 0, workers))
    for f in futures:
        f.result()


def _get_pool(size: int) -> ThreadPoolExecutor:
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size < size:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool, _pool_size = ThreadPoolExecutor(size, thread_name_prefix="shadelab"), size
        return _pool
