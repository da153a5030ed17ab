"""Triangle setup: clip against near/far (and a guard band), divide by w, snap to sub-pixels.

Input: clip-space vertices (V, 4) (OpenGL: visible when -w <= x, y, z <= w) and faces.
Output: the screen vertices, and per raster triangle t (after clipping a face may give several)
its three of them:
  sv (S, 4) float64 screen vertices: x, y in whole units of 1/SUBPIXEL pixel (snapped; within the
    guard band they stay below 2**24 in size), window depth, 1 / w_clip.  Rows 0..V-1 are the
    input vertices (defined where their outcode is 0: only those are read), then CLIP_VERTICES
    rows for each face that is clipped, its clipped polygon's vertices.
  tv (T, 3) int32 the rows of sv of triangle t's vertices (a face's own vertices when unclipped)
  face (T,) int32 the face it came from (-1: an unused slot, to be skipped)
  clip_bary (T, 3, 3) rows = barycentrics of its vertices w.r.t. the face's vertices
    (only where clip_index[t] >= 0; unclipped triangles map to the face's own vertices).
Triangles index shared vertices instead of holding copies: the copies were 72 of the 104 bytes a
triangle that set-up wrote (set-up and binning of the 1M-triangle sphere from a cold cache, minima:
30-33 ms with them, 17-21 ms without).
"""
from __future__ import annotations

from .. import _kernel_cache  # noqa: F401  (drops stale Numba caches first)

import numpy as np
from numba import njit, prange

from ..conventions import SUBPIXEL
from ..schedule import claim
from .kernels import BOUNDS, TILE, add_run, bin_box, bin_triangle, depth_key, pixel_range

# guard band: |x|, |y| <= GUARD_PIXELS on screen keep every edge-function product exact in float64
GUARD_PIXELS = 32768.0


@njit(cache=True, inline="always")
def _outcode(x, y, z, w, gx, gy):
    c = 0
    if z < -w:
        c |= 1
    if z > w:
        c |= 2
    if x > gx * w:
        c |= 4
    if x < -gx * w:
        c |= 8
    if y > gy * w:
        c |= 16
    if y < -gy * w:
        c |= 32
    return c


@njit(cache=True, inline="always")
def _plane_dist(k, x, y, z, w, gx, gy):
    if k == 0:
        return z + w
    if k == 1:
        return w - z
    if k == 2:
        return gx * w - x
    if k == 3:
        return gx * w + x
    if k == 4:
        return gy * w - y
    return gy * w + y


@njit(cache=True, inline="always")
def _snap(x, y, z, w, width, height):
    """Perspective divide, viewport, snap to 1/SUBPIXEL pixel (see conventions.py).
    Returns (x, y) in sub-pixels, window depth in [0, 1], 1 / w."""
    iw = 1.0 / w
    xn, yn, zn = x * iw, y * iw, z * iw
    return (np.floor((xn + 1.0) * 0.5 * width * SUBPIXEL + 0.5), np.floor((1.0 - yn) * 0.5 * height * SUBPIXEL + 0.5),
            min(max((zn + 1.0) * 0.5, 0.0), 1.0), iw)


@njit(cache=True)
def _clip_face(clip, faces, f, code_or, gx, gy, width, height, sv, tv, face, clip_index, clip_bary, t0, b0, v0):
    """Clip face f against the planes in code_or; write its polygon's vertices at rows v0.. of sv (at
    most CLIP_VERTICES) and its fan at slots t0.. (at most MAX_PIECES)."""
    # polygon buffers: up to 3 + 6 vertices, each clip xyzw and barycentrics w.r.t. the face
    P = np.empty((12, 7))
    Q = np.empty((12, 7))
    n = 3
    for k in range(3):
        v = faces[f, k]
        for c in range(4):
            P[k, c] = clip[v, c]
        for c in range(3):
            P[k, 4 + c] = 1.0 if c == k else 0.0
    for plane in range(6):
        if not (code_or >> plane) & 1:
            continue
        m = 0
        for i in range(n):
            j = (i + 1) % n
            di = _plane_dist(plane, P[i, 0], P[i, 1], P[i, 2], P[i, 3], gx, gy)
            dj = _plane_dist(plane, P[j, 0], P[j, 1], P[j, 2], P[j, 3], gx, gy)
            if di >= 0.0:
                for c in range(7):
                    Q[m, c] = P[i, c]
                m += 1
            if (di >= 0.0) != (dj >= 0.0):
                s = di / (di - dj)
                for c in range(7):
                    Q[m, c] = P[i, c] + s * (P[j, c] - P[i, c])
                m += 1
        n = m
        for i in range(n):
            for c in range(7):
                P[i, c] = Q[i, c]
        if n < 3:
            break
    pieces = max(n - 2, 0)
    for i in range(n if pieces > 0 else 0):
        sv[v0 + i, 0], sv[v0 + i, 1], sv[v0 + i, 2], sv[v0 + i, 3] = _snap(P[i, 0], P[i, 1], P[i, 2], P[i, 3],
                                                                         width, height)
    for k in range(pieces):                 # fan of the clipped polygon
        t = t0 + k
        for q in range(3):
            i = 0 if q == 0 else k + q
            tv[t, q] = v0 + i
            for c in range(3):
                clip_bary[b0 + k, q, c] = P[i, 4 + c]
        face[t] = f
        clip_index[t] = b0 + k
    for k in range(pieces, MAX_PIECES):     # unused slots (their vertices: any valid row)
        face[t0 + k] = -1
        tv[t0 + k, 0] = tv[t0 + k, 1] = tv[t0 + k, 2] = 0


