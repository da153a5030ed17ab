"""Triangle setup: clip against near/far (and a guard band), divide by w, snap to sub-pixels.

Input: clip-space vertices (V, 4) (OpenGL: visible when -w <= x, y, z <= w) and faces.
Output, per raster triangle t (after clipping a face may give several):
  xy (T, 3, 2) float64 screen coordinates in units of 1/SUBPIXEL pixel, snapped to integers
  z (T, 3) window depth, invw (T, 3) 1 / w_clip
  face (T,) int64 the face it came from (-1: an unused slot, to be skipped)
  clip_bary (T, 3, 3) rows = barycentrics of its vertices w.r.t. the face's vertices
    (only where clip_index[t] >= 0; unclipped triangles map to the face's own vertices).
"""
from __future__ import annotations

from .. import _kernel_cache  # noqa: F401  (drops stale Numba caches first)

import numpy as np
from numba import njit, prange

from ..conventions import SUBPIXEL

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
def _snap_vertex(x, y, z, w, width, height, out_xy, out_z, out_invw, t, k):
    """Perspective divide, viewport, snap to 1/SUBPIXEL pixel (see conventions.py)."""
    iw = 1.0 / w
    xn, yn, zn = x * iw, y * iw, z * iw
    out_xy[t, k, 0] = np.floor((xn + 1.0) * 0.5 * width * SUBPIXEL + 0.5)
    out_xy[t, k, 1] = np.floor((1.0 - yn) * 0.5 * height * SUBPIXEL + 0.5)
    out_z[t, k] = min(max((zn + 1.0) * 0.5, 0.0), 1.0)
    out_invw[t, k] = iw


@njit(cache=True)
def _clip_face(clip, faces, f, code_or, gx, gy, width, height, xy, z, invw, face, clip_index, clip_bary,
               t0, b0):
    """Clip face f against the planes in code_or; write its fan at slots t0.. (at most MAX_PIECES)."""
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
    for k in range(pieces):                 # fan of the clipped polygon
        t = t0 + k
        for q in range(3):
            i = 0 if q == 0 else k + q
            _snap_vertex(P[i, 0], P[i, 1], P[i, 2], P[i, 3], width, height, xy, z, invw, t, q)
            for c in range(3):
                clip_bary[b0 + k, q, c] = P[i, 4 + c]
        face[t] = f
        clip_index[t] = b0 + k
    for k in range(pieces, MAX_PIECES):     # unused slots
        face[t0 + k] = -1


MAX_PIECES = 7   # a triangle clipped by 6 planes has at most 9 vertices: 7 fan triangles


@njit(parallel=True, cache=True)
def classify_faces(clip, faces, width, height, code_or, slots):
    """Per face: the OR of its vertices' outcodes and its raster slots (0 outside, 1, or MAX_PIECES)."""
    gx = GUARD_PIXELS / (0.5 * width)
    gy = GUARD_PIXELS / (0.5 * height)
    for f in prange(faces.shape[0]):
        ca, co = 63, 0
        for k in range(3):
            v = faces[f, k]
            c = _outcode(clip[v, 0], clip[v, 1], clip[v, 2], clip[v, 3], gx, gy)
            ca &= c
            co |= c
        code_or[f] = co
        slots[f] = 0 if ca != 0 else (1 if co == 0 else MAX_PIECES)


@njit(parallel=True, cache=True)
def emit_triangles(clip, faces, width, height, code_or, slots, start, cstart, xy, z, invw, face, clip_index,
                   clip_bary):
    """Write every face's raster triangle(s) at its slot start[f] (clipped ones at cstart[f] too)."""
    gx = GUARD_PIXELS / (0.5 * width)
    gy = GUARD_PIXELS / (0.5 * height)
    for f in prange(faces.shape[0]):
        if slots[f] == 1:
            t = start[f]
            for k in range(3):
                v = faces[f, k]
                _snap_vertex(clip[v, 0], clip[v, 1], clip[v, 2], clip[v, 3], width, height, xy, z, invw, t, k)
            face[t] = f
            clip_index[t] = -1
        elif slots[f] == MAX_PIECES:
            _clip_face(clip, faces, f, code_or[f], gx, gy, width, height, xy, z, invw, face, clip_index,
                       clip_bary, start[f], cstart[f])


@njit(cache=True)
def slot_starts(slots, start, cstart):
    """Prefix sums: each face's first raster slot and first clip-barycentric row.
    Returns (total slots, clipped faces)."""
    t = 0
    c = 0
    for f in range(slots.shape[0]):
        start[f] = t
        cstart[f] = c * MAX_PIECES
        t += slots[f]
        if slots[f] == MAX_PIECES:
            c += 1
    return t, c


def setup_triangles(clip, faces, width, height, ws=None):
    """See module docstring.  Returns (xy, z, invw, face, clip_index, clip_bary).

    Raster triangles stay in face order (a clipped face takes MAX_PIECES slots; unused
    slots have face = -1), so depth ties resolve the same on any thread count.
    ws: a workspace.Workspace to take the buffers from (default: fresh arrays).
    """
    from ..workspace import fresh
    ws = ws or fresh()
    F = len(faces)
    code_or = ws.get("setup.code_or", (F,), np.int64)
    slots = ws.get("setup.slots", (F,), np.int64)
    classify_faces(clip, faces, width, height, code_or, slots)
    start = ws.get("setup.start", (F,), np.int64)
    cstart = ws.get("setup.cstart", (F,), np.int64)
    T, n_clip = slot_starts(slots, start, cstart)
    xy = ws.get("setup.xy", (T, 3, 2), np.float64)
    z = ws.get("setup.z", (T, 3), np.float64)
    invw = ws.get("setup.invw", (T, 3), np.float64)
    face = ws.get("setup.face", (T,), np.int64)
    clip_index = ws.get("setup.clip_index", (T,), np.int64)
    clip_bary = ws.get("setup.clip_bary", (MAX_PIECES * n_clip, 3, 3), np.float64)
    emit_triangles(clip, faces, width, height, code_or, slots, start, cstart, xy, z, invw, face, clip_index,
                   clip_bary)
    return xy, z, invw, face, clip_index, clip_bary
