"""Shading modes: they choose where the lighting of lighting.py is evaluated, nothing more.

- flat: once per face (face normal at the centroid, or the provoking = last vertex)
- gouraud: once per vertex; emission, ambient+diffuse and specular interpolated apart
- phong: once per pixel with the interpolated, renormalized normal and position

Every evaluation goes through ``shade_surface``, which also enters tangent space
(space = "tangent": lights and viewer are carried into the point's T, B, N frame)
and applies normal maps; where neither is involved it is ``shade_plain``, which the
per-vertex and per-face loops evaluate for runs of one object and material through
``lighting.shade_batch`` (shade_point for a batch of points, bit for bit).  Inputs are the Prepared arrays (prepare.py), in the
lighting frame; outputs are linear, unclamped RGB.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .lighting import BATCH_ROWS, DIFFUSE_MAP, NORMAL_MAP, normalize3, shade_batch, shade_point
from .lights import DIR, LIGHT_FIELDS, POS
from .schedule import claim

CHUNK = 1024   # vertices or faces per task of the parallel per-vertex and per-face loops
BATCH = 128    # points per lighting.shade_batch call (structure of arrays, vectorized)


@njit(cache=True, inline="always")
def sample_texture(tex_data, tex_info, tid, u, v):
    """Bilinear, repeat-wrapped sample at (u, v); texel (i, j) is centred at ((i+.5)/W, 1-(j+.5)/H)."""
    off, w, h = tex_info[tid, 0], tex_info[tid, 1], tex_info[tid, 2]
    x = u * w - 0.5
    y = (1.0 - v) * h - 0.5
    fx, fy = math.floor(x), math.floor(y)
    ax, ay = x - fx, y - fy
    i0 = int(fx) % w
    j0 = int(fy) % h
    i1 = (i0 + 1) % w
    j1 = (j0 + 1) % h
    r = g = b = 0.0
    for jj, wy in ((j0, 1.0 - ay), (j1, ay)):
        for ii, wx in ((i0, 1.0 - ax), (i1, ax)):
            k = off + jj * w + ii
            wgt = wx * wy
            r += wgt * tex_data[k, 0]
            g += wgt * tex_data[k, 1]
            b += wgt * tex_data[k, 2]
    return r, g, b


@njit(cache=True, inline="always")
def tangent_frame(nx, ny, nz, tx, ty, tz, w):
    """Orthonormal (T, B, N) from a normal and a tangent: T re-orthogonalized against N,
    B = w (N x T).  ok = False where T vanishes (an arbitrary perpendicular T is used)."""
    nx, ny, nz = normalize3(nx, ny, nz)
    d = nx * tx + ny * ty + nz * tz
    tx, ty, tz = normalize3(tx - d * nx, ty - d * ny, tz - d * nz)
    ok = tx != 0.0 or ty != 0.0 or tz != 0.0
    if not ok:
        if abs(nx) < 0.9:
            tx, ty, tz = normalize3(0.0, nz, -ny)          # N x X
        else:
            tx, ty, tz = normalize3(-nz, 0.0, nx)          # N x Y
        if tx == 0.0 and ty == 0.0 and tz == 0.0:
            tx = 1.0
    sgn = 1.0 if w >= 0.0 else -1.0
    bx, by, bz = sgn * (ny * tz - nz * ty), sgn * (nz * tx - nx * tz), sgn * (nx * ty - ny * tx)
    return tx, ty, tz, bx, by, bz, nx, ny, nz, ok


@njit(cache=True, inline="always")
def plain_normal(nx, ny, nz, back):
    """The shading normal where neither tangent space nor a normal map is involved: n normalized,
    negated for the back."""
    nx, ny, nz = normalize3(nx, ny, nz)
    if back:
        nx, ny, nz = -nx, -ny, -nz
    return nx, ny, nz


@njit(cache=True, inline="always")
def shade_plain(px, py, pz, nx, ny, nz, back, view, lights, mat, params, dist_scale):
    """shade_surface where neither tangent space nor a normal map is involved, with one object's
    view, lights and dist_scale (the per-vertex and per-face loops do the same through shade_batch)."""
    nx, ny, nz = plain_normal(nx, ny, nz, back)
    return shade_point(px, py, pz, nx, ny, nz, view, lights, mat, params, dist_scale)


@njit(cache=True, inline="always")
def uses_plain(mat, tangent_space):
    """shade_surface is shade_plain for this material row."""
    return not tangent_space and mat[NORMAL_MAP] < 0


@njit(cache=True, inline="always")
def shade_surface(px, py, pz, nx, ny, nz, tx, ty, tz, tw, u, v, obj, mat, back, tangent_space,
                  lights, views, dist_scale, params, tex_data, tex_info, scratch):
    """Light one surface point (frame = the lighting frame; eye space when tangent_space).

    n need not be unit; back = lit from the back (two-sided): the (perturbed) normal is negated.
    scratch: (L + 1, LIGHT_FIELDS) work space.  Returns (emission, ambient+diffuse, specular), 9 floats.
    """
    nmap = int(mat[NORMAL_MAP])
    if not tangent_space and nmap < 0:
        return shade_plain(px, py, pz, nx, ny, nz, back, views[obj], lights[obj], mat, params, dist_scale[obj])
    Tx, Ty, Tz, Bx, By, Bz, Nx, Ny, Nz, t_ok = tangent_frame(nx, ny, nz, tx, ty, tz, tw)
    # the shading normal in tangent space
    ntx, nty, ntz = 0.0, 0.0, 1.0
    if nmap >= 0 and t_ok:
        r, g, b = sample_texture(tex_data, tex_info, nmap, u, v)
        qx, qy, qz = normalize3(2.0 * r - 1.0, 2.0 * g - 1.0, 2.0 * b - 1.0)
        if qx != 0.0 or qy != 0.0 or qz != 0.0:
            ntx, nty, ntz = qx, qy, qz
    if back:
        ntx, nty, ntz = -ntx, -nty, -ntz
    if not tangent_space:
        sx, sy, sz = normalize3(ntx * Tx + nty * Bx + ntz * Nx, ntx * Ty + nty * By + ntz * Ny,
                                ntx * Tz + nty * Bz + ntz * Nz)
        return shade_point(px, py, pz, sx, sy, sz, views[obj], lights[obj], mat, params, dist_scale[obj])
    # tangent space: the point is the origin; rows of the rotation are T, B, N
    src = lights[obj]
    for i in range(src.shape[0]):
        for c in range(LIGHT_FIELDS):
            scratch[i, c] = src[i, c]
        dx, dy, dz = src[i, POS] - px, src[i, POS + 1] - py, src[i, POS + 2] - pz
        scratch[i, POS] = Tx * dx + Ty * dy + Tz * dz
        scratch[i, POS + 1] = Bx * dx + By * dy + Bz * dz
        scratch[i, POS + 2] = Nx * dx + Ny * dy + Nz * dz
        dx, dy, dz = src[i, DIR], src[i, DIR + 1], src[i, DIR + 2]
        scratch[i, DIR] = Tx * dx + Ty * dy + Tz * dz
        scratch[i, DIR + 1] = Bx * dx + By * dy + Bz * dz
        scratch[i, DIR + 2] = Nx * dx + Ny * dy + Nz * dz
    vw = views[obj]
    view_t = scratch[src.shape[0]]       # the spare last row holds v (or the eye) in tangent space
    if params[1] != 0.0:       # local viewer: the eye relative to the point
        dx, dy, dz = vw[0] - px, vw[1] - py, vw[2] - pz
    else:
        dx, dy, dz = vw[0], vw[1], vw[2]
    view_t[0] = Tx * dx + Ty * dy + Tz * dz
    view_t[1] = Bx * dx + By * dy + Bz * dz
    view_t[2] = Nx * dx + Ny * dy + Nz * dz
    return shade_point(0.0, 0.0, 0.0, ntx, nty, ntz, view_t, scratch[:src.shape[0]], mat, params,
                       dist_scale[obj])


@njit(cache=True, inline="always")
def _texel_factor(mat, tex_data, tex_info, u, v):
    tid = int(mat[DIFFUSE_MAP])
    if tid < 0:
        return 1.0, 1.0, 1.0
    return sample_texture(tex_data, tex_info, tid, u, v)


@njit(cache=True, inline="always")
def phong_pixel(f, b0, b1, b2, faces, p, n, tan, uv, face_obj, face_mat, face_front, materials, lights, views,
                dist_scale, params, tex_data, tex_info, two_sided, tangent_space, use_tangents, use_uv, scratch):
    """Phong at one sample of face f with perspective-correct barycentrics b: interpolate p, n
    (vertex normals are unit), T and uv (only where something reads them), light.  Returns rgb."""
    i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
    px = b0 * p[i0, 0] + b1 * p[i1, 0] + b2 * p[i2, 0]
    py = b0 * p[i0, 1] + b1 * p[i1, 1] + b2 * p[i2, 1]
    pz = b0 * p[i0, 2] + b1 * p[i1, 2] + b2 * p[i2, 2]
    nx = b0 * n[i0, 0] + b1 * n[i1, 0] + b2 * n[i2, 0]
    ny = b0 * n[i0, 1] + b1 * n[i1, 1] + b2 * n[i2, 1]
    nz = b0 * n[i0, 2] + b1 * n[i1, 2] + b2 * n[i2, 2]
    tx = ty = tz = u = v = 0.0
    if use_tangents:
        tx = b0 * tan[i0, 0] + b1 * tan[i1, 0] + b2 * tan[i2, 0]
        ty = b0 * tan[i0, 1] + b1 * tan[i1, 1] + b2 * tan[i2, 1]
        tz = b0 * tan[i0, 2] + b1 * tan[i1, 2] + b2 * tan[i2, 2]
    if use_uv:
        u = b0 * uv[i0, 0] + b1 * uv[i1, 0] + b2 * uv[i2, 0]
        v = b0 * uv[i0, 1] + b1 * uv[i1, 1] + b2 * uv[i2, 1]
    mat = materials[face_mat[f]]
    back = two_sided and not face_front[f]
    er, eg, eb, ar, ag, ab, sr, sg, sb = shade_surface(
        px, py, pz, nx, ny, nz, tx, ty, tz, tan[i0, 3], u, v, face_obj[f], mat, back, tangent_space,
        lights, views, dist_scale, params, tex_data, tex_info, scratch)
    tr, tg, tb = _texel_factor(mat, tex_data, tex_info, u, v)
    return er + tr * ar + sr, eg + tg * ag + sg, eb + tb * ab + sb


@njit(cache=True, inline="always")
def gouraud_pixel(f, b0, b1, b2, faces, uv, face_mat, face_front, materials, front_colors, back_colors,
                  two_sided, tex_data, tex_info):
    """Gouraud at one sample: the three parts of the vertex colours interpolated apart; the texel
    multiplies the middle one.  Returns rgb."""
    i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
    col = back_colors if (two_sided and not face_front[f]) else front_colors
    mat = materials[face_mat[f]]
    tr = tg = tb = 1.0
    if mat[DIFFUSE_MAP] >= 0:
        u = b0 * uv[i0, 0] + b1 * uv[i1, 0] + b2 * uv[i2, 0]
        v = b0 * uv[i0, 1] + b1 * uv[i1, 1] + b2 * uv[i2, 1]
        tr, tg, tb = _texel_factor(mat, tex_data, tex_info, u, v)
    r = (b0 * col[i0, 0] + b1 * col[i1, 0] + b2 * col[i2, 0]
         + tr * (b0 * col[i0, 3] + b1 * col[i1, 3] + b2 * col[i2, 3])
         + b0 * col[i0, 6] + b1 * col[i1, 6] + b2 * col[i2, 6])
    g = (b0 * col[i0, 1] + b1 * col[i1, 1] + b2 * col[i2, 1]
         + tg * (b0 * col[i0, 4] + b1 * col[i1, 4] + b2 * col[i2, 4])
         + b0 * col[i0, 7] + b1 * col[i1, 7] + b2 * col[i2, 7])
    b = (b0 * col[i0, 2] + b1 * col[i1, 2] + b2 * col[i2, 2]
         + tb * (b0 * col[i0, 5] + b1 * col[i1, 5] + b2 * col[i2, 5])
         + b0 * col[i0, 8] + b1 * col[i1, 8] + b2 * col[i2, 8])
    return r, g, b


@njit(cache=True)
def uses_maps(materials, tangent_space):
    """(use_tangents, use_uv): whether any material reads tangents or texture coordinates."""
    nmap = np.any(materials[:, NORMAL_MAP] >= 0)
    return tangent_space or nmap, nmap or np.any(materials[:, DIFFUSE_MAP] >= 0)


@njit(parallel=True, cache=True)
def shade_phong(face, bary, faces, p, n, tan, uv, face_obj, face_mat, face_front, materials, lights, views,
                dist_scale, params, tex_data, tex_info, two_sided, tangent_space, out):
    """Per covered sample of Fragments (face, bary): phong_pixel into out (H, W, 3)."""
    H, W = face.shape
    L = lights.shape[1]
    use_tangents, use_uv = uses_maps(materials, tangent_space)
    for y in prange(H):
        scratch = np.empty((L + 1, LIGHT_FIELDS))
        for x in range(W):
            f = face[y, x]
            if f < 0:
                continue
            out[y, x, 0], out[y, x, 1], out[y, x, 2] = phong_pixel(
                f, bary[y, x, 0], bary[y, x, 1], bary[y, x, 2], faces, p, n, tan, uv, face_obj, face_mat,
                face_front, materials, lights, views, dist_scale, params, tex_data, tex_info, two_sided,
                tangent_space, use_tangents, use_uv, scratch)


@njit(cache=True, inline="always")
def _run_end(start, end, obj, mat):
    """The end of the run of items from start on (before end) with the same object and material."""
    j = start + 1
    while j < end and obj[j] == obj[start] and mat[j] == mat[start]:
        j += 1
    return j


@njit(cache=True, inline="always")
def _batch_buffers(lights):
    """Scratch for _light_plain_*: positions, normals (3, BATCH), lit results (9, BATCH), shade_batch's
    own (BATCH_ROWS, BATCH), uv (2, BATCH), and shade_surface's (L + 1, LIGHT_FIELDS)."""
    return (np.empty((3, BATCH)), np.empty((3, BATCH)), np.empty((9, BATCH)), np.empty((BATCH_ROWS, BATCH)),
            np.empty((2, BATCH)), np.empty((lights.shape[1] + 1, LIGHT_FIELDS)))