MAX_PIECES = 7   # a triangle clipped by 6 planes has at most 9 vertices: 7 fan triangles
CLIP_VERTICES = MAX_PIECES + 2


CHUNKS = 16   # faces are set up in this many chunks, shared by the workers; raster triangles keep face order


@njit(parallel=True, cache=True)
def snap_vertices(clip, width, height, code, screen):
    """Per vertex: code (V,) its outcode (0 = inside the guard band and [near, far]) and, where the
    code is 0, screen (V, 4) = its snapped (x, y) in sub-pixels, window depth and 1 / w."""
    gx = GUARD_PIXELS / (0.5 * width)
    gy = GUARD_PIXELS / (0.5 * height)
    for v in prange(clip.shape[0]):
        x, y, z, w = clip[v, 0], clip[v, 1], clip[v, 2], clip[v, 3]
        c = _outcode(x, y, z, w, gx, gy)
        code[v] = c
        if c == 0:
            screen[v, 0], screen[v, 1], screen[v, 2], screen[v, 3] = _snap(x, y, z, w, width, height)


@njit(cache=True, inline="always")
def _face_codes(faces, code, f):
    """(AND, OR) of face f's vertex outcodes: AND != 0 lies outside one plane; OR = 0 needs no clipping."""
    a, b, c = code[faces[f, 0]], code[faces[f, 1]], code[faces[f, 2]]
    return a & b & c, a | b | c


@njit(cache=True, inline="always")
def _chunk(n, c):
    """Items [lo, hi) of chunk c of n items split in CHUNKS."""
    size = (n + CHUNKS - 1) // CHUNKS
    return min(n, c * size), min(n, (c + 1) * size)


@njit(parallel=True, cache=True)
def count_slots(faces, code, chunk_t, chunk_c, workers):
    """Raster slots per chunk of faces (0 outside, 1, or MAX_PIECES for a face to clip), as prefix sums:
    chunk c writes triangles from chunk_t[c] and clip-barycentric rows from chunk_c[c] (CHUNKS + 1,).
    Returns (total slots, clip-barycentric rows).  workers: shadelab.schedule."""
    taken = np.zeros(3 * workers, np.int64)
    for w in prange(workers):
        while True:
            c = claim(taken, w, workers, CHUNKS)
            if c < 0:
                break
            lo, hi = _chunk(faces.shape[0], c)
            chunk = faces[lo:hi]   # a loop from 0 (no negative-index test) runs 3x faster here
            t = b = 0
            for f in range(chunk.shape[0]):
                c_and, c_or = _face_codes(chunk, code, f)
                if c_and == 0:
                    if c_or == 0:
                        t += 1
                    else:
                        t += MAX_PIECES
                        b += MAX_PIECES
            chunk_t[c + 1], chunk_c[c + 1] = t, b
    chunk_t[0] = chunk_c[0] = 0
    for c in range(CHUNKS):
        chunk_t[c + 1] += chunk_t[c]
        chunk_c[c + 1] += chunk_c[c]
    return chunk_t[CHUNKS], chunk_c[CHUNKS]


@njit(parallel=True, cache=True)
def emit_triangles(clip, faces, code, width, height, chunk_t, chunk_c, sv, tv, face, clip_index, clip_bary,
                   tiles_x, bounds, counts, workers):
    """Write every face's raster triangle(s) in face order (see setup_triangles); a clipped face's
    polygon vertices go to rows V + CLIP_VERTICES * j of sv (its j-th clipped face, counting by chunk).

    Binning (tiles_x > 0): also bounds (T, BOUNDS) every triangle's inclusive pixel range
    (x0, x1, y0, y1; empty when x0 > x1) and depth key (raster.kernels.depth_key), and counts
    (CHUNKS, tiles) how many triangles of each chunk meet each tile (see raster.kernels.bin_fill).
    workers: shadelab.schedule.
    """
    taken = np.zeros(3 * workers, np.int64)
    for w in prange(workers):
        while True:
            c = claim(taken, w, workers, CHUNKS)
            if c < 0:
                break
            _emit_chunk(c, clip, faces, code, width, height, chunk_t, chunk_c, sv, tv, face, clip_index,
                        clip_bary, tiles_x, bounds, counts)


