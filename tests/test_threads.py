"""Work sharing (kernels.claim, threads.run): every item is claimed exactly once, whatever the
interleaving of the workers, and the kernels that share work give the same results on any number of
threads."""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from shadelab import kernels as K
from shadelab import threads
from helpers import raster_input


@njit(cache=True)
def _claims(workers, n, turns):
    """Run claim for workers in the order `turns` (cycled) until every worker in it is refused (the
    others never run); returns per claim (worker, item) in claim order."""
    taken = np.zeros(3 * workers, np.int64)
    done = np.ones(workers, np.bool_)
    for w in turns:
        done[w] = False
    got = []
    k = 0
    while not done.all():
        w = turns[k % turns.shape[0]]
        k += 1
        if done[w]:
            continue
        i = K.claim((taken, w, workers), n)
        if i < 0:
            done[w] = True
        else:
            got.append((w, i))
    return got


def _runs(workers, n):
    return [list(range(r * n // workers, (r + 1) * n // workers)) for r in range(workers)]


@pytest.mark.parametrize("workers", [1, 2, 3, 5])
@pytest.mark.parametrize("n", [0, 1, 7, 16, 100])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_item_is_claimed_once_own_run_from_the_front_others_from_the_back(workers, n, seed):
    turns = np.random.default_rng(seed).integers(0, workers, 50 * (n + 1))
    got = _claims(workers, n, turns)
    assert sorted(i for _, i in got) == list(range(n))
    runs = _runs(workers, n)
    for w in range(workers):
        own = [i for v, i in got if v == w and i in runs[w]]
        assert own == runs[w][:len(own)]                  # its own run from the front, in order
    for r in range(workers):
        stolen = [i for v, i in got if v != r and i in runs[r]]
        assert stolen == sorted(stolen, reverse=True)     # the others take it from its back
        assert not stolen or stolen[0] == runs[r][-1]


def test_a_worker_that_never_runs_leaves_its_run_to_the_others():
    got = _claims(2, 10, np.array([0]))                   # worker 1 never claims
    # worker 0's own run 0..4 from its front, then worker 1's 5..9 from the back
    assert got == [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (0, 9), (0, 8), (0, 7), (0, 6), (0, 5)]
    got = _claims(3, 9, np.array([2]))
    assert [i for _, i in got] == [6, 7, 8, 2, 1, 0, 5, 4, 3]


@njit(cache=True, nogil=True)
def _count(n, size, hits, who, share):
    """A kernel of threads.run's kind: runs of `size` items (claim_range), each item counted."""
    lo, hi = K.claim_range(share, n, size)
    while lo < hi:
        for i in range(lo, hi):
            hits[i] += 1
            who[i] = share[1]
        lo, hi = K.claim_range(share, n, size)


@pytest.mark.parametrize("workers", [1, 2, 4, 16])
def test_threads_claim_every_item_once(workers):
    for n in (0, 5, 1000, 100_000):
        for size in (1, 7, 1024):
            hits, who = np.zeros(n, np.int64), np.full(n, -1, np.int64)
            threads.run(_count, (n, size, hits, who), workers)
            assert (hits == 1).all()
            assert ((who >= 0) & (who < workers)).all()


def test_a_workers_exception_is_raised_by_run():
    def kernel(share):
        if share[1] == 1:
            raise ValueError("worker 1 failed")
    with pytest.raises(ValueError, match="worker 1"):
        threads.run(kernel, (), 2)


def test_count_reads_shadelab_threads_at_every_call(monkeypatch):
    monkeypatch.setenv("SHADELAB_THREADS", "3")
    assert threads.count() == 3
    assert threads.workers_for(100, 10) == 3 and threads.workers_for(25, 10) == 2 and threads.workers_for(5, 10) == 1
    monkeypatch.setenv("SHADELAB_THREADS", "1")
    assert threads.count() == 1 and threads.workers_for(10 ** 6) == 1
    monkeypatch.delenv("SHADELAB_THREADS")
    assert threads.count() >= 1


@pytest.mark.parametrize("workers", [1, 3, 16])
def test_tile_loops_give_the_same_fragments_for_any_runs_and_threads(workers):
    """raster_fragments with the tiles cut into runs for 1, 3 or 16 workers (pipeline.tile_order), run
    on 1 or 2 threads (fewer threads than runs: the missing workers' runs are taken by the others):
    the reference rasterizer's fragments every time."""
    from shadelab.pipeline import rasterize, set_up, tile_order
    from shadelab.raster.fragments import Fragments
    from shadelab.workspace import fresh
    rng = np.random.default_rng(7)
    clip = np.column_stack([rng.uniform(-1.2, 1.2, (300, 2)), rng.uniform(-0.9, 0.9, 300), np.ones(300)])
    faces = rng.integers(0, 300, (400, 3))
    W, H = 150, 130
    prep = raster_input(clip, faces, W, H)
    ref = rasterize(prep, reference=True)
    for n_threads in (1, 2):
        screen, bins = set_up(prep, fresh())
        bins = bins._replace(order=tile_order(bins.tiles_x, bins.tiles_y, workers))
        frags = Fragments(np.empty((H, W), np.int32), np.empty((H, W, 3), np.float32), np.empty((H, W), np.float32))
        threads.run(K.raster_fragments, (screen, bins, (frags.face, frags.bary, frags.depth)), n_threads)
        assert np.array_equal(frags.face, ref.face)
        assert np.array_equal(frags.depth, ref.depth)
        np.testing.assert_allclose(frags.bary, ref.bary, atol=1e-6)
    assert (ref.face >= 0).mean() > 0.5