@njit(cache=True, error_model="numpy")
def _light_plain_vertices(p, n, view, lights, mat, params, dist_scale, back, out, pos, nrm, lit, tmp):
    """shade_plain at every vertex of p, n (V, 3) (one object, one material) into out (V, 9), or
    summed into out (V, 3) (vertex_color_columns), BATCH vertices at a time through shade_batch; pos,
    nrm, lit, tmp: see _batch_buffers."""
    V = p.shape[0]
    summed = out.shape[1] == 3
    for b0 in range(0, V, BATCH):
        m = min(BATCH, V - b0)
        for j in range(m):
            i = b0 + j
            pos[0, j], pos[1, j], pos[2, j] = p[i, 0], p[i, 1], p[i, 2]
            nrm[0, j], nrm[1, j], nrm[2, j] = plain_normal(n[i, 0], n[i, 1], n[i, 2], back)
        shade_batch(m, pos, nrm, view, lights, mat, params, dist_scale, lit, tmp)
        if summed:
            for j in range(m):
                for c in range(3):
                    out[b0 + j, c] = summed_color(lit[c, j], lit[3 + c, j], lit[6 + c, j])
        else:
            for j in range(m):
                for c in range(9):
                    out[b0 + j, c] = lit[c, j]


@njit(cache=True, inline="always")
def summed_color(emission, ambient_diffuse, specular):
    """One channel of an untextured colour, emission + (ambient + diffuse) + specular (the texel
    factor is 1): the one sum plain Gouraud interpolates."""
    return emission + ambient_diffuse + specular


