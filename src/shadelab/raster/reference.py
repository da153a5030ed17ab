"""The slow, obviously correct rasterizer: NumPy, one triangle at a time, whole-frame buffers.

Same inputs and outputs as kernels.rasterize (it shares only the triangle setup),
so tests can compare the two on random meshes.
"""
from __future__ import annotations

import numpy as np

from ..conventions import HALF, SUBPIXEL
from .fragments import Fragments


def _edge(ax, ay, bx, by, px, py):
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


def _top_left(ax, ay, bx, by):
    return (ay == by and bx > ax) or (by < ay)


def rasterize_reference(prep, ws=None) -> Fragments:
    """Fragments of prep's drawn faces (prepare.Prepared), whole-frame, one triangle at a time."""
    from ..pipeline import set_up
    from ..workspace import fresh
    width, height = prep.width, prep.height
    sv, tv, face, clip_index, clip_bary = set_up(prep, ws or fresh())[0]
    corner = sv[tv]                   # (T, 3, 4): each triangle's screen vertices
    xy = corner[:, :, :2]             # whole sub-pixels, as float64 (their products need it)
    z, invw = corner[:, :, 2], corner[:, :, 3]
    depth = np.full((height, width), np.inf)
    tri = np.full((height, width), -1, np.int64)
    for t in range(len(xy)):
        if face[t] < 0:          # an unused slot of a clipped face
            continue
        (ax, ay), (bx, by), (cx, cy) = xy[t]
        za, zb, zc = z[t]
        area = _edge(ax, ay, bx, by, cx, cy)
        if area == 0:
            continue
        if area < 0:
            bx, by, cx, cy, zb, zc, area = cx, cy, bx, by, zc, zb, -area
        x0 = max(0, int(np.ceil((min(ax, bx, cx) - HALF) / SUBPIXEL)))
        x1 = min(width - 1, int(np.floor((max(ax, bx, cx) - HALF) / SUBPIXEL)))
        y0 = max(0, int(np.ceil((min(ay, by, cy) - HALF) / SUBPIXEL)))
        y1 = min(height - 1, int(np.floor((max(ay, by, cy) - HALF) / SUBPIXEL)))
        if x0 > x1 or y0 > y1:
            continue
        py, px = np.mgrid[y0:y1 + 1, x0:x1 + 1].astype(np.float64) * SUBPIXEL + HALF
        w0 = _edge(bx, by, cx, cy, px, py)
        w1 = _edge(cx, cy, ax, ay, px, py)
        w2 = _edge(ax, ay, bx, by, px, py)
        inside = ((w0 > 0) | ((w0 == 0) & _top_left(bx, by, cx, cy))) & \
                 ((w1 > 0) | ((w1 == 0) & _top_left(cx, cy, ax, ay))) & \
                 ((w2 > 0) | ((w2 == 0) & _top_left(ax, ay, bx, by)))
        zz = (w0 * za + w1 * zb + w2 * zc) * (1.0 / area)
        win = inside & (zz < depth[y0:y1 + 1, x0:x1 + 1])
        depth[y0:y1 + 1, x0:x1 + 1][win] = zz[win]
        tri[y0:y1 + 1, x0:x1 + 1][win] = t
    out_face = np.full((height, width), -1, np.int32)
    out_bary = np.zeros((height, width, 3), np.float32)
    ys, xs = np.nonzero(tri >= 0)
    t = tri[ys, xs]
    px, py = xs * float(SUBPIXEL) + HALF, ys * float(SUBPIXEL) + HALF
    a, b, c = xy[t, 0], xy[t, 1], xy[t, 2]
    # screen barycentrics E_i / area, times 1/w, normalized (the area cancels)
    q = np.stack([_edge(b[:, 0], b[:, 1], c[:, 0], c[:, 1], px, py) * invw[t, 0],
                  _edge(c[:, 0], c[:, 1], a[:, 0], a[:, 1], px, py) * invw[t, 1],
                  _edge(a[:, 0], a[:, 1], b[:, 0], b[:, 1], px, py) * invw[t, 2]], 1)
    bary = q * (1.0 / q.sum(1, keepdims=True))
    clipped = clip_index[t] >= 0
    if np.any(clipped):
        bary[clipped] = np.einsum("nk,nkc->nc", bary[clipped], clip_bary[clip_index[t[clipped]]])
    out_face[ys, xs] = face[t]
    out_bary[ys, xs] = bary
    out_depth = np.where(tri >= 0, depth, 1.0).astype(np.float32)
    return Fragments(out_face, out_bary, out_depth)
