"""The fast path: rasterize a tile, then shade its winners while they are in cache.

Same results as raster.kernels.raster_tiles -> Fragments -> shading.shade_* -> resolve
(tests compare them): it calls the very same tile rasterizer, barycentric resolve
and per-sample shading functions, but never writes Fragments for the whole frame.
With one sample per pixel it writes the final clamped pixels (background included);
with supersampling it writes the sample colours and face ids for shading.resolve.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .lights import LIGHT_FIELDS
from .raster.kernels import HALF, SUBPIXEL, TILE, rasterize_tile, winner_bary
from .shading import gouraud_pixel, phong_pixel, uses_maps

FLAT, GOURAUD, PHONG = 0, 1, 2   # as prepare.FLAT, GOURAUD, PHONG


@njit(parallel=True, cache=True)
def render_tiles(xy, z, invw, face, clip_index, clip_bary, bounds, starts, items, tiles_x,
                 mode, faces, p, n, tan, uv, face_obj, face_mat, face_front, materials, lights, views,
                 dist_scale, params, tex_data, tex_info, two_sided, tangent_space,
                 face_colors, front_colors, back_colors, background, final, out_color, out_face):
    """mode: FLAT (face_colors (F, 3)), GOURAUD (front/back_colors (V, 9)) or PHONG.

    final: write clamped pixels into out_color (H, W, 3) with the background where empty
    (one sample per pixel); else write raw sample colours and out_face (H, W) for resolve.
    """
    height, width = out_face.shape
    tiles_y = (height + TILE - 1) // TILE
    L = lights.shape[1]
    use_tangents, use_uv = uses_maps(materials, tangent_space)
    bg0 = min(max(background[0], 0.0), 1.0)
    bg1 = min(max(background[1], 0.0), 1.0)
    bg2 = min(max(background[2], 0.0), 1.0)
    for k in prange(tiles_x * tiles_y):
        x_lo, y_lo, x_hi, y_hi, tri, _ = rasterize_tile(k, tiles_x, width, height, xy, z, bounds, items, starts)
        scratch = np.empty((L + 1, LIGHT_FIELDS))
        for y in range(y_lo, y_hi + 1):
            for x in range(x_lo, x_hi + 1):
                t = tri[(y - y_lo) * TILE + (x - x_lo)]
                if t < 0:
                    out_face[y, x] = -1
                    if final:
                        out_color[y, x, 0], out_color[y, x, 1], out_color[y, x, 2] = bg0, bg1, bg2
                    continue
                f = face[t]
                out_face[y, x] = f
                if mode == FLAT:
                    r, g, b = face_colors[f, 0], face_colors[f, 1], face_colors[f, 2]
                else:
                    b0, b1, b2 = winner_bary(xy, invw, clip_index, clip_bary, t,
                                             x * SUBPIXEL + HALF, y * SUBPIXEL + HALF)
                    if mode == GOURAUD:
                        r, g, b = gouraud_pixel(f, b0, b1, b2, faces, uv, face_mat, face_front, materials,
                                                front_colors, back_colors, two_sided, tex_data, tex_info)
                    else:
                        r, g, b = phong_pixel(f, b0, b1, b2, faces, p, n, tan, uv, face_obj, face_mat,
                                              face_front, materials, lights, views, dist_scale, params,
                                              tex_data, tex_info, two_sided, tangent_space, use_tangents,
                                              use_uv, scratch)
                if final:
                    r, g, b = min(max(r, 0.0), 1.0), min(max(g, 0.0), 1.0), min(max(b, 0.0), 1.0)
                out_color[y, x, 0], out_color[y, x, 1], out_color[y, x, 2] = r, g, b