@njit(cache=True, error_model="numpy")
def _light_vertex_range(start, end, p, n, tan, uv, vert_obj, vert_mat, materials, lights, views, dist_scale,
                        params, tex_data, tex_info, back, tangent_space, out):
    """Vertices start..end, by runs of one object and material."""
    pos, nrm, lit, tmp, _, scratch = _batch_buffers(lights)
    i = start
    while i < end:
        j = _run_end(i, end, vert_obj, vert_mat)
        obj, mat = vert_obj[i], materials[vert_mat[i]]
        if uses_plain(mat, tangent_space):
            _light_plain_vertices(p[i:j], n[i:j], views[obj], lights[obj], mat, params, dist_scale[obj], back,
                                  out[i:j], pos, nrm, lit, tmp)
        else:
            for k in range(i, j):
                res = shade_surface(p[k, 0], p[k, 1], p[k, 2], n[k, 0], n[k, 1], n[k, 2], tan[k, 0], tan[k, 1],
                                    tan[k, 2], tan[k, 3], uv[k, 0], uv[k, 1], obj, mat, back, tangent_space, lights,
                                    views, dist_scale, params, tex_data, tex_info, scratch)
                if out.shape[1] == 3:
                    for c in range(3):
                        out[k, c] = summed_color(res[c], res[3 + c], res[6 + c])
                else:
                    for c in range(9):
                        out[k, c] = res[c]
        i = j


