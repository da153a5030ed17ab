"""The fast rasterizer: Numba, tiled, parallel over tiles, same output as reference.py.

Triangles are binned to TILE x TILE pixel tiles in submission order; each tile is
rasterized by one thread (depth test with exact integer edge functions and the
top-left rule; the nearest triangle wins, the earliest on equal depth), then the
winner of every pixel gets its perspective-correct barycentrics.  Tiles are
independent, so the image is the same on any number of threads.
"""
from __future__ import annotations

import functools

from .. import _kernel_cache  # noqa: F401  (drops stale Numba caches first)

import numpy as np
from numba import njit, prange

from ..conventions import HALF, SUBPIXEL
from ..lanes import block_max
from ..schedule import claim
from .fragments import Fragments

#: 64: a triangle is set up once per tile it meets, and larger tiles meet fewer (32: frames 1-17 %
#: slower, 7-10 % on average, the same bits); 128: 2-5 % faster still on the benchmark's centred
#: meshes, but up to 20 % slower on a small object in a corner at 512x512 (16 tiles: one thread gets
#: most of the work)
TILE = 64

#: bounds (T, BOUNDS) int32 per raster triangle: its pixel box (x0, x1, y0, y1; columns 0-3), then its
#: depth key (depth_key): the raster reads these 24 bytes in place of its vertices as long as it can
BOUNDS = 6
ZLO, FACING = 4, 5
#: depth key units: a window depth (in [0, 1]) z is coded as floor(z * DEPTH_STEPS), an int32
DEPTH_STEPS = 2.0 ** 30


@njit(cache=True, inline="always")
def pixel_range(minx, maxx, miny, maxy, width, height):
    """Inclusive pixel range (x0, x1, y0, y1) whose centres may lie in a box of sub-pixel
    coordinates, within the frame (empty when x0 > x1 or y0 > y1)."""
    x0 = max(0, int(np.ceil((minx - HALF) / SUBPIXEL)))
    x1 = min(width - 1, int(np.floor((maxx - HALF) / SUBPIXEL)))
    y0 = max(0, int(np.ceil((miny - HALF) / SUBPIXEL)))
    y1 = min(height - 1, int(np.floor((maxy - HALF) / SUBPIXEL)))
    return x0, x1, y0, y1


@njit(cache=True, inline="always")
def corners(tv, t):
    """The rows of sv (raster.setup) of raster triangle t's vertices, unsigned (no negative-index tests)."""
    return np.uint64(tv[t, 0]), np.uint64(tv[t, 1]), np.uint64(tv[t, 2])


@njit(cache=True, inline="always")
def vertices(sv, tv, t):
    """Raster triangle t's vertices (ax, ay, bx, by, cx, cy) in sub-pixels (whole numbers, float64:
    their edge-function products need it)."""
    i0, i1, i2 = corners(tv, t)
    return sv[i0, 0], sv[i0, 1], sv[i1, 0], sv[i1, 1], sv[i2, 0], sv[i2, 1]


@njit(cache=True, inline="always")
def depths(sv, tv, t):
    """Raster triangle t's window depths (za, zb, zc)."""
    i0, i1, i2 = corners(tv, t)
    return sv[i0, 2], sv[i1, 2], sv[i2, 2]


@njit(cache=True, inline="always")
def pixel_bounds(sv, tv, t, width, height):
    """Inclusive pixel range whose centres may lie in triangle t (empty when x0 > x1)."""
    ax, ay, bx, by, cx, cy = vertices(sv, tv, t)
    return pixel_range(min(ax, bx, cx), max(ax, bx, cx), min(ay, by, cy), max(ay, by, cy), width, height)


