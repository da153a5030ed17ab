"""The per-vertex and per-face work of the vertex stage, as Numba kernels (prepare.py drives them).

Matrices are 4x4 acting on column vectors; outputs are written at ``offset`` into
arrays that hold all objects.
"""
from __future__ import annotations

from . import _kernel_cache  # noqa: F401  (drops stale Numba caches first)

import math

from numba import njit, prange


@njit(parallel=True, cache=True)
def transform_vertices(positions, normals, tangents, clip_from_object, frame_from_object, normals_to_frame,
                       offset, out_clip, out_p, out_n, out_t):
    """positions, normals (V, 3) object space; tangents (V, 4) or (0, 4).

    out_clip (., 4) clip space; out_p (., 3) frame positions; out_n (., 3) unit normals in the frame
    (through normals_to_frame, the inverse transpose); out_t (., 4) unit tangents (as vectors) and w.
    """
    has_t = tangents.shape[0] == positions.shape[0]
    for i in prange(positions.shape[0]):
        x, y, z = positions[i, 0], positions[i, 1], positions[i, 2]
        o = offset + i
        for r in range(4):
            out_clip[o, r] = (clip_from_object[r, 0] * x + clip_from_object[r, 1] * y
                              + clip_from_object[r, 2] * z + clip_from_object[r, 3])
        for r in range(3):
            out_p[o, r] = (frame_from_object[r, 0] * x + frame_from_object[r, 1] * y
                           + frame_from_object[r, 2] * z + frame_from_object[r, 3])
        out_n[o, 0], out_n[o, 1], out_n[o, 2] = _linear_unit(normals_to_frame, normals[i, 0], normals[i, 1],
                                                             normals[i, 2])
        if has_t:
            out_t[o, 0], out_t[o, 1], out_t[o, 2] = _linear_unit(frame_from_object, tangents[i, 0], tangents[i, 1],
                                                                 tangents[i, 2])
            out_t[o, 3] = tangents[i, 3]
        else:
            out_t[o, 0], out_t[o, 1], out_t[o, 2], out_t[o, 3] = 0.0, 0.0, 0.0, 1.0


@njit(cache=True, inline="always")
def _linear_unit(m, x, y, z):
    """normalize(m[:3, :3] @ (x, y, z)); zero (or overflowing) vectors give zero."""
    a = m[0, 0] * x + m[0, 1] * y + m[0, 2] * z
    b = m[1, 0] * x + m[1, 1] * y + m[1, 2] * z
    c = m[2, 0] * x + m[2, 1] * y + m[2, 2] * z
    n = math.sqrt(a * a + b * b + c * c)
    if n > 0.0 and n < math.inf:
        return a / n, b / n, c / n
    return 0.0, 0.0, 0.0


@njit(parallel=True, cache=True)
def face_facing(positions, faces, view_from_object, perspective, offset, out_front):
    """out_front[offset + f] = face f is counter-clockwise as seen by the camera.

    In view space the camera sits at the origin (perspective) or looks along -Z (orthographic):
    front when ((p1 - p0) x (p2 - p0)) . (eye - p0) > 0.
    """
    m = view_from_object
    for f in prange(faces.shape[0]):
        ax, ay, az = _to_view(m, positions, faces[f, 0])
        bx, by, bz = _to_view(m, positions, faces[f, 1])
        cx, cy, cz = _to_view(m, positions, faces[f, 2])
        e1x, e1y, e1z = bx - ax, by - ay, bz - az
        e2x, e2y, e2z = cx - ax, cy - ay, cz - az
        nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        if perspective:
            out_front[offset + f] = -(nx * ax + ny * ay + nz * az) > 0.0
        else:
            out_front[offset + f] = nz > 0.0


@njit(cache=True, inline="always")
def _to_view(m, positions, v):
    x, y, z = positions[v, 0], positions[v, 1], positions[v, 2]
    return (m[0, 0] * x + m[0, 1] * y + m[0, 2] * z + m[0, 3],
            m[1, 0] * x + m[1, 1] * y + m[1, 2] * z + m[1, 3],
            m[2, 0] * x + m[2, 1] * y + m[2, 2] * z + m[2, 3])