def vertex_color_columns(materials) -> int:
    """Columns of the Gouraud vertex colours render() asks light_vertices for: 3, their sums
    (summed_color), when no material has a diffuse map (plain Gouraud: the model is linear, so
    interpolating the sum is the same model in a third of the work, and it rounds differently by
    ~1e-16); else 9 (the texel multiplies the middle part)."""
    return 3 if not (materials[:, DIFFUSE_MAP] >= 0).any() else 9


@njit(parallel=True, cache=True)
def light_vertices(p, n, tan, uv, vert_obj, vert_mat, materials, lights, views, dist_scale, params,
                   tex_data, tex_info, back, tangent_space, out, workers):
    """Per vertex (Gouraud): out (V, 9) = emission, ambient+diffuse, specular, or out (V, 3) their
    sum (summed_color: plain Gouraud, see vertex_color_columns); back = lit from behind.

    The parallel loop only hands out chunks (shared by `workers`: shadelab.schedule); the work is in
    a plain Numba function, which keeps Numba's parallel passes off the big inlined lighting code
    (compile time).
    """
    V = p.shape[0]
    chunks = (V + CHUNK - 1) // CHUNK
    taken = np.zeros(3 * workers, np.int64)
    for w in prange(workers):
        while True:
            c = claim(taken, w, workers, chunks)
            if c < 0:
                break
            _light_vertex_range(c * CHUNK, min(V, (c + 1) * CHUNK), p, n, tan, uv, vert_obj, vert_mat, materials,
                                lights, views, dist_scale, params, tex_data, tex_info, back, tangent_space, out)


