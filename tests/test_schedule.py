"""Work sharing (shadelab.schedule): every item is claimed exactly once, whatever the interleaving of
the workers, and the parallel loops that share work give the same results on any thread count."""
from __future__ import annotations

import numba
import numpy as np
import pytest
from numba import njit, prange

from shadelab.schedule import claim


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
        i = claim(taken, w, workers, n)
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


@njit(parallel=True, cache=True)
def _count_parallel(workers, n, hits, who):
    taken = np.zeros(3 * workers, np.int64)
    for w in prange(workers):
        while True:
            i = claim(taken, w, workers, n)
            if i < 0:
                break
            hits[i] += 1
            who[i] = w


@pytest.mark.parametrize("workers", [1, 2, 4, 16])
def test_parallel_workers_claim_every_item_once(workers):
    for n in (0, 5, 1000, 100_000):
        hits, who = np.zeros(n, np.int64), np.full(n, -1, np.int64)
        _count_parallel(workers, n, hits, who)
        assert (hits == 1).all()
        assert ((who >= 0) & (who < workers)).all()


@pytest.mark.parametrize("workers", [1, 3, 16])
def test_tile_loops_give_the_same_fragments_for_any_workers_and_threads(workers):
    """raster_tiles with the tiles split for 1, 3 or 16 workers, run on 1 or 2 threads (fewer threads
    than workers: the missing workers' runs are taken by the others): the reference rasterizer's
    fragments every time."""
    from shadelab.raster.kernels import TILE, raster_tiles, setup_and_bin, tile_order
    from shadelab.raster.reference import rasterize_reference
    from shadelab.workspace import fresh
    rng = np.random.default_rng(7)
    clip = np.column_stack([rng.uniform(-1.2, 1.2, (300, 2)), rng.uniform(-0.9, 0.9, 300), np.ones(300)])
    faces = rng.integers(0, 300, (400, 3))
    W, H = 150, 130
    ref = rasterize_reference(clip, faces, W, H)
    before = numba.get_num_threads()
    try:
        for threads in (1, 2):
            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            setup = list(setup_and_bin(clip, faces, W, H, fresh()))
            setup[-1] = tile_order(setup[-2], (H + TILE - 1) // TILE, workers)
            face = np.empty((H, W), np.int32)
            bary = np.empty((H, W, 3), np.float32)
            depth = np.empty((H, W), np.float32)
            raster_tiles(*setup, face, bary, depth)
            assert np.array_equal(face, ref.face)
            assert np.array_equal(depth, ref.depth)
            np.testing.assert_allclose(bary, ref.bary, atol=1e-6)
    finally:
        numba.set_num_threads(before)
