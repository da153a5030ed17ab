"""The per-vertex and per-face work of the vertex stage, as Numba kernels (prepare.py drives them).

Matrices are 4x4 acting on column vectors; outputs are written at an offset into
arrays that hold all objects (an object's vertices at ``v_offset``, its faces at
``f_offset``).  Each kernel is one parallel pass that writes every per-vertex
(per-face) array of the object, so no NumPy pass over the big arrays is left in
prepare.
"""
from __future__ import annotations

from . import _kernel_cache  # noqa: F401  (drops stale Numba caches first)

import math

from numba import njit, prange


@njit(parallel=True, cache=True)
def transform_vertices(positions, normals, tangents, uvs, vmat, obj, clip_from_object, frame_from_object,
                       normals_to_frame, view_from_object, v_offset, out_clip, out_p, out_n, out_t, out_uv,
                       out_obj, out_mat, out_view, write_t, write_uv):
    """One object's vertices, written at v_offset + i.

    In: positions, normals (V, 3) object space; tangents (V, 4) or (0, 4) (none); uvs (V, 2) or
    (0, 2) (none: zeros); vmat (V,) material rows, or (1,): the same row for every vertex; obj its
    object number.
    Out: out_clip (., 4) clip space; out_p (., 3) frame positions; out_n (., 3) unit normals in the
    frame (through normals_to_frame, the inverse transpose); out_t (., 4) unit tangents (as vectors)
    and w, (0, 0, 0, 1) without tangents; out_uv (., 2); out_obj, out_mat (.,).
    write_t, write_uv: False leaves out_t (out_uv) unwritten, for frames that never read them (48
    bytes a vertex, 24 MB on the 1M-triangle sphere).
    out_view (., 3): view-space positions for face_facing, or (0, 3) to skip them (when the frame
    is view space, out_p holds them already).
    """
    has_t = tangents.shape[0] == positions.shape[0]
    has_uv = uvs.shape[0] == positions.shape[0]
    one_mat = vmat.shape[0] == 1
    has_view = out_view.shape[0] > 0
    for i in prange(positions.shape[0]):
        x, y, z = positions[i, 0], positions[i, 1], positions[i, 2]
        o = v_offset + i
        for r in range(4):
            out_clip[o, r] = _row(clip_from_object, r, x, y, z)
        for r in range(3):
            out_p[o, r] = _row(frame_from_object, r, x, y, z)
        if has_view:
            for r in range(3):
                out_view[o, r] = _row(view_from_object, r, x, y, z)
        out_n[o, 0], out_n[o, 1], out_n[o, 2] = _linear_unit(normals_to_frame, normals[i, 0], normals[i, 1],
                                                             normals[i, 2])
        if write_t and has_t:
            out_t[o, 0], out_t[o, 1], out_t[o, 2] = _linear_unit(frame_from_object, tangents[i, 0], tangents[i, 1],
                                                                 tangents[i, 2])
            out_t[o, 3] = tangents[i, 3]
        elif write_t:
            out_t[o, 0], out_t[o, 1], out_t[o, 2], out_t[o, 3] = 0.0, 0.0, 0.0, 1.0
        if write_uv:
            out_uv[o, 0], out_uv[o, 1] = (uvs[i, 0], uvs[i, 1]) if has_uv else (0.0, 0.0)
        out_obj[o] = obj
        out_mat[o] = vmat[0] if one_mat else vmat[i]


@njit(cache=True, inline="always")
def _row(m, r, x, y, z):
    """Row r of the affine 4x4 m applied to the point (x, y, z)."""
    return m[r, 0] * x + m[r, 1] * y + m[r, 2] * z + m[r, 3]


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
def prepare_faces(faces, fmat, obj, view_p, perspective, v_offset, f_offset, out_faces, out_obj, out_mat,
                  out_front):
    """One object's faces, written at f_offset + f.

    In: faces (F, 3) indices into the object's vertices; fmat (F,) material rows, or (1,): one row
    for all; view_p (., 3) view-space positions of all objects' vertices (the object's at v_offset).
    Out: out_faces (., 3) = faces + v_offset, or (0, 3) to skip it (prepare then uses ``faces``
    itself); out_obj, out_mat (.,); out_front (.,) the face is counter-clockwise as seen by the camera,
    or (0,) to skip the facing test (view_p is then not read).

    In view space the camera sits at the origin (perspective) or looks along -Z (orthographic):
    front when ((p1 - p0) x (p2 - p0)) . (eye - p0) > 0.
    """
    one_mat = fmat.shape[0] == 1
    copy_faces = out_faces.shape[0] > 0
    facing = out_front.shape[0] > 0
    for f in prange(faces.shape[0]):
        i0, i1, i2 = faces[f, 0] + v_offset, faces[f, 1] + v_offset, faces[f, 2] + v_offset
        o = f_offset + f
        if copy_faces:
            out_faces[o, 0], out_faces[o, 1], out_faces[o, 2] = i0, i1, i2
        out_obj[o] = obj
        out_mat[o] = fmat[0] if one_mat else fmat[f]
        if not facing:
            continue
        ax, ay, az = view_p[i0, 0], view_p[i0, 1], view_p[i0, 2]
        e1x, e1y, e1z = view_p[i1, 0] - ax, view_p[i1, 1] - ay, view_p[i1, 2] - az
        e2x, e2y, e2z = view_p[i2, 0] - ax, view_p[i2, 1] - ay, view_p[i2, 2] - az
        nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        if perspective:
            out_front[o] = -(nx * ax + ny * ay + nz * az) > 0.0
        else:
            out_front[o] = nz > 0.0
