"""The fast path: rasterize a tile, then shade its winners while they are in cache.

Same results as raster.kernels.raster_tiles -> Fragments -> shading.shade_* -> resolve
(tests compare them): it calls the very same tile rasterizer, barycentric resolve
and per-sample shading functions, but never writes Fragments for the whole frame.
With one sample per pixel it writes the final clamped pixels (background included);
with supersampling it writes the sample colours and face ids for shading.resolve.

Phong pixels are lit in batches (lighting.shade_batch: one pass per step over up to
BATCH pixels of one object and material, which LLVM vectorizes); materials with a
normal map and tangent-space lighting take phong_pixel one pixel at a time.  Positions
and normals (Phong) and plain Gouraud colours are interpolated through per-triangle planes
(raster.kernels.bary_planes), set up once per triangle and tile (the fused paths keep them in a
small cache, _plane_cache: plain Gouraud reads it at every pixel, Phong at each new run of a
triangle's pixels; the batched paths set them up per run).  Plain Gouraud evaluates its planes in
SIMD lanes (shadelab.lanes: a pixel's four planes at once, or a block row of one triangle).  For Phong the
divisions and square roots run in straight loops of their own, ahead of the batched
lighting.  Two common cases skip the tile's list of covered entries: plain Gouraud colours
are interpolated and written in the tile's pixel loop itself, and when all of a tile's
pixels show one object and one plain material without a diffuse map, the pixel loop
interpolates Phong's positions and normals straight into the batch buffer (10-30 % faster tiles).
Flat frames with many faces per sample are rasterized ahead (raster_winners, driven by
pipeline.raster_ahead) so that only the faces that win a pixel are lit; render_tiles then
shades from the stored winners.  A tile that no triangle meets is only filled with the
background (_empty_tile).
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .lighting import BATCH_ROWS, DIFFUSE_MAP, shade_batch
from .lanes import PLANES, ROW, color4, keep_planes, row8
from .lights import LIGHT_FIELDS
from .raster.kernels import (BLOCK, BLOCKS_X, BW, BH, HALF, SUBPIXEL, TILE, attribute_rows, bary_planes,
                             plane_terms, rasterize_tile, tile_pixel, tile_rect)
from .schedule import claim
from .shading import gouraud_pixel, phong_pixel, plain_normal, sample_texture, uses_maps, uses_plain

FLAT, GOURAUD, PHONG = 0, 1, 2   # as prepare.FLAT, GOURAUD, PHONG
# _NOT_INLINED: the helpers that a pixel loop calls with an array (_put, _plane_entry, _keep,
# _kept_planes, _kept_planes3, _put32, lanes.keep_planes) are plain Numba functions, not inline="always".  Numba inlines at the
# level of its IR and copies the array into a variable of the helper, with a reference-count
# increment and decrement (two calls of NRT_incref / NRT_decref per pixel, which its pruning
# misses in these loops); a plain function gets the array as a borrowed argument, and LLVM still
# inlines it, without the calls.  Plain Gouraud tiles: 16-30 % faster, Phong 5-15 %, the same bits.
BATCH = 256                      # pixels per lighting batch
PAD = 24                         # extra entries per buffer row: rows 2**k bytes apart share cache sets
# rows of a tile's batch buffer
_POS, _NRM, _TEX, _OUT, _TMP = 0, 3, 6, 9, 18
_ROWS = _TMP + BATCH_ROWS


@njit(parallel=True, cache=True)
def raster_winners(sv, tv, face, bounds, starts, items, tiles_x, order, width, height, winners, mark):
    """Rasterize every tile ahead of shading: winners (tiles, TILE * TILE) int32 gets each tile's
    winning raster triangles (rasterize_tile's buffer, -1 = none), and mark (F,) uint8 is set to 1
    for the faces that win a pixel (it is not cleared here).  Then flat lights only those
    (shading.light_faces) before render_tiles shades from winners."""
    tiles = order.reshape(-1)
    workers = order.shape[0]
    taken = np.zeros(3 * workers, np.int64)
    for w in prange(workers):               # work sharing: see shadelab.schedule
        while True:
            i = claim(taken, w, workers, tiles.shape[0])
            if i < 0:
                break
            if tiles[i] >= 0:
                _winners_tile(tiles[i], sv, tv, face, bounds, starts, items, tiles_x, width, height, winners, mark)


@njit(cache=True)
def _winners_tile(k, sv, tv, face, bounds, starts, items, tiles_x, width, height, winners, mark):
    """raster_winners' work for tile k."""
    if starts[k] == starts[k + 1]:          # no triangle meets the tile
        winners[k, :] = -1
        return
    _, _, _, _, tri, _ = rasterize_tile(k, tiles_x, width, height, sv, tv, bounds, items, starts)
    last = -1
    for j in range(TILE * TILE):
        t = tri[j]
        winners[k, j] = t
        if t >= 0 and t != last:            # once per run of a triangle's entries
            last = t
            mark[face[t]] = 1


@njit(parallel=True, cache=True)
def render_tiles(sv, tv, face, clip_index, clip_bary, bounds, starts, items, tiles_x, order, winners,
                 mode, faces, p, n, tan, uv, face_obj, face_mat, face_front, materials, lights, views,
                 dist_scale, params, tex_data, tex_info, two_sided, tangent_space,
                 face_colors, front_colors, back_colors, background, final, out_color, out_face):
    """mode: FLAT (face_colors (F, 3)), GOURAUD (front/back_colors (V, 9), or (V, 3) summed) or
    PHONG; order: the workers' runs of tiles (raster.kernels.tile_order; shadelab.schedule);
    winners: raster_winners' output (the tiles are then not rasterized again), or of no rows (each
    tile is rasterized here).

    final: write clamped pixels into out_color (H, W, 3) with the background where empty
    (one sample per pixel; out_face is not written); else write raw sample colours and
    out_face (H, W) for resolve.
    Plain Gouraud (no texture) comes summed: front/back_colors (V, 3), one colour per vertex and side
    (shading.vertex_color_columns), interpolated as it is.
    The parallel loop only hands out tiles (the work is in _render_tile: keeps Numba's
    parallel passes off the big inlined code).  Frames on a busy 2-core host, the tree against a copy with
    prange's fixed halves in one process, alternating, 31 frames a cell: median frames 0.5-26 % faster
    (10 % over 18 cells), the same bits.
    """
    height, width = out_face.shape
    plain_colors = front_colors if mode == GOURAUD and front_colors.shape[1] == 3 else front_colors[:0]
    color_px = out_color.reshape(-1)       # raveled (y * width + x) * 3 + channel: plain index arithmetic
    face_px = out_face.reshape(-1)
    tiles = order.reshape(-1)
    workers = order.shape[0]
    taken = np.zeros(3 * workers, np.int64)
    for w in prange(workers):               # work sharing: see shadelab.schedule
        while True:
            i = claim(taken, w, workers, tiles.shape[0])
            if i < 0:
                break
            if tiles[i] >= 0:
                _render_tile(tiles[i], sv, tv, face, clip_index, clip_bary, bounds, starts, items, tiles_x, winners,
                             mode, faces, p, n, tan, uv, face_obj, face_mat, face_front, materials, lights, views,
                             dist_scale, params, tex_data, tex_info, two_sided, tangent_space,
                             face_colors, front_colors, back_colors, plain_colors, background, final, width,
                             height, color_px, face_px)


@njit(cache=True)    # not inline: see _NOT_INLINED
def _put(color_px, pixel, r, g, b, final):
    """Pixel number ``pixel`` (y * width + x) of the raveled (H * W * 3) colour buffer; clamped
    to [0, 1] when final."""
    if final:
        r, g, b = min(max(r, 0.0), 1.0), min(max(g, 0.0), 1.0), min(max(b, 0.0), 1.0)
    o = np.uint64(3 * pixel)                   # unsigned: no negative-index wraparound test
    color_px[o], color_px[o + np.uint64(1)], color_px[o + np.uint64(2)] = r, g, b


@njit(cache=True)    # not inline: see _NOT_INLINED
def _put32(color_px, pixel, r, g, b):
    """Pixel number ``pixel`` of the raveled colour buffer: r, g, b as they are (lanes.color4's)."""
    o = np.uint64(3 * pixel)
    color_px[o], color_px[o + np.uint64(1)], color_px[o + np.uint64(2)] = r, g, b


@njit(cache=True, error_model="numpy")
def _render_tile(k, sv, tv, face, clip_index, clip_bary, bounds, starts, items, tiles_x, winners,
                 mode, faces, p, n, tan, uv, face_obj, face_mat, face_front, materials, lights, views,
                 dist_scale, params, tex_data, tex_info, two_sided, tangent_space,
                 face_colors, front_colors, back_colors, plain_colors, background, final, width, height,
                 color_px, face_px):
    """Rasterize tile k and colour its pixels: one pixel loop per path (each stays simple enough
    for LLVM to keep its inner loop tight)."""
    bg = (min(max(background[0], 0.0), 1.0), min(max(background[1], 0.0), 1.0), min(max(background[2], 0.0), 1.0))
    if starts[k] == starts[k + 1]:              # no triangle meets the tile
        _empty_tile(k, tiles_x, width, height, bg, final, color_px, face_px)
        return
    if winners.shape[0] > 0:
        x_lo, y_lo, x_hi, y_hi = tile_rect(k, tiles_x, width, height)
        tri = winners[k]
    else:
        x_lo, y_lo, x_hi, y_hi, tri, _ = rasterize_tile(k, tiles_x, width, height, sv, tv, bounds, items, starts)
    if not final:                               # the face ids are for resolve only
        _face_ids(tri, face, x_lo, y_lo, x_hi, y_hi, width, face_px)
    if mode == FLAT:
        _flat_pixels(tri, face, face_colors, bg, x_lo, y_lo, x_hi, y_hi, final, width, color_px)
        return
    if plain_colors.shape[0] > 0:               # plain Gouraud (summed vertex colours)
        _plain_gouraud_pixels(tri, face, sv, tv, clip_index, clip_bary, faces, plain_colors, back_colors,
                              face_front, two_sided, bg, x_lo, y_lo, x_hi, y_hi, final, width, color_px,
                              starts[k + 1] - starts[k] <= ROW_TEST_ITEMS)
        return
    if mode == PHONG and _plain_phong_pixels(tri, face, sv, tv, clip_index, clip_bary, faces, p, n, face_obj,
                                             face_mat, face_front, two_sided, tangent_space, materials, views, lights,
                                             params, dist_scale, bg, x_lo, y_lo, x_hi, y_hi, final, width, color_px):
        return
    lit = np.empty((3, TILE * TILE + PAD), np.int64)   # covered tile entries, raster triangle, face
    count = 0
    for blk in range(TILE * TILE // BLOCK):
        bx, by, nx, ny = _block_span(blk, x_lo, y_lo, x_hi, y_hi)
        for r in range(ny):
            j0, o0 = blk * BLOCK + r * BW, (by + r) * width + bx
            for i in range(nx):
                t = tri[j0 + i]
                covered = t >= 0
                if final and not covered:
                    _put(color_px, o0 + i, bg[0], bg[1], bg[2], final)
                lit[0, count], lit[1, count], lit[2, count] = j0 + i, t, face[max(t, 0)]     # kept only if covered
                count += 1 if covered else 0
    if count > 0 and mode == GOURAUD:
        _gouraud_tile(lit, count, x_lo, y_lo, sv, tv, clip_index, clip_bary, faces, uv, face_mat, face_front,
                      materials, front_colors, back_colors, two_sided, tex_data, tex_info, final, width, color_px)
    elif count > 0:
        _phong_tile(lit, count, x_lo, y_lo, sv, tv, face, clip_index, clip_bary, faces, p, n, tan, uv,
                    face_obj, face_mat, face_front, materials, lights, views, dist_scale, params, tex_data,
                    tex_info, two_sided, tangent_space, final, width, color_px)


@njit(cache=True)    # once per tile: a call of its own keeps _render_tile smaller
def _empty_tile(k, tiles_x, width, height, bg, final, color_px, face_px):
    """Tile k with no triangle: the background (bg, clamped) when final, else face ids -1 (resolve
    needs no colour there); what the pixel loops write for it, in straight loops over its rows."""
    x_lo, y_lo, x_hi, y_hi = tile_rect(k, tiles_x, width, height)
    n = x_hi - x_lo + 1
    if not final:
        for y in range(y_lo, y_hi + 1):
            o = np.uint64(y * width + x_lo)
            for i in range(n):
                face_px[o + np.uint64(i)] = -1
        return
    row = np.empty(3 * TILE, color_px.dtype)   # one tile row of background pixels
    for i in range(TILE):
        row[3 * i], row[3 * i + 1], row[3 * i + 2] = bg[0], bg[1], bg[2]
    for y in range(y_lo, y_hi + 1):
        o = np.uint64(3 * (y * width + x_lo))
        for c in range(3 * n):
            color_px[o + np.uint64(c)] = row[c]


@njit(cache=True, inline="always")
def _block_span(blk, x_lo, y_lo, x_hi, y_hi):
    """Block blk of the tile (x_lo, y_lo)-(x_hi, y_hi): its first pixel (bx, by) and how many of
    its columns and rows lie in the frame (0 when none)."""
    bx, by = x_lo + (blk % BLOCKS_X) * BW, y_lo + (blk // BLOCKS_X) * BH
    return bx, by, max(0, min(BW, x_hi - bx + 1)), max(0, min(BH, y_hi - by + 1))


@njit(cache=True, inline="always")
def _face_ids(tri, face, x_lo, y_lo, x_hi, y_hi, width, face_px):
    """The tile's face ids (-1 where empty) into the raveled face_px."""
    for blk in range(TILE * TILE // BLOCK):
        bx, by, nx, ny = _block_span(blk, x_lo, y_lo, x_hi, y_hi)
        for r in range(ny):
            j0, o0 = blk * BLOCK + r * BW, (by + r) * width + bx
            for i in range(nx):
                t = tri[j0 + i]
                face_px[np.uint64(o0 + i)] = face[t] if t >= 0 else -1


@njit(cache=True, inline="always")
def _flat_pixels(tri, face, face_colors, bg, x_lo, y_lo, x_hi, y_hi, final, width, color_px):
    """Flat: each covered pixel its face's colour, the background elsewhere when final."""
    for blk in range(TILE * TILE // BLOCK):
        bx, by, nx, ny = _block_span(blk, x_lo, y_lo, x_hi, y_hi)
        for r in range(ny):
            j0, o0 = blk * BLOCK + r * BW, (by + r) * width + bx
            for i in range(nx):
                t = tri[j0 + i]
                covered = t >= 0
                f = face[max(t, 0)]
                if final or covered:        # (the background is already in [0, 1])
                    _put(color_px, o0 + i, face_colors[f, 0] if covered else bg[0],
                         face_colors[f, 1] if covered else bg[1], face_colors[f, 2] if covered else bg[2], final)


#: plain Gouraud tiles with at most this many triangles (32 pixels a triangle or more) test each block
#: row for one triangle covering it whole, and colour such rows 8 pixels at a time (lanes.row8);
#: on smaller triangles the test costs more than it saves (measured on benchmarks/bm_llvmpipe.py's
#: meshes, one thread, the pixel loop alone, against lanes.color4 without the test: 10k triangles at
#: 1024x1024, 78 a tile, 8-14 % faster with it; at 512x512, 230 a tile, 11 % slower, and on 100k and
#: the bunny 4-10 % slower)
ROW_TEST_ITEMS = TILE * TILE // 32
assert BW == ROW, "lanes.row8 colours one block row"


@njit(cache=True, inline="always")
def _plain_gouraud_pixels(tri, face, sv, tv, clip_index, clip_bary, faces, col, back_col, face_front, two_sided,
                          bg, x_lo, y_lo, x_hi, y_hi, final, width, color_px, row_test):
    """Plain Gouraud colours col (V, 3) (back_col on the back of a face when two_sided) interpolated and
    written pixel by pixel, a triangle's planes (lanes.keep_planes) set up at its first pixel in the
    tile and looked up in the plane cache (_plane_cache) at each of its pixels; each pixel's four
    planes are evaluated in the lanes of one vector (lanes.color4).  row_test: a block row that one
    triangle covers whole is coloured at once instead (lanes.row8).

    Every pixel reads its triangle's planes from the cache: a test for a new run of a triangle's
    pixels would be mispredicted at every other pixel or so (runs are 1.3-3.7 pixels long on
    benchmarks/bm_llvmpipe.py's meshes; shading alone 0-13 % faster than with that test, the same
    bits).  The set-up stays written out in this loop: as a helper of its own it is either a call
    with every array's fields at each pixel or, inlined, reference counting of its arrays (3-10x
    slower pixel loops; see _NOT_INLINED).  Nor does it pick the side's colours into a variable
    (``side = back_col if ... else col``): Numba counts references to that array at each set-up,
    calls that also make LLVM spill the loop's registers (1M-triangle frames up to 9 % slower, the
    same bits)."""
    tags, kept = _plane_cache(PLANES)
    for blk in range(TILE * TILE // BLOCK):
        bx, by, nx, ny = _block_span(blk, x_lo, y_lo, x_hi, y_hi)
        for r in range(ny):
            j0, o0 = blk * BLOCK + r * BW, (by + r) * width + bx
            whole = False
            if row_test and nx == BW:       # one triangle covers the block row: its first pixel does all
                whole = tri[j0] >= 0
                for i in range(1, BW):
                    whole &= tri[j0 + i] == tri[j0]
            for i in range(1 if whole else nx):
                t = tri[j0 + i]
                if t < 0:
                    if final:
                        _put(color_px, o0 + i, bg[0], bg[1], bg[2], final)
                    continue
                s = t & (_SLOTS - 1)
                if tags[s] != t:
                    pl = bary_planes(sv, tv, clip_index, clip_bary, t)
                    i0, i1, i2 = attribute_rows(tv, clip_index, faces, face, t)
                    tags[s] = t
                    if two_sided and not face_front[face[t]]:      # (no array variable: see below)
                        keep_planes(kept, s, pl, _planes3(pl, back_col, i0, i1, i2))
                    else:
                        keep_planes(kept, s, pl, _planes3(pl, col, i0, i1, i2))
                if whole:
                    row8(kept, s, bx, by + r, final, color_px, o0)
                else:
                    u = (bx + i) * SUBPIXEL + HALF - kept[s, 0]
                    v = (by + r) * SUBPIXEL + HALF - kept[s, 1]
                    cr, cg, cb = color4(kept, s, u, v, final)
                    _put32(color_px, o0 + i, cr, cg, cb)


@njit(cache=True, inline="always")
def _plain_phong_pixels(tri, face, sv, tv, clip_index, clip_bary, faces, p, n, face_obj, face_mat, face_front,
                        two_sided, tangent_space, materials, views, lights, params, dist_scale, bg, x_lo, y_lo, x_hi,
                        y_hi, final, width, color_px):
    """Phong where the tile's covered pixels all show one object and one material that shade_plain
    lights without a diffuse map: positions and normals interpolated pixel by pixel straight into the
    batch buffer (_plane_entry), lit BATCH at a time (_light_plain).  Returns False, part done, at
    the first pixel of another object or material (the caller's general path then colours every
    pixel again, with the same bits)."""
    buf = np.empty((_ROWS, BATCH + PAD))
    px = np.empty((1, BATCH), np.int64)         # the buffer's pixel numbers
    count = 0
    obj = mi = -1
    t_planes, pl, pa, pb, back = -1, _NO_PLANES, _NO_PLANES3, _NO_PLANES3, False
    tags, kept = _plane_cache(_PL + 2 * _P3 + 1)
    for blk in range(TILE * TILE // BLOCK):
        bx, by, nx, ny = _block_span(blk, x_lo, y_lo, x_hi, y_hi)
        for r in range(ny):
            j0, o0 = blk * BLOCK + r * BW, (by + r) * width + bx
            for i in range(nx):
                t = tri[j0 + i]
                if t < 0:
                    if final:
                        _put(color_px, o0 + i, bg[0], bg[1], bg[2], final)
                    continue
                if t != t_planes:
                    t_planes = t
                    s = t & (_SLOTS - 1)
                    if tags[s] == t:            # (its object and material were checked)
                        pl, pa = _kept_planes(kept, s), _kept_planes3(kept, s, _PL)
                        pb = _kept_planes3(kept, s, _PL + _P3)
                        back = kept[s, _PL + 2 * _P3] != 0.0
                    else:
                        f = face[t]
                        if obj < 0:                 # the tile's first covered pixel
                            obj, mi = face_obj[f], face_mat[f]
                            if not uses_plain(materials[mi], tangent_space) or materials[mi, DIFFUSE_MAP] >= 0:
                                return False
                        elif face_obj[f] != obj or face_mat[f] != mi:
                            return False
                        pl = bary_planes(sv, tv, clip_index, clip_bary, t)
                        i0, i1, i2 = attribute_rows(tv, clip_index, faces, face, t)
                        pa = _planes3(pl, p, i0, i1, i2)
                        pb = _planes3(pl, n, i0, i1, i2)
                        back = two_sided and not face_front[f]
                        tags[s] = t
                        _keep(kept, s, 0, pl)
                        _keep(kept, s, _PL, pa)
                        _keep(kept, s, _PL + _P3, pb)
                        kept[s, _PL + 2 * _P3] = 1.0 if back else 0.0
                _plane_entry(buf, count, pl, pa, pb, bx + i, by + r, back)
                px[0, count] = o0 + i
                count += 1
                if count == BATCH:
                    _light_plain(count, buf, px, views[obj], lights[obj], materials[mi], params, dist_scale[obj],
                                 final, color_px)
                    count = 0
    if count > 0:
        _light_plain(count, buf, px, views[obj], lights[obj], materials[mi], params, dist_scale[obj], final,
                     color_px)
    return True


@njit(cache=True, inline="always")
def _phong_tile(lit, count, x_lo, y_lo, sv, tv, face, clip_index, clip_bary, faces, p, n, tan, uv,
                face_obj, face_mat, face_front, materials, lights, views, dist_scale, params, tex_data,
                tex_info, two_sided, tangent_space, final, width, color_px):
    """Light the tile entries lit[:, :count], one (object, material) at a time, BATCH at a time."""
    use_tangents, use_uv = uses_maps(materials, tangent_space)
    buf = np.empty((_ROWS, BATCH + PAD))
    scratch = np.empty((lights.shape[1] + 1, LIGHT_FIELDS))
    ent = _grouped(lit, count, face_obj, face_mat)
    start = 0
    while start < count:                        # one run of entries of one (object, material)
        f0 = ent[2, start]
        obj, mi = face_obj[f0], face_mat[f0]
        end = start + 1
        while end < count and face_obj[ent[2, end]] == obj and face_mat[ent[2, end]] == mi:
            end += 1
        mat = materials[mi]
        for c0 in range(start, end, BATCH):
            m = min(BATCH, end - c0)
            if not uses_plain(mat, tangent_space):
                _batch_bary(m, ent, c0, buf, x_lo, y_lo, sv, tv, clip_index, clip_bary)
                for q in range(m):
                    tx, ty = tile_pixel(ent[0, c0 + q])
                    r, g, b = phong_pixel(ent[2, c0 + q], buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q], faces, p,
                                          n, tan, uv, face_obj, face_mat, face_front, materials, lights, views,
                                          dist_scale, params, tex_data, tex_info, two_sided, tangent_space,
                                          use_tangents, use_uv, scratch)
                    _put(color_px, (y_lo + ty) * width + x_lo + tx, r, g, b, final)
                continue
            _gather(m, ent, c0, buf, x_lo, y_lo, sv, tv, clip_index, clip_bary, faces, p, n, uv, face_front,
                    two_sided, int(mat[DIFFUSE_MAP]), tex_data, tex_info)
            _light_batch(m, buf, ent, c0, x_lo, y_lo, views[obj], lights[obj], mat, params, dist_scale[obj],
                         final, width, color_px)
        start = end


@njit(cache=True, inline="always")
def _grouped(lit, count, face_obj, face_mat):
    """The entries lit[:, :count] grouped by (object, material), in tile order within a group:
    lit itself when they all share one (the common case), else a regrouped copy."""
    obj, mi = face_obj[lit[2, 0]], face_mat[lit[2, 0]]
    mixed = False
    for i in range(count):
        if face_obj[lit[2, i]] != obj or face_mat[lit[2, i]] != mi:
            mixed = True
            break
    if not mixed:
        return lit
    out = np.empty((3, count), np.int64)
    done = np.zeros(count, np.bool_)
    placed = 0
    first = 0
    while first < count:
        obj, mi = face_obj[lit[2, first]], face_mat[lit[2, first]]
        nxt = count
        for i in range(first, count):
            if done[i]:
                continue
            if face_obj[lit[2, i]] == obj and face_mat[lit[2, i]] == mi:
                out[0, placed], out[1, placed], out[2, placed] = lit[0, i], lit[1, i], lit[2, i]
                placed += 1
                done[i] = True
            elif nxt == count:
                nxt = i
        first = nxt
    return out


@njit(cache=True, inline="always")
def _batch_bary(m, idx, off, buf, x_lo, y_lo, sv, tv, clip_index, clip_bary):
    """winner_bary (plane_bary) of the entries idx[:, off:off + m] (tile entry, raster triangle) into
    buf[_TMP:_TMP + 3, :m] (row _TMP + 3: scratch).  A raster triangle's planes are set up once
    per run of its pixels; the division is a straight second loop, which LLVM vectorizes."""
    t = idx[1, off]
    pl = bary_planes(sv, tv, clip_index, clip_bary, t)
    for q in range(m):
        if idx[1, off + q] != t:
            t = idx[1, off + q]
            pl = bary_planes(sv, tv, clip_index, clip_bary, t)
        tx, ty = tile_pixel(idx[0, off + q])
        buf[_TMP + 3, q], buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q] = plane_terms(
            pl, (x_lo + tx) * SUBPIXEL + HALF, (y_lo + ty) * SUBPIXEL + HALF)
    for q in range(m):
        r = 1.0 / buf[_TMP + 3, q]
        buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q] = buf[_TMP, q] * r, buf[_TMP + 1, q] * r, buf[_TMP + 2, q] * r


@njit(cache=True, inline="always")
def _gouraud_tile(lit, count, x_lo, y_lo, sv, tv, clip_index, clip_bary, faces, uv, face_mat, face_front,
                  materials, front_colors, back_colors, two_sided, tex_data, tex_info, final, width, color_px):
    """gouraud_pixel at the tile entries lit[:, :count], BATCH at a time (diffuse maps; plain Gouraud,
    one-sided or two-sided, is coloured in _render_tile's pixel loop)."""
    buf = np.empty((_TMP + 4, BATCH + PAD))
    for c0 in range(0, count, BATCH):
        m = min(BATCH, count - c0)
        _batch_bary(m, lit, c0, buf, x_lo, y_lo, sv, tv, clip_index, clip_bary)
        for q in range(m):
            buf[_OUT, q], buf[_OUT + 1, q], buf[_OUT + 2, q] = gouraud_pixel(
                lit[2, c0 + q], buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q], faces, uv, face_mat, face_front,
                materials, front_colors, back_colors, two_sided, tex_data, tex_info)
        for q in range(m):
            tx, ty = tile_pixel(lit[0, c0 + q])
            _put(color_px, (y_lo + ty) * width + x_lo + tx, buf[_OUT, q], buf[_OUT + 1, q], buf[_OUT + 2, q], final)


_NO_PLANES = (0.0,) * 14         # typed stand-ins before a tile's first run of a triangle's pixels
_NO_PLANES3 = (0.0,) * 9
_PL, _P3 = 14, 9                 # their lengths (bary_planes, _planes3)
# A tile's pixel loops meet a triangle in several runs, one per block row it crosses (with 32x32
# tiles: 1.8 runs per triangle and tile on the 1M sphere at 1024x1024, 4-6 on the bunny and 100k, 13
# on 10k).  Its planes are kept in a direct-mapped cache, slot t % _SLOTS, instead of being set up
# again at each run: tiles 2-6 % faster for plain Phong, 0-3 % for plain Gouraud (one thread, 10k,
# 100k, bunny, 32x32 tiles; with 64x64 tiles 256 slots are no faster than 64).  With 64x64 tiles and
# 8x4 blocks the runs are shorter than the triangles suggest, 1.3-3.7 pixels (1M sphere - 10k at
# 512x512), and plain Gouraud looks every pixel up (_plain_gouraud_pixels).
_SLOTS = 64


@njit(cache=True, inline="always")
def _plane_cache(width):
    """A tile's empty plane cache: tags (_SLOTS,) (-1: empty, else the raster triangle kept there)
    and kept (_SLOTS, width) its planes."""
    return np.full(_SLOTS, -1, np.int64), np.empty((_SLOTS, width))


@njit(cache=True)    # not inline: see _NOT_INLINED
def _keep(kept, s, at, planes):
    """kept[s, at:at + len(planes)] = planes (a tuple)."""
    for c in range(len(planes)):
        kept[s, at + c] = planes[c]


@njit(cache=True)    # not inline: see _NOT_INLINED
def _kept_planes(kept, s):
    """The bary_planes tuple kept in slot s."""
    return (kept[s, 0], kept[s, 1], kept[s, 2], kept[s, 3], kept[s, 4], kept[s, 5], kept[s, 6], kept[s, 7],
            kept[s, 8], kept[s, 9], kept[s, 10], kept[s, 11], kept[s, 12], kept[s, 13])


@njit(cache=True)    # not inline: see _NOT_INLINED
def _kept_planes3(kept, s, at):
    """The _planes3 tuple kept in slot s from column at."""
    return (kept[s, at], kept[s, at + 1], kept[s, at + 2], kept[s, at + 3], kept[s, at + 4], kept[s, at + 5],
            kept[s, at + 6], kept[s, at + 7], kept[s, at + 8])


@njit(cache=True, inline="always")
def _light_plain(m, buf, px, view, lights, mat, params, dist_scale, final, color_px):
    """Light and write the m entries that _plane_entry wrote into buf (their pixel numbers, y * width
    + x, in px[0, :m]): _gather's path without a diffuse map, from the divisions on.  No texel:
    emission + (ambient + diffuse) + specular, the bits of _light_batch's sum with a texel of 1."""
    _divide_planes(m, buf)
    _unit_normals(m, buf)
    shade_batch(m, buf[_POS:_NRM], buf[_NRM:_TEX], view, lights, mat, params, dist_scale, buf[_OUT:_TMP],
                buf[_TMP:])
    for q in range(m):
        _put(color_px, px[0, q], buf[_OUT, q] + buf[_OUT + 3, q] + buf[_OUT + 6, q],
             buf[_OUT + 1, q] + buf[_OUT + 4, q] + buf[_OUT + 7, q],
             buf[_OUT + 2, q] + buf[_OUT + 5, q] + buf[_OUT + 8, q], final)


@njit(cache=True, inline="always")
def _gather(m, idx, off, buf, x_lo, y_lo, sv, tv, clip_index, clip_bary, faces, p, n, uv, face_front, two_sided,
            dmap, tex_data, tex_info):
    """Entries idx[:, off:off + m] -> positions, unit normals (flipped on the back) and texels in buf,
    as phong_pixel and shade_surface compute them: through per-triangle planes (_interp_planes)
    without a diffuse map, else from the barycentrics."""
    if dmap < 0:
        _interp_planes(m, idx, off, buf, x_lo, y_lo, sv, tv, clip_index, clip_bary, faces, p, n, face_front,
                       two_sided)
        _unit_normals(m, buf)
        for q in range(m):
            buf[_TEX, q] = buf[_TEX + 1, q] = buf[_TEX + 2, q] = 1.0
        return
    _batch_bary(m, idx, off, buf, x_lo, y_lo, sv, tv, clip_index, clip_bary)
    for q in range(m):
        f = idx[2, off + q]
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        b0, b1, b2 = buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q]
        buf[_POS, q] = b0 * p[i0, 0] + b1 * p[i1, 0] + b2 * p[i2, 0]
        buf[_POS + 1, q] = b0 * p[i0, 1] + b1 * p[i1, 1] + b2 * p[i2, 1]
        buf[_POS + 2, q] = b0 * p[i0, 2] + b1 * p[i1, 2] + b2 * p[i2, 2]
        buf[_NRM, q] = b0 * n[i0, 0] + b1 * n[i1, 0] + b2 * n[i2, 0]
        buf[_NRM + 1, q] = b0 * n[i0, 1] + b1 * n[i1, 1] + b2 * n[i2, 1]
        buf[_NRM + 2, q] = b0 * n[i0, 2] + b1 * n[i1, 2] + b2 * n[i2, 2]
        buf[_TEX, q] = 1.0 if two_sided and not face_front[f] else 0.0      # the back (until the texels)
    _unit_normals(m, buf)
    for q in range(m):
        f = idx[2, off + q]
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        b0, b1, b2 = buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q]
        u = b0 * uv[i0, 0] + b1 * uv[i1, 0] + b2 * uv[i2, 0]
        v = b0 * uv[i0, 1] + b1 * uv[i1, 1] + b2 * uv[i2, 1]
        buf[_TEX, q], buf[_TEX + 1, q], buf[_TEX + 2, q] = sample_texture(tex_data, tex_info, dmap, u, v)


@njit(cache=True, inline="always")
def _planes3(pl, a, i0, i1, i2):
    """Numerator planes (c, x, y) of the 3 channels of rows a[i0], a[i1], a[i2] (a face's vertices)
    for bary_planes pl: channel k at offset (u, v) is (c_k + x_k u + y_k v) / (pl's denominator)."""
    return (a[i0, 0] * pl[5] + a[i1, 0] * pl[8] + a[i2, 0] * pl[11],
            a[i0, 0] * pl[6] + a[i1, 0] * pl[9] + a[i2, 0] * pl[12],
            a[i0, 0] * pl[7] + a[i1, 0] * pl[10] + a[i2, 0] * pl[13],
            a[i0, 1] * pl[5] + a[i1, 1] * pl[8] + a[i2, 1] * pl[11],
            a[i0, 1] * pl[6] + a[i1, 1] * pl[9] + a[i2, 1] * pl[12],
            a[i0, 1] * pl[7] + a[i1, 1] * pl[10] + a[i2, 1] * pl[13],
            a[i0, 2] * pl[5] + a[i1, 2] * pl[8] + a[i2, 2] * pl[11],
            a[i0, 2] * pl[6] + a[i1, 2] * pl[9] + a[i2, 2] * pl[12],
            a[i0, 2] * pl[7] + a[i1, 2] * pl[10] + a[i2, 2] * pl[13])


@njit(cache=True, inline="always")
def _interp_planes(m, idx, off, buf, x_lo, y_lo, sv, tv, clip_index, clip_bary, faces, a, b, face_front,
                   two_sided):
    """Perspective-correct interpolation of the 3-channel vertex attributes a (into buf[_POS:_POS + 3])
    and b (into buf[_NRM:_NRM + 3]) at the entries idx[:, off:off + m], through planes
    (_planes3) set up once per run of a raster triangle's pixels; buf[_TEX] = 1 on the back, 0 on
    the front.  The same interpolation as through the barycentrics (it rounds differently, ~1e-16);
    the divisions are a straight second loop, which LLVM vectorizes."""
    t = idx[1, off]
    f = idx[2, off]
    pl = bary_planes(sv, tv, clip_index, clip_bary, t)
    pa = _planes3(pl, a, faces[f, 0], faces[f, 1], faces[f, 2])
    pb = _planes3(pl, b, faces[f, 0], faces[f, 1], faces[f, 2])
    back = two_sided and not face_front[f]
    for q in range(m):
        if idx[1, off + q] != t:
            t = idx[1, off + q]
            f = idx[2, off + q]
            pl = bary_planes(sv, tv, clip_index, clip_bary, t)
            pa = _planes3(pl, a, faces[f, 0], faces[f, 1], faces[f, 2])
            pb = _planes3(pl, b, faces[f, 0], faces[f, 1], faces[f, 2])
            back = two_sided and not face_front[f]
        tx, ty = tile_pixel(idx[0, off + q])
        _plane_entry(buf, q, pl, pa, pb, x_lo + tx, y_lo + ty, back)
    _divide_planes(m, buf)


@njit(cache=True)    # not inline: see _NOT_INLINED
def _plane_entry(buf, q, pl, pa, pb, x, y, back):
    """Entry q of buf: the numerators of planes pa (into _POS) and pb (into _NRM) and their
    denominator (into _TMP) at pixel (x, y), and the back flag (into _TEX)."""
    u = x * SUBPIXEL + HALF - pl[0]
    v = y * SUBPIXEL + HALF - pl[1]
    buf[_TMP, q] = pl[2] + pl[3] * u + pl[4] * v
    buf[_POS, q] = pa[0] + pa[1] * u + pa[2] * v
    buf[_POS + 1, q] = pa[3] + pa[4] * u + pa[5] * v
    buf[_POS + 2, q] = pa[6] + pa[7] * u + pa[8] * v
    buf[_NRM, q] = pb[0] + pb[1] * u + pb[2] * v
    buf[_NRM + 1, q] = pb[3] + pb[4] * u + pb[5] * v
    buf[_NRM + 2, q] = pb[6] + pb[7] * u + pb[8] * v
    buf[_TEX, q] = 1.0 if back else 0.0


@njit(cache=True, inline="always")
def _divide_planes(m, buf):
    """buf[_POS:_TEX, :m] /= buf[_TMP, :m] (_plane_entry's numerators by their denominator): a straight
    loop, which LLVM vectorizes."""
    for q in range(m):
        r = 1.0 / buf[_TMP, q]
        buf[_POS, q], buf[_POS + 1, q], buf[_POS + 2, q] = buf[_POS, q] * r, buf[_POS + 1, q] * r, buf[_POS + 2, q] * r
        buf[_NRM, q], buf[_NRM + 1, q], buf[_NRM + 2, q] = buf[_NRM, q] * r, buf[_NRM + 1, q] * r, buf[_NRM + 2, q] * r


@njit(cache=True, inline="always")
def _unit_normals(m, buf):
    """plain_normal of the interpolated normals in buf[_NRM:_NRM + 3, :m], the back where buf[_TEX] != 0:
    a straight loop, so the square roots and divisions are vectorized."""
    for q in range(m):
        buf[_NRM, q], buf[_NRM + 1, q], buf[_NRM + 2, q] = plain_normal(
            buf[_NRM, q], buf[_NRM + 1, q], buf[_NRM + 2, q], buf[_TEX, q] != 0.0)


@njit(cache=True, inline="always")
def _light_batch(m, buf, idx, off, x_lo, y_lo, view, lights, mat, params, dist_scale, final, width, color_px):
    """shade_batch, then colour = emission + texel * (ambient + diffuse) + specular per pixel."""
    shade_batch(m, buf[_POS:_NRM], buf[_NRM:_TEX], view, lights, mat, params, dist_scale, buf[_OUT:_TMP],
                buf[_TMP:])
    for q in range(m):
        tx, ty = tile_pixel(idx[0, off + q])
        _put(color_px, (y_lo + ty) * width + x_lo + tx,
             buf[_OUT, q] + buf[_TEX, q] * buf[_OUT + 3, q] + buf[_OUT + 6, q],
             buf[_OUT + 1, q] + buf[_TEX + 1, q] * buf[_OUT + 4, q] + buf[_OUT + 7, q],
             buf[_OUT + 2, q] + buf[_TEX + 2, q] * buf[_OUT + 5, q] + buf[_OUT + 8, q], final)