@njit(parallel=True, cache=True)
def shade_gouraud(face, bary, faces, uv, face_mat, face_front, materials, front_colors, back_colors,
                  two_sided, tex_data, tex_info, out):
    """Per covered sample of Fragments (face, bary): gouraud_pixel into out (H, W, 3)."""
    H, W = face.shape
    for y in prange(H):
        for x in range(W):
            f = face[y, x]
            if f < 0:
                continue
            out[y, x, 0], out[y, x, 1], out[y, x, 2] = gouraud_pixel(
                f, bary[y, x, 0], bary[y, x, 1], bary[y, x, 2], faces, uv, face_mat, face_front, materials,
                front_colors, back_colors, two_sided, tex_data, tex_info)


@njit(cache=True, inline="always")
def _flat_point(f, faces, p, n, tan, uv, provoking, with_tangent, with_uv):
    """Where flat shading lights face f: (p, n, tangent xyz, u, v) of the provoking (last) vertex, or
    the centroid with the geometric normal (p1 - p0) x (p2 - p0), the summed tangent and the centroid's
    uv.  The tangent (uv) is left zero unless with_tangent (with_uv)."""
    i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
    tx = ty = tz = u = v = 0.0
    if provoking:
        px, py, pz = p[i2, 0], p[i2, 1], p[i2, 2]
        nx, ny, nz = n[i2, 0], n[i2, 1], n[i2, 2]
        if with_tangent:
            tx, ty, tz = tan[i2, 0], tan[i2, 1], tan[i2, 2]
        if with_uv:
            u, v = uv[i2, 0], uv[i2, 1]
    else:
        px = (p[i0, 0] + p[i1, 0] + p[i2, 0]) / 3.0
        py = (p[i0, 1] + p[i1, 1] + p[i2, 1]) / 3.0
        pz = (p[i0, 2] + p[i1, 2] + p[i2, 2]) / 3.0
        e1x, e1y, e1z = p[i1, 0] - p[i0, 0], p[i1, 1] - p[i0, 1], p[i1, 2] - p[i0, 2]
        e2x, e2y, e2z = p[i2, 0] - p[i0, 0], p[i2, 1] - p[i0, 1], p[i2, 2] - p[i0, 2]
        nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
        if with_tangent:
            tx = tan[i0, 0] + tan[i1, 0] + tan[i2, 0]
            ty = tan[i0, 1] + tan[i1, 1] + tan[i2, 1]
            tz = tan[i0, 2] + tan[i1, 2] + tan[i2, 2]
        if with_uv:
            u = (uv[i0, 0] + uv[i1, 0] + uv[i2, 0]) / 3.0
            v = (uv[i0, 1] + uv[i1, 1] + uv[i2, 1]) / 3.0
    return px, py, pz, nx, ny, nz, tx, ty, tz, u, v


