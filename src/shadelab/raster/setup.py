"""Triangle setup: clip against near/far (and a guard band), divide by w, snap to sub-pixels.

Input: clip-space vertices (V, 4) (OpenGL: visible when -w <= x, y, z <= w) and faces.
Output, per raster triangle t (after clipping a face may give several):
  xy (T, 3, 2) float64 screen coordinates in units of 1/SUBPIXEL pixel, snapped to integers
  z (T, 3) window depth, invw (T, 3) 1 / w_clip
  face (T,) int64 the face it came from
  clip_bary (T, 3, 3) rows = barycentrics of its vertices w.r.t. the face's vertices
    (only where clip_index[t] >= 0; unclipped triangles map to the face's own vertices).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..conventions import SUBPIXEL

# guard band: |x|, |y| <= GUARD_PIXELS on screen keep every edge-function product exact in float64
GUARD_PIXELS = 32768.0


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def _emit(xs, ys, zs, ws, width, height, out_xy, out_z, out_invw, t):
    for k in range(3):
        iw = 1.0 / ws[k]
        xn, yn, zn = xs[k] * iw, ys[k] * iw, zs[k] * iw
        out_xy[t, k, 0] = np.floor((xn + 1.0) * 0.5 * width * SUBPIXEL + 0.5)
        out_xy[t, k, 1] = np.floor((1.0 - yn) * 0.5 * height * SUBPIXEL + 0.5)
        out_z[t, k] = min(max((zn + 1.0) * 0.5, 0.0), 1.0)
        out_invw[t, k] = iw


@njit(cache=True)
def setup_triangles(clip, faces, width, height):
    """See module docstring.  Returns (xy, z, invw, face, clip_index, clip_bary)."""
    F = faces.shape[0]
    gx = GUARD_PIXELS / (0.5 * width)
    gy = GUARD_PIXELS / (0.5 * height)
    codes_and = np.empty(F, np.int64)
    codes_or = np.empty(F, np.int64)
    n_clip = 0
    n_plain = 0
    for f in range(F):
        ca, co = 63, 0
        for k in range(3):
            v = faces[f, k]
            c = _outcode(clip[v, 0], clip[v, 1], clip[v, 2], clip[v, 3], gx, gy)
            ca &= c
            co |= c
        codes_and[f], codes_or[f] = ca, co
        if ca != 0:
            continue
        if co == 0:
            n_plain += 1
        else:
            n_clip += 1
    T = n_plain + 7 * n_clip
    xy = np.empty((T, 3, 2))
    z = np.empty((T, 3))
    invw = np.empty((T, 3))
    face = np.empty(T, np.int64)
    clip_index = np.full(T, -1, np.int64)
    clip_bary = np.empty((7 * n_clip, 3, 3))
    xs = np.empty(3)
    ys = np.empty(3)
    zs = np.empty(3)
    ws = np.empty(3)
    # polygon buffers: up to 3 + 6 vertices, each with clip coords and barycentrics
    P = np.empty((12, 7))
    Q = np.empty((12, 7))
    t = 0
    nb = 0
    for f in range(F):
        if codes_and[f] != 0:
            continue
        if codes_or[f] == 0:
            for k in range(3):
                v = faces[f, k]
                xs[k], ys[k], zs[k], ws[k] = clip[v, 0], clip[v, 1], clip[v, 2], clip[v, 3]
            _emit(xs, ys, zs, ws, width, height, xy, z, invw, t)
            face[t] = f
            t += 1
            continue
        n = 3
        for k in range(3):
            v = faces[f, k]
            for c in range(4):
                P[k, c] = clip[v, c]
            for c in range(3):
                P[k, 4 + c] = 1.0 if c == k else 0.0
        for plane in range(6):
            if not (codes_or[f] >> plane) & 1:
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
        for k in range(1, n - 1):                   # fan of the clipped polygon
            idx = (0, k, k + 1)
            for q in range(3):
                i = idx[q]
                xs[q], ys[q], zs[q], ws[q] = P[i, 0], P[i, 1], P[i, 2], P[i, 3]
                for c in range(3):
                    clip_bary[nb, q, c] = P[i, 4 + c]
            _emit(xs, ys, zs, ws, width, height, xy, z, invw, t)
            face[t] = f
            clip_index[t] = nb
            t += 1
            nb += 1
    return xy[:t], z[:t], invw[:t], face[:t], clip_index[:t], clip_bary[:nb]