@njit(cache=True, inline="always")
def bin_box(x0, x1, y0, y1, t, tiles_x, bounds, counts, c, last, run):
    """bounds[t, :4] = the pixel range (x0, x1, y0, y1) of raster triangle t, and one more triangle of
    chunk c in counts[c, k] for every tile k it meets.

    A triangle inside one tile is counted in a run instead: (last, run) is the tile and the count
    of the run so far (last = -1: none), and the new pair is returned; a run is added to counts
    when another tile's begins, and the caller adds the last one (add_run).  Consecutive triangles
    mostly share a tile, and a chain of increments of one counts entry in memory cost ~2.5 of the
    24 ms of the 1M sphere's set-up and binning at 1024x1024 (with bin_fill's same chain of
    fill[k] increments).  The counts are the same."""
    bounds[t, 0], bounds[t, 1], bounds[t, 2], bounds[t, 3] = x0, x1, y0, y1
    if x0 > x1 or y0 > y1:
        return last, run
    k = one_tile(x0, x1, y0, y1, tiles_x)
    if k >= 0:
        if k == last:
            return last, run + 1
        add_run(counts, c, last, run)
        return k, 1
    for ty in range(y0 // TILE, y1 // TILE + 1):
        for tx in range(x0 // TILE, x1 // TILE + 1):
            counts[c, ty * tiles_x + tx] += 1
    return last, run


@njit(cache=True, inline="always")
def one_tile(x0, x1, y0, y1, tiles_x):
    """The tile of a non-empty pixel range (x0, x1, y0, y1) that lies inside one tile, else -1."""
    tx0, ty0 = x0 // TILE, y0 // TILE
    if x1 // TILE == tx0 and y1 // TILE == ty0:
        return ty0 * tiles_x + tx0
    return -1


@njit(cache=True, inline="always")
def add_run(counts, c, last, run):
    """bin_box's run of run triangles of chunk c in tile last (none when last < 0) into counts."""
    if last >= 0:
        counts[c, last] += run


@njit(cache=True, inline="always")
def bin_triangle(sv, tv, face, t, width, height, tiles_x, bounds, counts, c, last, run):
    """bin_box and depth_key for raster triangle t (an unused slot, face < 0, meets nothing)."""
    x0, x1, y0, y1 = 1, 0, 1, 0
    if face[t] >= 0:
        x0, x1, y0, y1 = pixel_bounds(sv, tv, t, width, height)
        ax, ay, bx, by, cx, cy = vertices(sv, tv, t)
        za, zb, zc = depths(sv, tv, t)
        depth_key(ax, ay, bx, by, cx, cy, za, zb, zc, t, bounds)
    return bin_box(x0, x1, y0, y1, t, tiles_x, bounds, counts, c, last, run)


@njit(cache=True, inline="always")
def depth_key(ax, ay, bx, by, cx, cy, za, zb, zc, t, bounds):
    """bounds[t, ZLO] and bounds[t, FACING] of raster triangle t (vertices (ax, ay), (bx, by), (cx, cy)
    in sub-pixels, window depths za, zb, zc), in DEPTH_STEPS:

    - ZLO: floor(min(za, zb, zc) * DEPTH_STEPS) - 1, so ZLO / DEPTH_STEPS (exact) is below every depth
      the triangle gives a pixel (a convex combination of za, zb, zc, rounded by ~1e-16, far less
      than the step of ~1e-9);
    - FACING: floor(za * DEPTH_STEPS) + 1, negated unless the triangle's area on the screen is
      positive (the very test the raster orients it by).

    The raster sorts a tile's triangles by FACING and skips them by ZLO without reading their vertices:
    those are a chain of dependent loads (items, then tv, then sv), which the tiles of the 1024x1024
    bunny spent ~1/6 of their time waiting on."""
    bounds[t, ZLO] = np.int32(np.floor(min(za, zb, zc) * DEPTH_STEPS)) - 1
    code = np.int32(np.floor(za * DEPTH_STEPS)) + 1
    bounds[t, FACING] = code if edge(ax, ay, bx, by, cx, cy) > 0.0 else -code


@njit(parallel=True, cache=True)
def bin_fill(bounds, tiles_x, chunk_t, counts, offsets, starts, items, workers):
    """Tile lists: items (sum of counts,) tile-major, then chunk order, so each tile's list is in
    triangle order; starts (tiles + 1,) where each tile's list starts.  Chunk c's triangles
    (chunk_t[c] to chunk_t[c + 1], counts[c, k] of them in tile k) go from offsets[c, k] on.
    workers: shadelab.schedule."""
    total = 0
    for k in range(counts.shape[1]):           # prefix sums (serial: tiles x chunks entries)
        starts[k] = total
        for c in range(counts.shape[0]):
            offsets[c, k] = total
            total += counts[c, k]
    starts[counts.shape[1]] = total
    taken = np.zeros(3 * workers, np.int64)
    for w in prange(workers):
        while True:
            c = claim(taken, w, workers, chunk_t.shape[0] - 1)
            if c < 0:
                break
            _fill_chunk(bounds, tiles_x, chunk_t[c], chunk_t[c + 1], offsets[c], items)


@njit(cache=True)
def _fill_chunk(bounds, tiles_x, t_lo, t_hi, fill, items):
    """bin_fill's work for one chunk: its triangles t_lo..t_hi - 1 into the tile lists, from fill[k] on
    in tile k (fill: its row of offsets, advanced)."""
    last, at = -1, 0        # the last single-tile triangle's tile, and its next slot (as in bin_box:
    for t in range(t_lo, t_hi):         # kept in a register, not in fill[last])
        x0, x1, y0, y1 = bounds[t, 0], bounds[t, 1], bounds[t, 2], bounds[t, 3]
        if x0 > x1 or y0 > y1:
            continue
        k = one_tile(x0, x1, y0, y1, tiles_x)
        if k >= 0:
            if k != last:
                if last >= 0:
                    fill[last] = at
                last, at = k, fill[k]
            items[at] = t
            at += 1
            continue
        for ty in range(y0 // TILE, y1 // TILE + 1):
            for tx in range(x0 // TILE, x1 // TILE + 1):
                k = ty * tiles_x + tx
                if k == last:
                    items[at] = t
                    at += 1
                else:
                    items[fill[k]] = t
                    fill[k] += 1
    if last >= 0:
        fill[last] = at


@njit(cache=True, inline="always")
def is_top_left(ax, ay, bx, by):
    """Edge a -> b of a positively oriented triangle (screen y down) is a top or a left edge."""
    return ((ay == by) & (bx > ax)) | (by < ay)


@njit(cache=True, inline="always")
def edge(ax, ay, bx, by, px, py):
    """Edge function of a -> b at p; > 0 on the inside of a positively oriented triangle."""
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


# A tile's buffers are block-major: BW x BH pixel blocks, row-major in the block, blocks
# row-major in the tile, so one block is BLOCK consecutive entries and the coverage test of a
# block is one vectorized loop of fixed length.
BW, BH = 8, 4
BLOCK = BW * BH
BLOCKS_X = TILE // BW
_LANE_X = np.array([q % BW for q in range(BLOCK)], np.float64)
_LANE_Y = np.array([q // BW for q in range(BLOCK)], np.float64)
#: triangles whose clipped pixel box has at most this many pixels are tested pixel by pixel
SMALL_BOX = 9   # (4: 10-18 % slower rasters at 1M and at 100k 512, the same elsewhere)


@njit(cache=True, inline="always")
def tile_index(tx, ty):
    """Entry of tile-local pixel (tx, ty) in a tile buffer."""
    return ((ty // BH) * BLOCKS_X + tx // BW) * BLOCK + (ty % BH) * BW + tx % BW


@njit(cache=True, inline="always")
def tile_pixel(j):
    """Tile-local pixel (tx, ty) of tile buffer entry j (the inverse of tile_index)."""
    blk, q = j // BLOCK, j % BLOCK
    return (blk % BLOCKS_X) * BW + q % BW, (blk // BLOCKS_X) * BH + q // BW


#: a tile with more triangles than this (two a pixel) is depth-tested in one pass (_raster_tile): with
#: so many sub-pixel triangles the cost is per triangle, not per pixel, and two passes were slower
#: (the 1M sphere at 512x512, 13k triangles a tile: 3-15 %); at 1024x1024 (5k a tile) they were 3-8 %
#: faster, and at 10k-100k triangles and on the bunny 10-33 %
ONE_PASS_ITEMS = 2 * TILE * TILE


@njit(cache=True, inline="always")
def _raster_tile(sv, tv, bounds, items, start, end, x_lo, y_lo, x_hi, y_hi, depth, tri):
    """Depth-test items[start:end] (raster triangles, in increasing order) into one tile's buffers.

    Each pixel gets the nearest triangle, and at equal depth the earlier one (the smallest t): the
    lexicographic least (depth, t), which the order the triangles are tested in does not change.
    They are tested in two passes (_raster_pass), one for each sign of their area on the screen
    (the two sides of a closed mesh: one faces the camera, the other faces away), the group whose
    mean depth is nearer first.  The far side of a closed mesh, half or more of its triangles,
    then lies behind pixels already drawn and is skipped a box or a block at a time, whichever way
    the mesh is wound.  A tile with more than ONE_PASS_ITEMS triangles takes them in one pass, in
    increasing t.
    """
    off = np.empty((3, BLOCK))        # per triangle: each edge function's step to every block lane
    zmax = np.full(TILE * TILE // BLOCK, np.inf)    # per block: its largest depth (or more)
    n = end - start
    if n > ONE_PASS_ITEMS:              # in one pass, in increasing t: what two would give
        _raster_pass(sv, tv, bounds, items, start, end, 1, x_lo, y_lo, x_hi, y_hi, depth, tri, off, zmax, False)
        return
    # the tile's triangles split by the sign of their area, without a branch: negative (or zero) ones
    # from the front of `split` on (in increasing t), positive ones from its end back (so in decreasing t
    # from the front); and the sums of their first vertices' depths
    # (from their depth keys: one load a triangle, beside its box; the offset 1 in |FACING| moves both
    # groups' means alike)
    split = np.empty(max(n, 1), np.int32)
    n_neg, last = 0, n - 1
    z_neg = z_pos = 0.0
    for it in range(start, end):
        t = items[it]
        facing = bounds[t, FACING]
        positive = facing > 0
        split[n_neg] = t
        split[last] = t
        za = np.float64(abs(facing))
        z_neg += 0.0 if positive else za
        z_pos += za if positive else 0.0
        n_neg += 0 if positive else 1
        last -= 1 if positive else 0
    # the group nearer on average first (split[first:stop:step] in increasing t)
    first0, stop0, step0, first1, stop1, step1 = 0, n_neg, 1, n - 1, last, -1
    if z_pos * max(n_neg, 1) < z_neg * max(n - n_neg, 1):
        first0, stop0, step0, first1, stop1, step1 = first1, stop1, step1, first0, stop0, step0
    _raster_pass(sv, tv, bounds, split, first0, stop0, step0, x_lo, y_lo, x_hi, y_hi, depth, tri, off, zmax, False)
    for bn in range(zmax.shape[0]):   # the small boxes' pixels too (the first pass kept zmax for blocks only)
        zmax[bn] = block_max(depth, bn * BLOCK, BLOCK)
    _raster_pass(sv, tv, bounds, split, first1, stop1, step1, x_lo, y_lo, x_hi, y_hi, depth, tri, off, zmax, True)


@njit(cache=True, inline="always")
def _raster_pass(sv, tv, bounds, order, first, stop, step, x_lo, y_lo, x_hi, y_hi, depth, tri, off, zmax, late):
    """One pass of _raster_tile over order[first:stop:step], raster triangles in increasing t (zero
    area covers nothing): late False for the first pass, True for the second.

    Edge functions are exact (coordinates are whole subpixels, products < 2**53), so the
    block path and the pixel-by-pixel path give the same bits.  In the first pass the buffers
    hold only earlier triangles, so strict < keeps the first on equal depth, and a winner is
    kept as max(tri, t).  The late pass meets winners of either order and compares (depth, t):
    at equal depth the smaller t wins.
    A block whose depths are all nearer than the triangle's lower depth bound (zlo, from its depth
    key) is skipped (zmax: the block's largest depth, kept after each block pass): none of its lanes
    could win, so the result is the same.  The late pass first skips a triangle so when every block
    its box meets is nearer, before it reads its vertices.
    """
    for it in range(first, stop, step):
        t = order[it]
        x0, x1 = max(bounds[t, 0], x_lo), min(bounds[t, 1], x_hi)
        y0, y1 = max(bounds[t, 2], y_lo), min(bounds[t, 3], y_hi)
        if (x0 > x1) | (y0 > y1):
            continue
        zlo = bounds[t, ZLO] * (1.0 / DEPTH_STEPS)     # below every depth it gives a pixel (depth_key)
        if late and zlo > _box_zmax(zmax, x0 - x_lo, x1 - x_lo, y0 - y_lo, y1 - y_lo):
            continue                         # all of its box is nearer already (ties lose too)
        za, zb, zc = depths(sv, tv, t)
        ax, ay, bx, by, cx, cy = vertices(sv, tv, t)
        area = edge(ax, ay, bx, by, cx, cy)
        if area == 0.0:
            continue
        if area < 0.0:                       # orient positively for the coverage test
            bx, by, cx, cy = cx, cy, bx, by
            zb, zc = zc, zb
            area = -area
        # inside: w > m, with m = -1 on top-left edges (w is a whole number: w >= 0 there)
        m0 = -1.0 if is_top_left(bx, by, cx, cy) else 0.0   # edge b->c, opposite a
        m1 = -1.0 if is_top_left(cx, cy, ax, ay) else 0.0   # edge c->a, opposite b
        m2 = -1.0 if is_top_left(ax, ay, bx, by) else 0.0   # edge a->b, opposite c
        inv_area = 1.0 / area
        d0, d1, d2 = (by - cy) * SUBPIXEL, (cy - ay) * SUBPIXEL, (ay - by) * SUBPIXEL   # per pixel in x
        e0, e1, e2 = (cx - bx) * SUBPIXEL, (ax - cx) * SUBPIXEL, (bx - ax) * SUBPIXEL   # per pixel in y
        tt = np.int32(t)
        if (x1 - x0 + 1) * (y1 - y0 + 1) <= SMALL_BOX:
            for y in range(y0, y1 + 1):
                for x in range(x0, x1 + 1):
                    px, py = x * SUBPIXEL + HALF, y * SUBPIXEL + HALF
                    inside, zz = _lane(edge(bx, by, cx, cy, px, py), edge(cx, cy, ax, ay, px, py),
                                       edge(ax, ay, bx, by, px, py), m0, m1, m2, za, zb, zc, inv_area)
                    if inside:
                        k = tile_index(x - x_lo, y - y_lo)
                        if (zz < depth[k]) | (late & (zz == depth[k]) & (tt < tri[k])):
                            depth[k] = zz
                            tri[k] = tt
            continue
        for q in range(BLOCK):
            off[0, q] = _LANE_X[q] * d0 + _LANE_Y[q] * e0
            off[1, q] = _LANE_X[q] * d1 + _LANE_Y[q] * e1
            off[2, q] = _LANE_X[q] * d2 + _LANE_Y[q] * e2
        # each edge function's largest step within a block: a block whose best lane is outside is skipped
        mx0 = max(0.0, (BW - 1) * d0) + max(0.0, (BH - 1) * e0)
        mx1 = max(0.0, (BW - 1) * d1) + max(0.0, (BH - 1) * e1)
        mx2 = max(0.0, (BW - 1) * d2) + max(0.0, (BH - 1) * e2)
        for bj in range((y0 - y_lo) // BH, (y1 - y_lo) // BH + 1):
            for bi in range((x0 - x_lo) // BW, (x1 - x_lo) // BW + 1):
                px = (x_lo + bi * BW) * SUBPIXEL + HALF
                py = (y_lo + bj * BH) * SUBPIXEL + HALF
                w0b = edge(bx, by, cx, cy, px, py)
                w1b = edge(cx, cy, ax, ay, px, py)
                w2b = edge(ax, ay, bx, by, px, py)
                if (w0b + mx0 <= m0) | (w1b + mx1 <= m1) | (w2b + mx2 <= m2):
                    continue
                bn = bj * BLOCKS_X + bi
                blk = np.uint64(bn * BLOCK)     # unsigned: no wraparound test, vectorizes
                if late:
                    if zlo > zmax[bn]:          # all of the block is nearer already (ties lose too)
                        continue
                    for q in range(BLOCK):
                        inside, zz = _lane(w0b + off[0, q], w1b + off[1, q], w2b + off[2, q], m0, m1, m2,
                                           za, zb, zc, inv_area)
                        k = blk + np.uint64(q)
                        dk, tk = depth[k], tri[k]
                        hit = inside & ((zz < dk) | ((zz == dk) & (tt < tk)))
                        # = tt if hit else tk, without a select of the loaded value (see below)
                        tri[k] = max(min(tk, tt if hit else np.int32(2147483647)), tt if hit else np.int32(-1))
                        depth[k] = min(zz if hit else np.inf, dk)
                else:
                    if zlo >= zmax[bn]:         # all of the block is nearer already
                        continue
                    for q in range(BLOCK):
                        inside, zz = _lane(w0b + off[0, q], w1b + off[1, q], w2b + off[2, q], m0, m1, m2,
                                           za, zb, zc, inv_area)
                        k = blk + np.uint64(q)
                        dk = depth[k]
                        hit = inside & (zz < dk)
                        # = (tt if hit else tri[k], zz if hit else dk), written without a select of the
                        # loaded value, which LLVM turns into masked stores (slow on AMD: ~35 % of the
                        # raster); max is exact because the buffers hold only earlier triangles
                        tri[k] = max(tri[k], tt if hit else np.int32(-1))
                        depth[k] = min(zz if hit else np.inf, dk)
                zmax[bn] = block_max(depth, blk, BLOCK)


@njit(cache=True, inline="always")
def _lane(w0, w1, w2, m0, m1, m2, za, zb, zc, inv_area):
    """A pixel point with edge functions w0, w1, w2 (opposite vertices a, b, c of a positively oriented
    triangle, whose depths are za, zb, zc): (inside all three edges, its depth).  Scalars only, so
    that it inlines into the vectorized block loops without reference counting."""
    return (w0 > m0) & (w1 > m1) & (w2 > m2), (w0 * za + w1 * zb + w2 * zc) * inv_area


@njit(cache=True, inline="always")
def _box_zmax(zmax, x0, x1, y0, y1):
    """The largest zmax of the blocks that tile-local pixels x0..x1, y0..y1 meet."""
    m = 0.0
    for bj in range(y0 // BH, y1 // BH + 1):
        for bi in range(x0 // BW, x1 // BW + 1):
            m = max(m, zmax[bj * BLOCKS_X + bi])
    return m


@njit(cache=True, inline="always")
def bary_planes(sv, tv, clip_index, clip_bary, t):
    """Perspective-correct barycentrics of raster triangle t, w.r.t. the vertices of the *face* it
    came from, as planes in a pixel point's offset (u, v) = (px - ax, py - ay) from its first vertex:

        b_j = (c_j + x_j u + y_j v) / (c + x u + y v)

    Returns (ax, ay, c, x, y, c0, x0, y0, c1, x1, y1, c2, x2, y2) for plane_bary.  The numerators
    are the edge functions E_i (E_0 = the doubled area at a, E_1 = E_2 = 0 there) times 1/w_i; the
    screen area cancels in the normalization.  A clipped triangle combines them by its clip_bary
    (its rows, face barycentrics of the clip vertices, sum to 1, so the denominator stays).
    """
    i0, i1, i2 = corners(tv, t)
    ax, ay, bx, by, cx, cy = sv[i0, 0], sv[i0, 1], sv[i1, 0], sv[i1, 1], sv[i2, 0], sv[i2, 1]
    w0, w1, w2 = sv[i0, 3], sv[i1, 3], sv[i2, 3]
    c0 = edge(bx, by, cx, cy, ax, ay) * w0
    x0, y0 = (by - cy) * w0, (cx - bx) * w0
    x1, y1 = (cy - ay) * w1, (ax - cx) * w1
    x2, y2 = (ay - by) * w2, (bx - ax) * w2
    x, y = x0 + x1 + x2, y0 + y1 + y2
    k = clip_index[t]
    if k >= 0:
        cb = clip_bary[k]
        return (ax, ay, c0, x, y,
                c0 * cb[0, 0], x0 * cb[0, 0] + x1 * cb[1, 0] + x2 * cb[2, 0], y0 * cb[0, 0] + y1 * cb[1, 0] + y2 * cb[2, 0],
                c0 * cb[0, 1], x0 * cb[0, 1] + x1 * cb[1, 1] + x2 * cb[2, 1], y0 * cb[0, 1] + y1 * cb[1, 1] + y2 * cb[2, 1],
                c0 * cb[0, 2], x0 * cb[0, 2] + x1 * cb[1, 2] + x2 * cb[2, 2], y0 * cb[0, 2] + y1 * cb[1, 2] + y2 * cb[2, 2])
    return ax, ay, c0, x, y, c0, x0, y0, 0.0, x1, y1, 0.0, x2, y2


@njit(cache=True, inline="always")
def attribute_rows(tv, clip_index, faces, face, t):
    """The vertices whose attributes raster triangle t interpolates (bary_planes' barycentrics are
    w.r.t. them), as unsigned row numbers: its own rows of sv when it is unclipped (they are its
    face's vertices: no read of face[t] and faces), else its face's vertices."""
    if clip_index[t] < 0:
        return corners(tv, t)
    f = face[t]
    return np.uint64(faces[f, 0]), np.uint64(faces[f, 1]), np.uint64(faces[f, 2])


@njit(cache=True, inline="always")
def plane_terms(pl, px, py):
    """bary_planes pl at pixel point (px, py): (denominator, numerator 0, numerator 1, numerator 2)."""
    u, v = px - pl[0], py - pl[1]
    return (pl[2] + pl[3] * u + pl[4] * v, pl[5] + pl[6] * u + pl[7] * v, pl[8] + pl[9] * u + pl[10] * v,
            pl[11] + pl[12] * u + pl[13] * v)


@njit(cache=True, inline="always")
def plane_bary(pl, px, py):
    """The barycentrics (b0, b1, b2) of bary_planes pl at pixel point (px, py)."""
    d, n0, n1, n2 = plane_terms(pl, px, py)
    r = 1.0 / d
    return n0 * r, n1 * r, n2 * r


@njit(cache=True, inline="always")
def winner_bary(sv, tv, clip_index, clip_bary, t, px, py):
    """Perspective-correct barycentrics of pixel point (px, py) w.r.t. the vertices of the *face*
    raster triangle t came from (through its clip barycentrics when it was clipped)."""
    return plane_bary(bary_planes(sv, tv, clip_index, clip_bary, t), px, py)


@njit(cache=True, inline="always")
def tile_rect(k, tiles_x, width, height):
    """Pixel rectangle (x_lo, y_lo, x_hi, y_hi, inclusive) of tile k."""
    ty, tx = k // tiles_x, k % tiles_x
    x_lo, y_lo = tx * TILE, ty * TILE
    return x_lo, y_lo, min(x_lo + TILE, width) - 1, min(y_lo + TILE, height) - 1


@njit(cache=True, inline="always")
def rasterize_tile(k, tiles_x, width, height, sv, tv, bounds, items, starts):
    """Depth-test tile k's triangles.  Returns its pixel rectangle (x_lo, y_lo, x_hi, y_hi, inclusive)
    and per tile buffer entry (TILE * TILE, see tile_index) the winning raster triangle (-1 = none) and depth."""
    x_lo, y_lo, x_hi, y_hi = tile_rect(k, tiles_x, width, height)
    depth = np.full(TILE * TILE, np.inf)
    tri = np.full(TILE * TILE, -1, np.int32)
    _raster_tile(sv, tv, bounds, items, starts[k], starts[k + 1], x_lo, y_lo, x_hi, y_hi, depth, tri)
    return x_lo, y_lo, x_hi, y_hi, tri, depth


@functools.lru_cache(maxsize=16)
def tile_order(tiles_x: int, tiles_y: int, threads: int) -> np.ndarray:
    """The tiles of each of `threads` workers (shadelab.schedule), (threads, n) int64 tile numbers,
    each run padded with -1 at its end.  Worker i's run is tile rows i, i + threads, ... (each worker
    starts all over the frame: the work of its run is about even), each row left to right
    (neighbouring tiles share triangles and frame lines, which keeps them in cache).  The parallel
    tile loops (tile_loop) hand out the entries raveled, each worker's own run first.
    Read-only and cached: a frame of 10k triangles at 512x512 spent 11 of its ~2500 us on it."""
    threads = max(int(threads), 1)
    runs = [(np.arange(first, tiles_y, threads)[:, None] * tiles_x + np.arange(tiles_x)).ravel()
            for first in range(threads)]
    order = np.full((threads, max(len(r) for r in runs)), -1, np.int64)
    for i, run in enumerate(runs):
        order[i, :len(run)] = run
    order.flags.writeable = False
    return order


@njit(parallel=True, cache=True, error_model="numpy")
def raster_tiles(sv, tv, face, clip_index, clip_bary, bounds, starts, items, tiles_x, order,
                 out_face, out_bary, out_depth):
    """Rasterize every tile (in parallel, the workers of tile_order `order` sharing them) and resolve its
    winners; writes every pixel of the outputs."""
    height, width = out_face.shape
    tiles = order.reshape(-1)
    workers = order.shape[0]
    taken = np.zeros(3 * workers, np.int64)
    for w in prange(workers):               # work sharing: see shadelab.schedule
        while True:
            i = claim(taken, w, workers, tiles.shape[0])
            if i < 0:
                break
            if tiles[i] >= 0:
                _raster_tile_out(tiles[i], sv, tv, face, clip_index, clip_bary, bounds, starts, items, tiles_x,
                                 out_face, out_bary, out_depth)


@njit(cache=True, error_model="numpy")
def _raster_tile_out(k, sv, tv, face, clip_index, clip_bary, bounds, starts, items, tiles_x, out_face, out_bary,
                     out_depth):
    """raster_tiles' work for tile k."""
    height, width = out_face.shape
    x_lo, y_lo, x_hi, y_hi, tri, depth = rasterize_tile(k, tiles_x, width, height, sv, tv, bounds, items, starts)
    for y in range(y_lo, y_hi + 1):
        for x in range(x_lo, x_hi + 1):
            j = tile_index(x - x_lo, y - y_lo)
            t = tri[j]
            if t < 0:
                out_face[y, x] = -1
                out_bary[y, x, 0] = out_bary[y, x, 1] = out_bary[y, x, 2] = 0.0
                out_depth[y, x] = 1.0
                continue
            b0, b1, b2 = winner_bary(sv, tv, clip_index, clip_bary, t, x * SUBPIXEL + HALF,
                                     y * SUBPIXEL + HALF)
            out_face[y, x] = face[t]
            out_bary[y, x, 0] = b0
            out_bary[y, x, 1] = b1
            out_bary[y, x, 2] = b2
            out_depth[y, x] = depth[j]


def setup_and_bin(clip: np.ndarray, faces: np.ndarray, width: int, height: int, ws):
    """Triangle setup and tile lists: (sv, tv, face, clip_index, clip_bary, bounds, starts, items,
    tiles_x, order), the inputs of raster_tiles and tiles.render_tiles (order: tile_order for Numba's
    current thread count)."""
    from numba import get_num_threads
    from .setup import setup_triangles
    tiles_x, tiles_y = (width + TILE - 1) // TILE, (height + TILE - 1) // TILE
    sv, tv, face, ci, cb, bounds, counts, chunk_t = setup_triangles(
        np.ascontiguousarray(clip, np.float64), np.ascontiguousarray(faces, np.int64), width, height, ws, tiles_x)
    offsets = ws.get("bin.offsets", counts.shape, np.int64)
    starts = ws.get("bin.starts", (tiles_x * tiles_y + 1,), np.int64)
    items = ws.get("bin.items", (int(counts.sum()),), np.int32)
    workers = get_num_threads()
    bin_fill(bounds, tiles_x, chunk_t, counts, offsets, starts, items, workers)
    order = tile_order(tiles_x, tiles_y, workers)
    return sv, tv, face, ci, cb, bounds, starts, items, tiles_x, order


def rasterize(clip: np.ndarray, faces: np.ndarray, width: int, height: int, ws=None) -> Fragments:
    """Clip-space vertices (V, 4) and faces (F, 3) -> Fragments of a width x height frame.

    ws: a workspace.Workspace for the buffers; the Fragments then live in it until its next
    frame.  Default: fresh arrays.
    """
    from ..workspace import fresh
    ws = ws or fresh()
    setup = setup_and_bin(clip, faces, width, height, ws)
    out = Fragments(ws.get("frag.face", (height, width), np.int32),
                    ws.get("frag.bary", (height, width, 3), np.float32),
                    ws.get("frag.depth", (height, width), np.float32))
    raster_tiles(*setup, out.face, out.bary, out.depth)
    return out