@njit(cache=True, inline="always")
def _face_color(res, mat, tex_data, tex_info, u, v):
    """A flat face's rgb from shade_*'s (emission, ambient+diffuse, specular) and its texel."""
    er, eg, eb, ar, ag, ab, sr, sg, sb = res
    tr, tg, tb = _texel_factor(mat, tex_data, tex_info, u, v)
    return er + tr * ar + sr, eg + tg * ag + sg, eb + tb * ab + sb


@njit(cache=True, inline="always")
def _selected(mark, f):
    """Whether face f is lit: mark (F,) uint8, nonzero for the faces the frame shows, or empty: all."""
    return mark.shape[0] == 0 or mark[f] != 0


@njit(cache=True, error_model="numpy")
def _light_plain_faces(start, end, mark, faces, face_front, p, n, uv, view, lights, mat, params, dist_scale, tex_data,
                       tex_info, two_sided, provoking, out, pos, nrm, lit, tmp, tex, ids):
    """shade_plain for the faces start..end of faces (F, 3) that mark selects (one object, one material)
    into out (F, 3), BATCH faces at a time through shade_batch (which works point by point: a face's
    bits do not depend on its batch); pos, nrm, lit, tmp, tex: see _batch_buffers; ids (BATCH,)."""
    with_uv = mat[DIFFUSE_MAP] >= 0
    f = start
    while f < end:
        m = 0
        while f < end and m < BATCH:
            if _selected(mark, f):
                # no tangent is read (p stands in for the tangent array)
                px, py, pz, nx, ny, nz, _, _, _, u, v = _flat_point(f, faces, p, n, p, uv, provoking, False, with_uv)
                ids[m] = f
                pos[0, m], pos[1, m], pos[2, m] = px, py, pz
                nrm[0, m], nrm[1, m], nrm[2, m] = plain_normal(nx, ny, nz, two_sided and not face_front[f])
                tex[0, m], tex[1, m] = u, v
                m += 1
            f += 1
        shade_batch(m, pos, nrm, view, lights, mat, params, dist_scale, lit, tmp)
        for j in range(m):
            out[ids[j], 0], out[ids[j], 1], out[ids[j], 2] = _face_color(
                (lit[0, j], lit[1, j], lit[2, j], lit[3, j], lit[4, j], lit[5, j], lit[6, j], lit[7, j], lit[8, j]),
                mat, tex_data, tex_info, tex[0, j], tex[1, j])