@njit(cache=True)
def _emit_chunk(c, clip, faces, code, width, height, chunk_t, chunk_c, sv, tv, face, clip_index, clip_bary,
                tiles_x, bounds, counts):
    """emit_triangles' work for chunk c of the faces.
    The loop runs over the chunk's own slice and indexes with unsigned numbers: no negative-index
    tests (with them the 1M sphere's emission took 1.3-1.5x as long)."""
    gx = GUARD_PIXELS / (0.5 * width)
    gy = GUARD_PIXELS / (0.5 * height)
    V = clip.shape[0]
    lo, hi = _chunk(faces.shape[0], c)
    t, b = chunk_t[c], chunk_c[c]
    last, run = -1, 0               # bin_box's run of triangles in one tile
    if tiles_x > 0:
        counts[c, :] = 0
    chunk = faces[lo:hi]
    for f in range(chunk.shape[0]):
        i0, i1, i2 = np.uint64(chunk[f, 0]), np.uint64(chunk[f, 1]), np.uint64(chunk[f, 2])
        k0, k1, k2 = code[i0], code[i1], code[i2]
        if k0 & k1 & k2 != 0:
            continue
        u = np.uint64(t)
        if k0 | k1 | k2 == 0:
            tv[u, 0], tv[u, 1], tv[u, 2] = i0, i1, i2
            face[u] = lo + f
            clip_index[u] = -1
            if tiles_x > 0:
                ax, ay, bx, by, cx, cy = sv[i0, 0], sv[i0, 1], sv[i1, 0], sv[i1, 1], sv[i2, 0], sv[i2, 1]
                x0, x1, y0, y1 = pixel_range(min(ax, bx, cx), max(ax, bx, cx), min(ay, by, cy), max(ay, by, cy),
                                             width, height)
                last, run = bin_box(x0, x1, y0, y1, u, tiles_x, bounds, counts, c, last, run)
                depth_key(ax, ay, bx, by, cx, cy, sv[i0, 2], sv[i1, 2], sv[i2, 2], u, bounds)
            t += 1
        else:
            _clip_face(clip, faces, lo + f, k0 | k1 | k2, gx, gy, width, height, sv, tv, face, clip_index,
                       clip_bary, t, b, V + b // MAX_PIECES * CLIP_VERTICES)
            if tiles_x > 0:
                for s in range(t, t + MAX_PIECES):
                    last, run = bin_triangle(sv, tv, face, s, width, height, tiles_x, bounds, counts, c, last,
                                             run)
            t += MAX_PIECES
            b += MAX_PIECES
    if tiles_x > 0:
        add_run(counts, c, last, run)


def setup_triangles(clip, faces, width, height, ws=None, tiles_x=0):
    """See module docstring.  Returns (sv, tv, face, clip_index, clip_bary).

    Raster triangles stay in face order (a clipped face takes MAX_PIECES slots; unused
    slots have face = -1), so depth ties resolve the same on any thread count.
    ws: a workspace.Workspace to take the buffers from (default: fresh arrays).
    tiles_x > 0 (raster.kernels.setup_and_bin): also bin them to tiles; then returns
    bounds (T, BOUNDS) int32, counts (CHUNKS, tiles) and chunk_t (CHUNKS + 1,) (chunk c's triangles) too.
    """
    from numba import get_num_threads
    from ..workspace import fresh
    ws = ws or fresh()
    workers = get_num_threads()
    V, F = len(clip), len(faces)
    code = ws.get("setup.code", (V,), np.int32)
    sv = ws.get("setup.screen", (V, 4), np.float64)
    snap_vertices(clip, width, height, code, sv)
    chunk_t = ws.get("setup.chunk_t", (CHUNKS + 1,), np.int64)
    chunk_c = ws.get("setup.chunk_c", (CHUNKS + 1,), np.int64)
    T, n_bary = count_slots(faces, code, chunk_t, chunk_c, workers)
    if n_bary:                      # room for the clipped polygons' vertices
        snapped = sv
        sv = ws.get("setup.screen_clipped", (V + n_bary // MAX_PIECES * CLIP_VERTICES, 4), np.float64)
        sv[:V] = snapped
    tv = ws.get("setup.tv", (T, 3), np.int32)
    face = ws.get("setup.face", (T,), np.int32)
    clip_index = ws.get("setup.clip_index", (T,), np.int32)
    clip_bary = ws.get("setup.clip_bary", (n_bary, 3, 3), np.float64)
    bounds = ws.get("bin.bounds", (T if tiles_x else 0, BOUNDS), np.int32)
    n_tiles = tiles_x * ((height + TILE - 1) // TILE)
    counts = ws.get("bin.counts", (CHUNKS, n_tiles), np.int64)
    emit_triangles(clip, faces, code, width, height, chunk_t, chunk_c, sv, tv, face, clip_index, clip_bary,
                   tiles_x, bounds, counts, workers)
    if tiles_x:
        return sv, tv, face, clip_index, clip_bary, bounds, counts, chunk_t
    return sv, tv, face, clip_index, clip_bary
