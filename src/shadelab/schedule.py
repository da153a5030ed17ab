"""Work sharing for the parallel loops: each worker takes its own run of items from the front, then
helps the others from the backs of theirs.

Numba's prange splits its iterations into equal runs up front (with the omp and workqueue layers
`numba.set_parallel_chunksize` does not change that), so a loop waits for its slower thread: on an
uneven scene, or while the host slows one core down (a shared machine).  The loops that share work
run prange over `workers` (one per thread) and each worker claims items through atomic counters:

    taken = np.zeros(3 * workers, np.int64)
    for w in prange(workers):
        while True:
            i = claim(taken, w, workers, n)
            if i < 0:
                break
            ...item i...

Every item is still done once, by one thread, and items write disjoint outputs, so the results are
the same on any number of threads and whichever thread takes an item.  A worker that starts late
(or never: fewer threads than workers) only leaves its run to the others.
"""
from __future__ import annotations

from . import _kernel_cache  # noqa: F401  (drops stale Numba caches first)

from numba import njit
from numba.core import types
from numba.extending import intrinsic


@intrinsic
def _fetch_add(typingctx, counters, i):
    """Atomically counters[i] += 1 (counters: int64, 1-d, C-contiguous); returns the old value."""
    sig = types.int64(counters, types.int64)

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        at = builder.gep(array.data, [args[1]])
        return builder.atomic_rmw("add", at, context.get_constant(types.int64, 1), "monotonic")
    return sig, codegen


@njit(cache=True, inline="always")
def run_of(r, workers, n):
    """Worker r's own run of items 0..n-1: [lo, hi)."""
    return r * n // workers, (r + 1) * n // workers


@njit(cache=True, inline="always")
def claim(taken, w, workers, n):
    """The next item (0..n-1) for worker w of `workers`, or -1 when every item is taken.

    taken (3 * workers,) int64, zeros before the loop: per run r, the items claimed (at most its size
    succeed), then how many its own worker took from its front and the others from its back.  A
    worker claims from its own run first, then from the others' in turn, so two workers only meet
    at the end of a run."""
    for j in range(workers):
        r = (w + j) % workers
        lo, hi = run_of(r, workers, n)
        if taken[r] < hi - lo and _fetch_add(taken, r) < hi - lo:
            if j == 0:
                return lo + _fetch_add(taken, workers + r)
            return hi - 1 - _fetch_add(taken, 2 * workers + r)
    return -1