@njit(cache=True, error_model="numpy")
def _light_face_range(start, end, mark, p, n, tan, uv, faces, face_obj, face_mat, face_front, materials, lights,
                      views, dist_scale, params, tex_data, tex_info, two_sided, tangent_space, provoking, out):
    """Faces start..end that mark selects, by runs of one object and material."""
    pos, nrm, lit, tmp, tex, scratch = _batch_buffers(lights)
    ids = np.empty(BATCH, np.int64)             # the batch's face numbers
    i = start
    while i < end:
        j = _run_end(i, end, face_obj, face_mat)
        obj, mat = face_obj[i], materials[face_mat[i]]
        if uses_plain(mat, tangent_space):
            _light_plain_faces(i, j, mark, faces, face_front, p, n, uv, views[obj], lights[obj], mat, params,
                               dist_scale[obj], tex_data, tex_info, two_sided, provoking, out, pos, nrm, lit, tmp,
                               tex, ids)
        else:
            for f in range(i, j):
                if not _selected(mark, f):
                    continue
                px, py, pz, nx, ny, nz, tx, ty, tz, u, v = _flat_point(f, faces, p, n, tan, uv, provoking, True,
                                                                       True)
                back = two_sided and not face_front[f]
                res = shade_surface(px, py, pz, nx, ny, nz, tx, ty, tz, tan[faces[f, 0], 3], u, v, obj, mat, back,
                                    tangent_space, lights, views, dist_scale, params, tex_data, tex_info, scratch)
                out[f, 0], out[f, 1], out[f, 2] = _face_color(res, mat, tex_data, tex_info, u, v)
        i = j


@njit(parallel=True, cache=True)
def light_faces(p, n, tan, uv, faces, face_obj, face_mat, face_front, materials, lights, views, dist_scale,
                params, tex_data, tex_info, two_sided, tangent_space, provoking, mark, out, workers):
    """Flat: one colour per face (F, 3), texture included.  mark (F,) uint8: light only the faces where
    it is nonzero (the others' rows are left as they are), or empty: all faces.

    face: the geometric normal (p1 - p0) x (p2 - p0) at the centroid, texel at the centroid's uv.
    provoking: the last vertex, its normal and its uv (OpenGL's GL_FLAT).
    workers: shadelab.schedule (chunks of CHUNK faces are shared).
    """
    F = faces.shape[0]
    chunks = (F + CHUNK - 1) // CHUNK
    taken = np.zeros(3 * workers, np.int64)
    for w in prange(workers):
        while True:
            c = claim(taken, w, workers, chunks)
            if c < 0:
                break
            _light_face_range(c * CHUNK, min(F, (c + 1) * CHUNK), mark, p, n, tan, uv, faces, face_obj, face_mat,
                              face_front, materials, lights, views, dist_scale, params, tex_data, tex_info,
                              two_sided, tangent_space, provoking, out)


@njit(parallel=True, cache=True)
def shade_flat(face, face_colors, out):
    H, W = face.shape
    for y in prange(H):
        for x in range(W):
            f = face[y, x]
            if f >= 0:
                out[y, x, 0] = face_colors[f, 0]
                out[y, x, 1] = face_colors[f, 1]
                out[y, x, 2] = face_colors[f, 2]


@njit(parallel=True, cache=True)
def resolve(color, face, background, samples, out):
    """Box-filter samples x samples blocks; each sample (background too) clamped to [0, 1] first."""
    H, W = out.shape[0], out.shape[1]
    inv = 1.0 / (samples * samples)
    bg0 = min(max(background[0], 0.0), 1.0)
    bg1 = min(max(background[1], 0.0), 1.0)
    bg2 = min(max(background[2], 0.0), 1.0)
    for y in prange(H):
        for x in range(W):
            a0 = a1 = a2 = 0.0
            for j in range(samples):
                for i in range(samples):
                    yy, xx = y * samples + j, x * samples + i
                    if face[yy, xx] < 0:
                        a0 += bg0
                        a1 += bg1
                        a2 += bg2
                    else:
                        a0 += min(max(color[yy, xx, 0], 0.0), 1.0)
                        a1 += min(max(color[yy, xx, 1], 0.0), 1.0)
                        a2 += min(max(color[yy, xx, 2], 0.0), 1.0)
            out[y, x, 0] = a0 * inv
            out[y, x, 1] = a1 * inv
            out[y, x, 2] = a2 * inv
