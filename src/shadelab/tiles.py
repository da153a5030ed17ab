"""The fast path: rasterize a tile, then shade its winners while they are in cache.

Same results as raster.kernels.raster_tiles -> Fragments -> shading.shade_* -> resolve
(tests compare them): it calls the very same tile rasterizer, barycentric resolve
and per-sample shading functions, but never writes Fragments for the whole frame.
With one sample per pixel it writes the final clamped pixels (background included);
with supersampling it writes the sample colours and face ids for shading.resolve.

Phong pixels are lit in batches (lighting.shade_batch: one pass per step over up to
BATCH pixels of one object and material, which LLVM vectorizes); materials with a
normal map and tangent-space lighting take phong_pixel one pixel at a time.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .lighting import BATCH_ROWS, DIFFUSE_MAP, shade_batch
from .lights import LIGHT_FIELDS
from .raster.kernels import (BLOCK, BLOCKS_X, BW, BH, HALF, SUBPIXEL, TILE, face_bary, perspective_bary,
                             rasterize_tile, tile_order, tile_pixel)
from .shading import gouraud_pixel, phong_pixel, plain_normal, sample_texture, uses_maps, uses_plain

FLAT, GOURAUD, PHONG = 0, 1, 2   # as prepare.FLAT, GOURAUD, PHONG
BATCH = 256                      # pixels per lighting batch
PAD = 24                         # extra entries per buffer row: rows 2**k bytes apart share cache sets
# rows of a tile's batch buffer
_POS, _NRM, _TEX, _OUT, _TMP = 0, 3, 6, 9, 18
_ROWS = _TMP + BATCH_ROWS


@njit(parallel=True, cache=True)
def render_tiles(xy, z, invw, face, clip_index, clip_bary, bounds, starts, items, tiles_x,
                 mode, faces, p, n, tan, uv, face_obj, face_mat, face_front, materials, lights, views,
                 dist_scale, params, tex_data, tex_info, two_sided, tangent_space,
                 face_colors, front_colors, back_colors, background, final, out_color, out_face):
    """mode: FLAT (face_colors (F, 3)), GOURAUD (front/back_colors (V, 9)) or PHONG.

    final: write clamped pixels into out_color (H, W, 3) with the background where empty
    (one sample per pixel); else write raw sample colours and out_face (H, W) for resolve.
    The parallel loop only hands out tiles (the work is in _render_tile: keeps Numba's
    parallel passes off the big inlined code).
    """
    height, width = out_face.shape
    tiles_y = (height + TILE - 1) // TILE
    order = tile_order(tiles_x * tiles_y)
    plain = mode == GOURAUD and not two_sided and not np.any(materials[:, DIFFUSE_MAP] >= 0)
    plain_colors = np.empty((front_colors.shape[0] if plain else 0, 3))
    for i in range(plain_colors.shape[0]):
        for c in range(3):
            plain_colors[i, c] = front_colors[i, c] + front_colors[i, 3 + c] + front_colors[i, 6 + c]
    color_px = out_color.reshape(-1)       # raveled (y * width + x) * 3 + channel: plain index arithmetic
    face_px = out_face.reshape(-1)
    for kk in prange(tiles_x * tiles_y):
        _render_tile(order[kk], xy, z, invw, face, clip_index, clip_bary, bounds, starts, items, tiles_x,
                     mode, faces, p, n, tan, uv, face_obj, face_mat, face_front, materials, lights, views,
                     dist_scale, params, tex_data, tex_info, two_sided, tangent_space,
                     face_colors, front_colors, back_colors, plain_colors, background, final, width, height,
                     color_px, face_px)


@njit(cache=True, inline="always")
def _put(color_px, pixel, r, g, b, final):
    """Pixel number ``pixel`` (y * width + x) of the raveled (H * W * 3) colour buffer; clamped
    to [0, 1] when final."""
    if final:
        r, g, b = min(max(r, 0.0), 1.0), min(max(g, 0.0), 1.0), min(max(b, 0.0), 1.0)
    o = np.uint64(3 * pixel)                   # unsigned: no negative-index wraparound test
    color_px[o], color_px[o + np.uint64(1)], color_px[o + np.uint64(2)] = r, g, b


@njit(cache=True, error_model="numpy")
def _render_tile(k, xy, z, invw, face, clip_index, clip_bary, bounds, starts, items, tiles_x,
                 mode, faces, p, n, tan, uv, face_obj, face_mat, face_front, materials, lights, views,
                 dist_scale, params, tex_data, tex_info, two_sided, tangent_space,
                 face_colors, front_colors, back_colors, plain_colors, background, final, width, height,
                 color_px, face_px):
    x_lo, y_lo, x_hi, y_hi, tri, _ = rasterize_tile(k, tiles_x, width, height, xy, z, bounds, items, starts)
    bg0 = min(max(background[0], 0.0), 1.0)
    bg1 = min(max(background[1], 0.0), 1.0)
    bg2 = min(max(background[2], 0.0), 1.0)
    lit = np.empty((3, TILE * TILE + PAD), np.int64)   # Gouraud, Phong: covered tile entries, raster triangle, face
    count = 0
    for blk in range(TILE * TILE // BLOCK):      # block rows: up to BW pixels side by side
        bx, by = x_lo + (blk % BLOCKS_X) * BW, y_lo + (blk // BLOCKS_X) * BH
        if (bx > x_hi) | (by > y_hi):
            continue
        nx = min(BW, x_hi - bx + 1)
        for r in range(min(BH, y_hi - by + 1)):
            j0 = blk * BLOCK + r * BW
            o0 = (by + r) * width + bx
            for i in range(nx):
                t = tri[j0 + i]
                covered = t >= 0
                f = face[max(t, 0)]
                o = np.uint64(o0 + i)
                face_px[o] = f if covered else -1
                if mode == FLAT:
                    if final or covered:        # (the background is already in [0, 1])
                        _put(color_px, o0 + i, face_colors[f, 0] if covered else bg0,
                             face_colors[f, 1] if covered else bg1, face_colors[f, 2] if covered else bg2, final)
                else:
                    if final and not covered:
                        _put(color_px, o0 + i, bg0, bg1, bg2, final)
                    lit[0, count], lit[1, count], lit[2, count] = j0 + i, t, f     # kept only if covered
                    count += 1 if covered else 0
    if count > 0 and mode == GOURAUD:
        _gouraud_tile(lit, count, x_lo, y_lo, xy, invw, clip_index, clip_bary, faces, uv, face_mat, face_front,
                      materials, front_colors, back_colors, plain_colors, two_sided, tex_data, tex_info, final,
                      width, color_px)
    elif count > 0:
        _phong_tile(lit, count, x_lo, y_lo, xy, invw, face, clip_index, clip_bary, faces, p, n, tan, uv,
                    face_obj, face_mat, face_front, materials, lights, views, dist_scale, params, tex_data,
                    tex_info, two_sided, tangent_space, final, width, color_px)


@njit(cache=True, inline="always")
def _phong_tile(lit, count, x_lo, y_lo, xy, invw, face, clip_index, clip_bary, faces, p, n, tan, uv,
                face_obj, face_mat, face_front, materials, lights, views, dist_scale, params, tex_data,
                tex_info, two_sided, tangent_space, final, width, color_px):
    """Light the tile entries lit[:, :count], one (object, material) at a time, BATCH at a time."""
    use_tangents, use_uv = uses_maps(materials, tangent_space)
    buf = np.empty((_ROWS, BATCH + PAD))
    idx = np.empty((3, BATCH + PAD), np.int64)       # per batch slot: tile entry, raster triangle, face
    scratch = np.empty((lights.shape[1] + 1, LIGHT_FIELDS))
    # group the entries by (object, material), in tile order within a group
    fs = lit[2]
    order = np.empty(count, np.int64)
    done = np.zeros(count, np.bool_)
    placed = 0
    first = 0
    while first < count:
        obj, mi = face_obj[fs[first]], face_mat[fs[first]]
        start = placed
        nxt = count
        for i in range(first, count):
            if done[i]:
                continue
            if face_obj[fs[i]] == obj and face_mat[fs[i]] == mi:
                order[placed] = i
                placed += 1
                done[i] = True
            elif nxt == count:
                nxt = i
        mat = materials[mi]
        for c0 in range(start, placed, BATCH):
            m = min(BATCH, placed - c0)
            for q in range(m):
                i = order[c0 + q]
                idx[0, q], idx[1, q], idx[2, q] = lit[0, i], lit[1, i], lit[2, i]
            if not uses_plain(mat, tangent_space):
                _batch_bary(m, idx, buf, x_lo, y_lo, xy, invw, clip_index, clip_bary)
                for q in range(m):
                    tx, ty = tile_pixel(idx[0, q])
                    r, g, b = phong_pixel(idx[2, q], buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q], faces, p, n, tan, uv, face_obj, face_mat, face_front,
                                          materials, lights, views, dist_scale, params, tex_data, tex_info,
                                          two_sided, tangent_space, use_tangents, use_uv, scratch)
                    _put(color_px, (y_lo + ty) * width + x_lo + tx, r, g, b, final)
                continue
            _gather(m, idx, buf, x_lo, y_lo, xy, invw, clip_index, clip_bary, faces, p, n, uv, face_front,
                    two_sided, int(mat[DIFFUSE_MAP]), tex_data, tex_info)
            _light_batch(m, buf, idx, x_lo, y_lo, views[obj], lights[obj], mat, params, dist_scale[obj],
                         final, width, color_px)
        first = nxt


@njit(cache=True, inline="always")
def _batch_bary(m, idx, buf, x_lo, y_lo, xy, invw, clip_index, clip_bary):
    """winner_bary of batch slots idx[:, :m] into buf[_TMP:_TMP + 3], in straight loops."""
    for q in range(m):                          # perspective-correct barycentrics (in tmp rows)
        tx, ty = tile_pixel(idx[0, q])
        buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q] = perspective_bary(
            xy, invw, idx[1, q], (x_lo + tx) * SUBPIXEL + HALF, (y_lo + ty) * SUBPIXEL + HALF)
    for q in range(m):                          # clipped triangles: back to the face's vertices
        c = clip_index[idx[1, q]]
        if c >= 0:
            buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q] = face_bary(
                buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q], clip_bary[c])


@njit(cache=True, inline="always")
def _gouraud_tile(lit, count, x_lo, y_lo, xy, invw, clip_index, clip_bary, faces, uv, face_mat, face_front,
                  materials, front_colors, back_colors, plain_colors, two_sided, tex_data, tex_info, final, width,
                  color_px):
    """gouraud_pixel at the tile entries lit[:, :count], BATCH at a time.  Without textures and
    two-sided lighting (plain_colors has rows) the three parts are interpolated summed:
    plain_colors (V, 3) = emission + ambient_diffuse + specular per vertex, which is the same
    model (it is linear) in a third of the work; the sums round differently by ~1e-16."""
    buf = np.empty((_TMP + 3, BATCH + PAD))
    idx = np.empty((3, BATCH + PAD), np.int64)
    plain = plain_colors.shape[0] > 0
    col = plain_colors
    for c0 in range(0, count, BATCH):
        m = min(BATCH, count - c0)
        for q in range(m):
            idx[0, q], idx[1, q], idx[2, q] = lit[0, c0 + q], lit[1, c0 + q], lit[2, c0 + q]
        _batch_bary(m, idx, buf, x_lo, y_lo, xy, invw, clip_index, clip_bary)
        if plain:
            for q in range(m):
                f = idx[2, q]
                i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
                b0, b1, b2 = buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q]
                for c in range(3):
                    buf[_OUT + c, q] = b0 * col[i0, c] + b1 * col[i1, c] + b2 * col[i2, c]
        else:
            for q in range(m):
                buf[_OUT, q], buf[_OUT + 1, q], buf[_OUT + 2, q] = gouraud_pixel(
                    idx[2, q], buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q], faces, uv, face_mat, face_front,
                    materials, front_colors, back_colors, two_sided, tex_data, tex_info)
        for q in range(m):
            tx, ty = tile_pixel(idx[0, q])
            _put(color_px, (y_lo + ty) * width + x_lo + tx, buf[_OUT, q], buf[_OUT + 1, q], buf[_OUT + 2, q], final)


@njit(cache=True, inline="always")
def _gather(m, idx, buf, x_lo, y_lo, xy, invw, clip_index, clip_bary, faces, p, n, uv, face_front, two_sided,
            dmap, tex_data, tex_info):
    """Batch slots idx[:, :m] -> positions, unit normals (flipped on the back) and texels in buf,
    as phong_pixel and shade_surface compute them.  Straight loops (no branches) so they vectorize."""
    _batch_bary(m, idx, buf, x_lo, y_lo, xy, invw, clip_index, clip_bary)
    for q in range(m):
        f = idx[2, q]
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        b0, b1, b2 = buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q]
        buf[_POS, q] = b0 * p[i0, 0] + b1 * p[i1, 0] + b2 * p[i2, 0]
        buf[_POS + 1, q] = b0 * p[i0, 1] + b1 * p[i1, 1] + b2 * p[i2, 1]
        buf[_POS + 2, q] = b0 * p[i0, 2] + b1 * p[i1, 2] + b2 * p[i2, 2]
        buf[_NRM, q], buf[_NRM + 1, q], buf[_NRM + 2, q] = plain_normal(
            b0 * n[i0, 0] + b1 * n[i1, 0] + b2 * n[i2, 0], b0 * n[i0, 1] + b1 * n[i1, 1] + b2 * n[i2, 1],
            b0 * n[i0, 2] + b1 * n[i1, 2] + b2 * n[i2, 2], two_sided and not face_front[f])
    if dmap >= 0:
        for q in range(m):
            f = idx[2, q]
            i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
            b0, b1, b2 = buf[_TMP, q], buf[_TMP + 1, q], buf[_TMP + 2, q]
            u = b0 * uv[i0, 0] + b1 * uv[i1, 0] + b2 * uv[i2, 0]
            v = b0 * uv[i0, 1] + b1 * uv[i1, 1] + b2 * uv[i2, 1]
            buf[_TEX, q], buf[_TEX + 1, q], buf[_TEX + 2, q] = sample_texture(tex_data, tex_info, dmap, u, v)
    else:
        for q in range(m):
            buf[_TEX, q] = buf[_TEX + 1, q] = buf[_TEX + 2, q] = 1.0


@njit(cache=True, inline="always")
def _light_batch(m, buf, idx, x_lo, y_lo, view, lights, mat, params, dist_scale, final, width, color_px):
    """shade_batch, then colour = emission + texel * (ambient + diffuse) + specular per pixel."""
    shade_batch(m, buf[_POS:_NRM], buf[_NRM:_TEX], view, lights, mat, params, dist_scale, buf[_OUT:_TMP],
                buf[_TMP:])
    for q in range(m):
        tx, ty = tile_pixel(idx[0, q])
        _put(color_px, (y_lo + ty) * width + x_lo + tx,
             buf[_OUT, q] + buf[_TEX, q] * buf[_OUT + 3, q] + buf[_OUT + 6, q],
             buf[_OUT + 1, q] + buf[_TEX + 1, q] * buf[_OUT + 4, q] + buf[_OUT + 7, q],
             buf[_OUT + 2, q] + buf[_TEX + 2, q] * buf[_OUT + 5, q] + buf[_OUT + 8, q], final)
