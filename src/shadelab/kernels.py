"""The CPU engine: every Numba kernel of shadelab, in one module, top to bottom.

    vertex stage   transform_vertices, prepare_faces   object -> lighting frame and clip space
    lighting       shade_point                          the contract's equations, once
    surfaces       surface_terms                        normal maps, tangent space, two-sided
    lit points     light_points                         flat: per face; Gouraud: per vertex
    set-up         setup_triangles                      clip (near/far, guard band), divide, snap
    binning        bin_triangles                        per-tile lists, in triangle order
    tiles          render_tiles                         raster a tile, then colour its pixels
    samples        sample_color                         the one pixel path of each shading mode
    resolve        resolve                              clamp each sample, box filter

Why one module: Numba's cache keys a compiled kernel on the source file it is defined in, not on
the files of the functions and constants it compiles in.  With every kernel, and everything they
compile in, in this file (it imports nothing from shadelab), editing any of it invalidates the
cache; tests/test_kernel_cache.py checks both halves of that.

Data travels in a few named tuples of arrays (Geometry, Look, Screen, Bins, Lit, Target): Numba
types a NamedTuple by its fields, so ``geom.p`` costs nothing in a kernel.  The shading mode, the
lighting model, the classic mistakes and the terms summed into the colour are numbers in
``look.params``, not different kernels: one compile covers every combination.

Frames: positions, normals and lights are in the lighting frame (object, world or eye space; for
space = "tangent", eye space, with tangent space entered per point in surface_terms).  Screen
vertices are in sub-pixels (1/SUBPIXEL pixel), x right, y down, row 0 at the top.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, types
from numba.extending import intrinsic

# ------------------------------------------------------------------------------------------------
# Conventions compiled into the kernels (conventions.py re-exports them for Python code)
# ------------------------------------------------------------------------------------------------
SUBPIXEL = 256         # vertices snap to 1/256 pixel, as GPUs and llvmpipe do: edge functions are exact
HALF = SUBPIXEL // 2   # a pixel's centre, in sub-pixels from its corner
TILE = 64              # tiles are TILE x TILE pixels (or samples)
GUARD_PIXELS = 32768.0  # |x|, |y| on screen within this keep every edge-function product exact

# light rows (LIGHT_FIELDS floats), in the frame the lighting is evaluated in
DIRECTIONAL, POINT, SPOT = 0, 1, 2
TYPE, POS, DIR, AMB, DIF, SPE, ATT, COS_CUTOFF, SPOT_EXP = 0, 1, 4, 7, 10, 13, 16, 19, 20
LIGHT_FIELDS = 21      # DIR: unit, the way the light travels; COS_CUTOFF -2: no cone

# material rows (MAT_FIELDS floats); SHININESS is the exponent used (4 alpha for "matched")
KA, KD, KS, SHININESS, KE, DIFFUSE_MAP, NORMAL_MAP = 0, 3, 6, 9, 10, 13, 14
MAT_FIELDS = 15        # DIFFUSE_MAP, NORMAL_MAP: texture ids, -1 = none

# params (PARAM_FIELDS floats): the render settings the kernels read
(BLINN, LOCAL_VIEWER, ATT_AMBIENT, GLOBAL_AMBIENT, SHADING, TWO_SIDED, TANGENT_SPACE, PROVOKING,
 MISTAKES, TERMS, ONLY_LIGHT) = 0, 1, 2, 3, 6, 7, 8, 9, 10, 11, 16
PARAM_FIELDS = 17
FLAT, GOURAUD, PHONG = 0, 1, 2     # params[SHADING]
# params[TERMS:TERMS + 5]: weights of the terms summed into the colour (1 each for the image; a
# per-term image keeps one); params[ONLY_LIGHT]: -1 all lights, else only that one
EMISSION_TERM, GLOBAL_TERM, AMBIENT_TERM, DIFFUSE_TERM, SPECULAR_TERM = 0, 1, 2, 3, 4

# params[MISTAKES]: bits of the classic mistakes that the kernels make (the others are made in
# prepare.py, on the data); ../shared/spec/teaching.md
NO_RENORMALIZE, NO_SPECULAR_GUARD, UNCLAMPED_DIFFUSE, REFLECT_SIGN = 1, 2, 4, 8
UNNORMALIZED_HALF, CLAMP_AFTER_POW, NO_ATTENUATION, VIEWER_AT_ORIGIN, GL_VERTEX_CLAMP = 16, 32, 64, 128, 256

# a lit point's colour parts (LIT_FIELDS): untextured rgb (emission + specular) and textured rgb
# (global ambient + ambient + diffuse, which a diffuse map's texel multiplies)
LIT_FIELDS = 6

MAX_PIECES = 7         # a triangle clipped by 6 planes has at most 9 vertices: 7 fan triangles
CLIP_VERTICES = MAX_PIECES + 2
CHUNK = 1024           # items per task of the parallel loops over vertices, faces and triangles
_MAX_INT_EXPONENT = 4096   # whole exponents up to this are raised by repeated squaring

#: every kernel and helper: cached on disk; no Python error checks on division (NumPy's rules);
#: the GIL released, so that Python threads run the parallel ones side by side (threads.py)
kernel = njit(cache=True, error_model="numpy", nogil=True)


# ------------------------------------------------------------------------------------------------
# The structures between the stages
# ------------------------------------------------------------------------------------------------
class Geometry(NamedTuple):
    """Every object's vertices and faces, concatenated, in the lighting frame.

    p, n (V, 3) float64: positions and unit normals; tan (V, 4): unit tangent xyz and handedness w
    ((0, 0, 0, 1) without tangents); uv (V, 2); vert_obj, vert_mat (V,) int32: object, material row.
    faces (F, 3) int64 rows of the vertex arrays; face_obj, face_mat (F,) int32; face_front (F,)
    bool: counter-clockwise as seen by the camera ((0,) when nothing reads it: no culling, one-sided).
    """
    p: np.ndarray
    n: np.ndarray
    tan: np.ndarray
    uv: np.ndarray
    vert_obj: np.ndarray
    vert_mat: np.ndarray
    faces: np.ndarray
    face_obj: np.ndarray
    face_mat: np.ndarray
    face_front: np.ndarray


class Look(NamedTuple):
    """What lights the surfaces.  materials (M, MAT_FIELDS); lights (O, L, LIGHT_FIELDS): the lights
    in each object's lighting frame; views (O, 3): the eye (local viewer) or the unit v (infinite) in
    that frame; dist_scale (O,): frame length -> world length (attenuation uses world distances);
    params (PARAM_FIELDS,); tex_data (N, 3) float32 texels of every map, row-major from the top row;
    tex_info (K, 3) int64 [offset, width, height] per map."""
    materials: np.ndarray
    lights: np.ndarray
    views: np.ndarray
    dist_scale: np.ndarray
    params: np.ndarray
    tex_data: np.ndarray
    tex_info: np.ndarray


class Screen(NamedTuple):
    """Raster triangles after set-up.  sv (S, 4) float64 screen vertices: x, y in whole sub-pixels,
    window depth in [0, 1], 1 / w_clip (rows 0..V-1 are the input vertices, then CLIP_VERTICES rows
    per clipped face); tv (T, 3) int32: triangle t's rows of sv; face (T,) int32 the face it comes
    from (-1: an unused slot); clip_index (T,) int32: its row of clip_bary, -1 unclipped; clip_bary
    (C, 3, 3): row q = barycentrics of its vertex q w.r.t. the face's vertices."""
    sv: np.ndarray
    tv: np.ndarray
    face: np.ndarray
    clip_index: np.ndarray
    clip_bary: np.ndarray


class Bins(NamedTuple):
    """Per-tile triangle lists.  bounds (T, 4) int32 each triangle's inclusive pixel box x0, x1, y0,
    y1 (empty when x0 > x1); starts (tiles + 1,) int64; items (N,) int32: tile k's triangles are
    items[starts[k]:starts[k + 1]], in increasing order; tiles_x, tiles_y; order (W, n) int64: each
    worker's run of tiles (claim), -1 padded."""
    bounds: np.ndarray
    starts: np.ndarray
    items: np.ndarray
    tiles_x: int
    tiles_y: int
    order: np.ndarray


class Lit(NamedTuple):
    """Colours lit before the pixels (LIT_FIELDS columns): per face for flat (the texel already
    applied), per vertex for Gouraud; back: the back side's (two-sided), else the same array.
    Phong: arrays of no rows."""
    front: np.ndarray
    back: np.ndarray


class Target(NamedTuple):
    """Where render_tiles writes: color (H, W, 3) float32; face (H, W) int32 (-1: empty); background
    (3,); final: one sample per pixel, so colours are clamped and the background written, and face
    is not written; else raw sample colours and face ids for resolve."""
    color: np.ndarray
    face: np.ndarray
    background: np.ndarray
    final: bool


# ------------------------------------------------------------------------------------------------
# Work sharing: a worker takes its own run of items from the front, then the others' from the back
# ------------------------------------------------------------------------------------------------
@intrinsic
def _fetch_add(typingctx, counters, i):
    """Atomically counters[i] += 1 (int64, 1-d, C-contiguous); returns the old value."""
    sig = types.int64(counters, types.int64)

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        at = builder.gep(array.data, [args[1]])
        return builder.atomic_rmw("add", at, context.get_constant(types.int64, 1), "monotonic")
    return sig, codegen


@kernel
def claim(share, n):
    """The next item (0..n-1) for this worker, or -1 when all are taken.  share = (taken, w,
    workers): taken (3 * workers,) int64, zero before the loop (threads.run), w this worker's number.
    Each item is done once, whichever thread takes it, so results do not depend on the thread count,
    and a slow core only leaves more of its run to the others."""
    taken, w, workers = share
    for j in range(workers):
        r = (w + j) % workers
        lo, hi = r * n // workers, (r + 1) * n // workers
        if taken[r] < hi - lo and _fetch_add(taken, r) < hi - lo:
            if j == 0:
                return lo + _fetch_add(taken, workers + r)
            return hi - 1 - _fetch_add(taken, 2 * workers + r)
    return -1


@kernel
def claim_range(share, n, size):
    """The next run of `size` items of 0..n-1 for this worker, as (lo, hi); lo == hi when none."""
    c = claim(share, (n + size - 1) // size)
    if c < 0:
        return 0, 0
    return c * size, min(n, (c + 1) * size)


# ------------------------------------------------------------------------------------------------
# The vertex stage
# ------------------------------------------------------------------------------------------------
@kernel
def _affine(m, x, y, z):
    """The affine 4x4 m applied to the point (x, y, z): its first three rows."""
    return (m[0, 0] * x + m[0, 1] * y + m[0, 2] * z + m[0, 3], m[1, 0] * x + m[1, 1] * y + m[1, 2] * z + m[1, 3],
            m[2, 0] * x + m[2, 1] * y + m[2, 2] * z + m[2, 3])


@kernel
def _linear_unit(m, x, y, z):
    """normalize(m[:3, :3] @ (x, y, z)); a zero (or overflowing) vector gives zero."""
    a = m[0, 0] * x + m[0, 1] * y + m[0, 2] * z
    b = m[1, 0] * x + m[1, 1] * y + m[1, 2] * z
    c = m[2, 0] * x + m[2, 1] * y + m[2, 2] * z
    n = math.sqrt(a * a + b * b + c * c)
    if n > 0.0 and n < math.inf:
        return a / n, b / n, c / n
    return 0.0, 0.0, 0.0


@kernel
def transform_vertices(src, matrices, obj, offset, out, share):
    """One object's vertices into the frame's arrays at rows offset + i.

    src: (positions, normals (V, 3) object space, tangents (V, 4) or (0, 4), uvs (V, 2) or (0, 2),
    vmat (V,) or (1,) material rows); matrices (4, 4, 4): clip_from_object, frame_from_object,
    normals_to_frame (the inverse transpose, 3x3 in the corner), view_from_object.  Writes clip
    (., 4), geom.p, n, tan, uv, vert_obj, vert_mat, and view_p (., 3) view-space positions unless
    it has no rows; out = (clip, geom, view_p).  share: see claim.
    """
    clip, geom, view_p = out
    positions, normals, tangents, uvs, vmat = src
    cm, fm, nm, vm = matrices[0], matrices[1], matrices[2], matrices[3]
    has_t, has_uv = tangents.shape[0] > 0, uvs.shape[0] > 0
    lo, hi = claim_range(share, positions.shape[0], CHUNK)
    while lo < hi:
        for i in range(lo, hi):
            x, y, z = positions[i, 0], positions[i, 1], positions[i, 2]
            o = offset + i
            for r in range(4):
                clip[o, r] = cm[r, 0] * x + cm[r, 1] * y + cm[r, 2] * z + cm[r, 3]
            geom.p[o, 0], geom.p[o, 1], geom.p[o, 2] = _affine(fm, x, y, z)
            if view_p.shape[0] > 0:
                view_p[o, 0], view_p[o, 1], view_p[o, 2] = _affine(vm, x, y, z)
            geom.n[o, 0], geom.n[o, 1], geom.n[o, 2] = _linear_unit(nm, normals[i, 0], normals[i, 1], normals[i, 2])
            if has_t:
                geom.tan[o, 0], geom.tan[o, 1], geom.tan[o, 2] = _linear_unit(fm, tangents[i, 0], tangents[i, 1],
                                                                              tangents[i, 2])
                geom.tan[o, 3] = tangents[i, 3]
            else:
                geom.tan[o, 0], geom.tan[o, 1], geom.tan[o, 2], geom.tan[o, 3] = 0.0, 0.0, 0.0, 1.0
            geom.uv[o, 0], geom.uv[o, 1] = (uvs[i, 0], uvs[i, 1]) if has_uv else (0.0, 0.0)
            geom.vert_obj[o] = obj
            geom.vert_mat[o] = vmat[0] if vmat.shape[0] == 1 else vmat[i]
        lo, hi = claim_range(share, positions.shape[0], CHUNK)


@kernel
def prepare_faces(faces, fmat, obj, offsets, facing, geom, share):
    """One object's faces into geom at rows f_offset + f (offsets = (v_offset, f_offset)): faces +
    v_offset, face_obj, face_mat (fmat (F,), or (1,): one row for all), and face_front when it has
    rows: counter-clockwise as seen by the camera, from the view-space positions view_p (.., 3).
    In view space the camera sits at the origin (perspective) or looks along -Z (orthographic):
    front when ((p1 - p0) x (p2 - p0)) . (eye - p0) > 0.  facing = (perspective, view_p)."""
    perspective, view_p = facing
    v_offset, f_offset = offsets
    facing = geom.face_front.shape[0] > 0
    lo, hi = claim_range(share, faces.shape[0], CHUNK)
    while lo < hi:
        for f in range(lo, hi):
            i0, i1, i2 = faces[f, 0] + v_offset, faces[f, 1] + v_offset, faces[f, 2] + v_offset
            o = f_offset + f
            geom.faces[o, 0], geom.faces[o, 1], geom.faces[o, 2] = i0, i1, i2
            geom.face_obj[o] = obj
            geom.face_mat[o] = fmat[0] if fmat.shape[0] == 1 else fmat[f]
            if facing:
                ax, ay, az = view_p[i0, 0], view_p[i0, 1], view_p[i0, 2]
                e1x, e1y, e1z = view_p[i1, 0] - ax, view_p[i1, 1] - ay, view_p[i1, 2] - az
                e2x, e2y, e2z = view_p[i2, 0] - ax, view_p[i2, 1] - ay, view_p[i2, 2] - az
                nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
                geom.face_front[o] = (-(nx * ax + ny * ay + nz * az) > 0.0) if perspective else (nz > 0.0)
        lo, hi = claim_range(share, faces.shape[0], CHUNK)


# ------------------------------------------------------------------------------------------------
# Lighting: the contract's equations ("Lighting, exactly"), written once
# ------------------------------------------------------------------------------------------------
@kernel
def normalize3(x, y, z):
    """(x, y, z) / |(x, y, z)|; the zero vector stays zero."""
    n = math.sqrt(x * x + y * y + z * z)
    if n > 0.0:
        inv = 1.0 / n
        return x * inv, y * inv, z * inv
    return 0.0, 0.0, 0.0


@kernel
def dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel
def power(x, alpha):
    """x ** alpha for x >= 0 with 0 ** 0 = 1; by repeated squaring for small whole exponents."""
    if alpha == 0.0:
        return 1.0
    if x <= 0.0:
        return 0.0
    if alpha <= _MAX_INT_EXPONENT and alpha == math.floor(alpha):
        n = int(alpha)
        result = 1.0
        while n > 0:
            if n & 1:
                result *= x
            x *= x
            n >>= 1
        return result
    return x ** alpha


@kernel
def signed_power(x, alpha):
    """The mistake clamp-after-pow: x ** alpha for any x, the real power where one exists (a whole
    exponent keeps or flips the sign), 0 where none does."""
    if x >= 0.0:
        return power(x, alpha)
    if alpha != math.floor(alpha):
        return 0.0
    p = power(-x, alpha)
    return -p if int(alpha) % 2 == 1 else p


@kernel
def incident(light, p, dist_scale, mistakes):
    """Light arriving at p: (l unit towards the light, A = 1 / (a + b d + c d^2), spot factor).
    d is in world units: dist_scale turns the frame's lengths into world lengths."""
    if light[TYPE] == DIRECTIONAL:
        return (-light[DIR], -light[DIR + 1], -light[DIR + 2]), 1.0, 1.0
    dx, dy, dz = light[POS] - p[0], light[POS + 1] - p[1], light[POS + 2] - p[2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    inv = 1.0 / d if d > 0.0 else 0.0
    l = (dx * inv, dy * inv, dz * inv)
    a, b, c = light[ATT], light[ATT + 1], light[ATT + 2]
    att = 1.0
    if not (mistakes & NO_ATTENUATION) and not (a == 1.0 and b == 0.0 and c == 0.0):
        dw = d * dist_scale
        att = 1.0 / (a + b * dw + c * dw * dw)
    s = 1.0
    if light[TYPE] == SPOT:
        dot_sl = -(l[0] * light[DIR] + l[1] * light[DIR + 1] + l[2] * light[DIR + 2])
        s = 0.0 if dot_sl < light[COS_CUTOFF] else power(max(dot_sl, 0.0), light[SPOT_EXP])
    return l, att, s


@kernel
def specular_factor(n, l, v, dot_nl, alpha, blinn, mistakes):
    """S: max(r.v, 0) ** alpha (Phong, r = 2 (n.l) n - l) or max(n.h, 0) ** alpha (Blinn-Phong,
    h = normalize(l + v)); 0 where n.l <= 0."""
    if dot_nl <= 0.0 and not (mistakes & NO_SPECULAR_GUARD):
        return 0.0
    if blinn:
        hx, hy, hz = l[0] + v[0], l[1] + v[1], l[2] + v[2]
        if mistakes & UNNORMALIZED_HALF:
            hx, hy, hz = 0.5 * hx, 0.5 * hy, 0.5 * hz
        else:
            hx, hy, hz = normalize3(hx, hy, hz)
        base = n[0] * hx + n[1] * hy + n[2] * hz
    else:
        sign = -1.0 if mistakes & REFLECT_SIGN else 1.0
        rx, ry, rz = 2.0 * dot_nl * n[0] - l[0], 2.0 * dot_nl * n[1] - l[1], 2.0 * dot_nl * n[2] - l[2]
        base = sign * (rx * v[0] + ry * v[1] + rz * v[2])
    if mistakes & CLAMP_AFTER_POW:
        return max(signed_power(base, alpha), 0.0)
    return power(max(base, 0.0), alpha)


@kernel
def view_vector(p, view, local, mistakes):
    """v: towards the eye at ``view`` (local viewer) or the constant unit ``view`` (infinite)."""
    if local and mistakes & VIEWER_AT_ORIGIN:
        return normalize3(-p[0], -p[1], -p[2])
    if local:
        return normalize3(view[0] - p[0], view[1] - p[1], view[2] - p[2])
    return view[0], view[1], view[2]


@kernel
def shade_point(p, n, view, lights, mat, params, dist_scale):
    """The whole local illumination model at point p with unit normal n (3-tuples), lights (L,
    LIGHT_FIELDS) and view in the same frame as p and n.

    Returns the contract's terms, each rgb: (emission, k_a * global_ambient, sum of ambient_i,
    sum of diffuse_i, sum of specular_i), as one 15-tuple; params[ONLY_LIGHT] >= 0 sums one light.
    """
    mistakes = int(params[MISTAKES])
    v = view_vector(p, view, params[LOCAL_VIEWER] != 0.0, mistakes)
    blinn = params[BLINN] != 0.0
    att_amb = params[ATT_AMBIENT] != 0.0
    only = int(params[ONLY_LIGHT])
    alpha = mat[SHININESS]
    ar = ag = ab = dr = dg = db = sr = sg = sb = 0.0
    for i in range(lights.shape[0]):
        if only >= 0 and i != only:
            continue
        lt = lights[i]
        l, att, s = incident(lt, p, dist_scale, mistakes)
        dot_nl = dot3(n, l)
        fa = att * s if att_amb else 1.0
        fd = att * s * (dot_nl if mistakes & UNCLAMPED_DIFFUSE else max(dot_nl, 0.0))
        fs = att * s * specular_factor(n, l, v, dot_nl, alpha, blinn, mistakes)
        ar += lt[AMB] * fa
        ag += lt[AMB + 1] * fa
        ab += lt[AMB + 2] * fa
        dr += lt[DIF] * fd
        dg += lt[DIF + 1] * fd
        db += lt[DIF + 2] * fd
        sr += lt[SPE] * fs
        sg += lt[SPE + 1] * fs
        sb += lt[SPE + 2] * fs
    return (mat[KE], mat[KE + 1], mat[KE + 2], mat[KA] * params[GLOBAL_AMBIENT],
            mat[KA + 1] * params[GLOBAL_AMBIENT + 1], mat[KA + 2] * params[GLOBAL_AMBIENT + 2],
            mat[KA] * ar, mat[KA + 1] * ag, mat[KA + 2] * ab,
            mat[KD] * dr, mat[KD + 1] * dg, mat[KD + 2] * db,
            mat[KS] * sr, mat[KS + 1] * sg, mat[KS + 2] * sb)


@kernel
def lit_parts(terms, params):
    """shade_point's terms -> (untextured rgb, textured rgb) weighted by params[TERMS:]: the colour
    is untextured + t * textured, t the diffuse map's texel (1 without one)."""
    we, wg, wa = params[TERMS + EMISSION_TERM], params[TERMS + GLOBAL_TERM], params[TERMS + AMBIENT_TERM]
    wd, ws = params[TERMS + DIFFUSE_TERM], params[TERMS + SPECULAR_TERM]
    return (we * terms[0] + ws * terms[12], we * terms[1] + ws * terms[13], we * terms[2] + ws * terms[14],
            wg * terms[3] + wa * terms[6] + wd * terms[9], wg * terms[4] + wa * terms[7] + wd * terms[10],
            wg * terms[5] + wa * terms[8] + wd * terms[11])


# ------------------------------------------------------------------------------------------------
# Surfaces: textures, tangent frames, normal maps, tangent-space lighting
# ------------------------------------------------------------------------------------------------
@kernel
def sample_texture(look, tid, u, v):
    """Map tid at (u, v), bilinear between the four nearest texel centres, wrapping both ways;
    texel (i, j) (row 0 = the image's top row) is centred at ((i + 0.5) / W, 1 - (j + 0.5) / H)."""
    off, w, h = look.tex_info[tid, 0], look.tex_info[tid, 1], look.tex_info[tid, 2]
    x = u * w - 0.5
    y = (1.0 - v) * h - 0.5
    fx, fy = math.floor(x), math.floor(y)
    ax, ay = x - fx, y - fy
    i0, j0 = int(fx) % w, int(fy) % h
    i1, j1 = (i0 + 1) % w, (j0 + 1) % h
    t = look.tex_data
    k00, k01, k10, k11 = off + j0 * w + i0, off + j0 * w + i1, off + j1 * w + i0, off + j1 * w + i1
    w00, w01, w10, w11 = (1.0 - ax) * (1.0 - ay), ax * (1.0 - ay), (1.0 - ax) * ay, ax * ay
    return (w00 * t[k00, 0] + w01 * t[k01, 0] + w10 * t[k10, 0] + w11 * t[k11, 0],
            w00 * t[k00, 1] + w01 * t[k01, 1] + w10 * t[k10, 1] + w11 * t[k11, 1],
            w00 * t[k00, 2] + w01 * t[k01, 2] + w10 * t[k10, 2] + w11 * t[k11, 2])


@kernel
def texel_factor(look, mat, u, v):
    """The diffuse map's t at (u, v) (1, 1, 1 without one)."""
    tid = int(mat[DIFFUSE_MAP])
    if tid < 0:
        return 1.0, 1.0, 1.0
    return sample_texture(look, tid, u, v)


@kernel
def tangent_frame(n, t, w):
    """Orthonormal (T, B, N) from a normal and a tangent: N = normalize(n), T re-orthogonalized
    against N, B = w (N x T).  ok False where T vanishes (any perpendicular T is used then)."""
    nx, ny, nz = normalize3(n[0], n[1], n[2])
    d = nx * t[0] + ny * t[1] + nz * t[2]
    tx, ty, tz = normalize3(t[0] - d * nx, t[1] - d * ny, t[2] - d * nz)
    ok = tx != 0.0 or ty != 0.0 or tz != 0.0
    if not ok:
        if abs(nx) < 0.9:
            tx, ty, tz = normalize3(0.0, nz, -ny)          # N x X
        else:
            tx, ty, tz = normalize3(-nz, 0.0, nx)          # N x Y
        if tx == 0.0 and ty == 0.0 and tz == 0.0:
            tx = 1.0
    sgn = 1.0 if w >= 0.0 else -1.0
    b = (sgn * (ny * tz - nz * ty), sgn * (nz * tx - nx * tz), sgn * (nx * ty - ny * tx))
    return (tx, ty, tz), b, (nx, ny, nz), ok


@kernel
def _to_frame(tf, bf, nf, x, y, z):
    """(x, y, z) in the basis T, B, N: rows of the rotation into tangent space."""
    return (tf[0] * x + tf[1] * y + tf[2] * z, bf[0] * x + bf[1] * y + bf[2] * z,
            nf[0] * x + nf[1] * y + nf[2] * z)


@kernel
def surface_terms(pt, obj, mat, back, look, scratch):
    """Light a surface point: pt = (p, n, tangent xyz, w, uv), in the lighting frame (eye space
    when tangent space), n not necessarily unit; back: lit from behind (two-sided), which negates the
    (perturbed) normal.  scratch (L + 1, LIGHT_FIELDS) work space.  Returns shade_point's terms.
    A normal map (material NORMAL_MAP >= 0) perturbs n: normalize(n_t.x T + n_t.y B + n_t.z N) with
    n_t = normalize(2 t - 1); space = "tangent" carries lights and viewer into T, B, N."""
    p, n, t, w, uv = pt
    params = look.params
    tangent_space = params[TANGENT_SPACE] != 0.0
    nmap = int(mat[NORMAL_MAP])
    lights, view, dscale = look.lights[obj], look.views[obj], look.dist_scale[obj]
    if not tangent_space and nmap < 0:
        nx, ny, nz = n if int(params[MISTAKES]) & NO_RENORMALIZE else normalize3(n[0], n[1], n[2])
        if back:
            nx, ny, nz = -nx, -ny, -nz
        return shade_point(p, (nx, ny, nz), view, lights, mat, params, dscale)
    tf, bf, nf, t_ok = tangent_frame(n, t, w)
    q = (0.0, 0.0, 1.0)                                     # the shading normal in tangent space
    if nmap >= 0 and t_ok:
        r, g, b = sample_texture(look, nmap, uv[0], uv[1])
        qq = normalize3(2.0 * r - 1.0, 2.0 * g - 1.0, 2.0 * b - 1.0)
        if qq[0] != 0.0 or qq[1] != 0.0 or qq[2] != 0.0:
            q = qq
    if back:
        q = (-q[0], -q[1], -q[2])
    if not tangent_space:
        s = normalize3(q[0] * tf[0] + q[1] * bf[0] + q[2] * nf[0], q[0] * tf[1] + q[1] * bf[1] + q[2] * nf[1],
                       q[0] * tf[2] + q[1] * bf[2] + q[2] * nf[2])
        return shade_point(p, s, view, lights, mat, params, dscale)
    # tangent space: the point is the origin, the axes T, B, N
    L = lights.shape[0]
    for i in range(L):
        for c in range(LIGHT_FIELDS):
            scratch[i, c] = lights[i, c]
        scratch[i, POS], scratch[i, POS + 1], scratch[i, POS + 2] = _to_frame(
            tf, bf, nf, lights[i, POS] - p[0], lights[i, POS + 1] - p[1], lights[i, POS + 2] - p[2])
        scratch[i, DIR], scratch[i, DIR + 1], scratch[i, DIR + 2] = _to_frame(
            tf, bf, nf, lights[i, DIR], lights[i, DIR + 1], lights[i, DIR + 2])
    vt = scratch[L]
    if params[LOCAL_VIEWER] != 0.0:
        vt[0], vt[1], vt[2] = _to_frame(tf, bf, nf, view[0] - p[0], view[1] - p[1], view[2] - p[2])
    else:
        vt[0], vt[1], vt[2] = _to_frame(tf, bf, nf, view[0], view[1], view[2])
    return shade_point((0.0, 0.0, 0.0), q, vt, scratch[:L], mat, params, dscale)


# ------------------------------------------------------------------------------------------------
# Lit points: flat lights each face once, Gouraud each vertex
# ------------------------------------------------------------------------------------------------
@kernel
def face_point(geom, f, provoking):
    """Where flat shading lights face f: (p, n, tangent, w, uv) of its last vertex (provoking), or
    its centroid with the unit geometric normal (p1 - p0) x (p2 - p0), the summed tangent, the first
    vertex's w and the centroid's uv."""
    i0, i1, i2 = geom.faces[f, 0], geom.faces[f, 1], geom.faces[f, 2]
    p, tan, uv = geom.p, geom.tan, geom.uv
    if provoking:
        return ((p[i2, 0], p[i2, 1], p[i2, 2]), (geom.n[i2, 0], geom.n[i2, 1], geom.n[i2, 2]),
                (tan[i2, 0], tan[i2, 1], tan[i2, 2]), tan[i2, 3], (uv[i2, 0], uv[i2, 1]))
    e1 = (p[i1, 0] - p[i0, 0], p[i1, 1] - p[i0, 1], p[i1, 2] - p[i0, 2])
    e2 = (p[i2, 0] - p[i0, 0], p[i2, 1] - p[i0, 1], p[i2, 2] - p[i0, 2])
    return (((p[i0, 0] + p[i1, 0] + p[i2, 0]) / 3.0, (p[i0, 1] + p[i1, 1] + p[i2, 1]) / 3.0,
             (p[i0, 2] + p[i1, 2] + p[i2, 2]) / 3.0),
            normalize3(e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]),
            (tan[i0, 0] + tan[i1, 0] + tan[i2, 0], tan[i0, 1] + tan[i1, 1] + tan[i2, 1],
             tan[i0, 2] + tan[i1, 2] + tan[i2, 2]), tan[i0, 3],
            ((uv[i0, 0] + uv[i1, 0] + uv[i2, 0]) / 3.0, (uv[i0, 1] + uv[i1, 1] + uv[i2, 1]) / 3.0))


@kernel
def vertex_point(geom, i):
    """Vertex i as a surface point (p, n, tangent, w, uv)."""
    return ((geom.p[i, 0], geom.p[i, 1], geom.p[i, 2]), (geom.n[i, 0], geom.n[i, 1], geom.n[i, 2]),
            (geom.tan[i, 0], geom.tan[i, 1], geom.tan[i, 2]), geom.tan[i, 3], (geom.uv[i, 0], geom.uv[i, 1]))


@kernel
def _light_chunk(geom, look, lo, hi, back, out, scratch):
    """light_points' work for points lo..hi-1."""
    params = look.params
    per_face = params[SHADING] == FLAT
    two_sided = params[TWO_SIDED] != 0.0
    clamp = int(params[MISTAKES]) & GL_VERTEX_CLAMP
    for i in range(lo, hi):
        if per_face:
            pt = face_point(geom, i, params[PROVOKING] != 0.0)
            obj, mat = geom.face_obj[i], look.materials[geom.face_mat[i]]
            side = two_sided and not geom.face_front[i]
        else:
            pt = vertex_point(geom, i)
            obj, mat = geom.vert_obj[i], look.materials[geom.vert_mat[i]]
            side = back
        ur, ug, ub, xr, xg, xb = lit_parts(surface_terms(pt, obj, mat, side, look, scratch), params)
        if per_face:                 # the face's texel is known: bake it in
            tr, tg, tb = texel_factor(look, mat, pt[4][0], pt[4][1])
            ur, ug, ub, xr, xg, xb = ur + tr * xr, ug + tg * xg, ub + tb * xb, 0.0, 0.0, 0.0
        elif clamp:                  # the mistake gl-vertex-clamp: OpenGL's per-vertex clamp
            ur, ug, ub = min(max(ur + xr, 0.0), 1.0), min(max(ug + xg, 0.0), 1.0), min(max(ub + xb, 0.0), 1.0)
            xr = xg = xb = 0.0
        out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4], out[i, 5] = ur, ug, ub, xr, xg, xb


@kernel
def light_points(geom, look, back, out, share):
    """Flat: every face's colour (F, LIT_FIELDS), texel applied; Gouraud: every vertex's parts
    (V, LIT_FIELDS), lit from behind when back (the back side of two-sided lighting)."""
    n = geom.faces.shape[0] if look.params[SHADING] == FLAT else geom.p.shape[0]
    scratch = np.empty((look.lights.shape[1] + 1, LIGHT_FIELDS))
    lo, hi = claim_range(share, n, CHUNK)
    while lo < hi:
        _light_chunk(geom, look, lo, hi, back, out, scratch)
        lo, hi = claim_range(share, n, CHUNK)


# ------------------------------------------------------------------------------------------------
# Set-up: clip against near/far and the guard band, divide by w, snap to sub-pixels
# ------------------------------------------------------------------------------------------------
@kernel
def _guard(width, height):
    """The guard band in NDC units: GUARD_PIXELS on screen, and never inside the frame."""
    return max(GUARD_PIXELS / (0.5 * width), 1.0), max(GUARD_PIXELS / (0.5 * height), 1.0)


@kernel
def outcode(x, y, z, w, gx, gy):
    """Bits of the planes a clip-space point is outside of: near, far, then the guard band."""
    return ((z < -w) * 1 | (z > w) * 2 | (x > gx * w) * 4 | (x < -gx * w) * 8 | (y > gy * w) * 16
            | (y < -gy * w) * 32)


@kernel
def _plane_dist(k, q, gx, gy):
    """Signed distance of clip-space point q = (x, y, z, w) inside plane k of outcode."""
    x, y, z, w = q[0], q[1], q[2], q[3]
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


@kernel
def snap(x, y, z, w, width, height):
    """Perspective divide, viewport (row 0 at the top), snap to 1/SUBPIXEL pixel.
    Returns x, y in sub-pixels, window depth in [0, 1], 1 / w."""
    iw = 1.0 / w
    xn, yn, zn = x * iw, y * iw, z * iw
    return (np.floor((xn + 1.0) * 0.5 * width * SUBPIXEL + 0.5), np.floor((1.0 - yn) * 0.5 * height * SUBPIXEL + 0.5),
            min(max((zn + 1.0) * 0.5, 0.0), 1.0), iw)


@kernel
def snap_vertices(clip, size, code, sv, share):
    """Per vertex: code (V,) its outcode (0 = nothing to clip) and, where 0, sv (V, 4) its snap."""
    width, height = size
    gx, gy = _guard(width, height)
    lo, hi = claim_range(share, clip.shape[0], CHUNK)
    while lo < hi:
        for v in range(lo, hi):
            x, y, z, w = clip[v, 0], clip[v, 1], clip[v, 2], clip[v, 3]
            c = outcode(x, y, z, w, gx, gy)
            code[v] = c
            if c == 0:
                sv[v, 0], sv[v, 1], sv[v, 2], sv[v, 3] = snap(x, y, z, w, width, height)
        lo, hi = claim_range(share, clip.shape[0], CHUNK)


@kernel
def _clip_face(clip, corners, planes, size, screen, slots):
    """Clip the face with vertex rows `corners` against `planes` (outcode bits); its polygon's
    vertices go to rows slots[2].. of screen.sv, its fan to triangle slots slots[0].. (MAX_PIECES,
    unused ones face -1) and clip-barycentric rows slots[1]..  slots = (t, b, v, f)."""
    t0, b0, v0, f = slots
    width, height = size
    gx, gy = _guard(width, height)
    P = np.empty((12, 7))      # polygon: clip xyzw, then barycentrics w.r.t. the face
    Q = np.empty((12, 7))
    for k in range(3):
        for c in range(4):
            P[k, c] = clip[corners[k], c]
        for c in range(3):
            P[k, 4 + c] = 1.0 if c == k else 0.0
    n = 3
    for plane in range(6):
        if not (planes >> plane) & 1 or n < 3:
            continue
        m = 0
        for i in range(n):
            j = (i + 1) % n
            di, dj = _plane_dist(plane, P[i], gx, gy), _plane_dist(plane, P[j], gx, gy)
            if di >= 0.0:
                Q[m, :] = P[i, :]
                m += 1
            if (di >= 0.0) != (dj >= 0.0):
                s = di / (di - dj)
                for c in range(7):
                    Q[m, c] = P[i, c] + s * (P[j, c] - P[i, c])
                m += 1
        n = m
        P[:n, :] = Q[:n, :]
    pieces = max(n - 2, 0)
    sv = screen.sv
    for i in range(n if pieces > 0 else 0):
        sv[v0 + i, 0], sv[v0 + i, 1], sv[v0 + i, 2], sv[v0 + i, 3] = snap(P[i, 0], P[i, 1], P[i, 2], P[i, 3],
                                                                         width, height)
    for k in range(MAX_PIECES):
        t = t0 + k
        screen.face[t] = f if k < pieces else -1
        screen.clip_index[t] = b0 + k
        for q in range(3):
            i = 0 if q == 0 else k + q
            screen.tv[t, q] = v0 + i if k < pieces else 0
            for c in range(3):
                screen.clip_bary[b0 + k, q, c] = P[i, 4 + c] if k < pieces else 0.0


@kernel
def chunk_range(n, chunks, c):
    """Items [lo, hi) of chunk c of n items cut into `chunks` runs."""
    size = (n + chunks - 1) // chunks
    return min(n, c * size), min(n, (c + 1) * size)


@kernel
def count_slots(faces, draw, code, slots, share):
    """Raster slots of each chunk of the faces drawn (draw (D,) int64 rows of faces, increasing):
    0 outside, 1, or MAX_PIECES for a face to clip.  slots (chunks, 2): triangles and
    clip-barycentric rows of each chunk."""
    chunks = slots.shape[0]
    c = claim(share, chunks)
    while c >= 0:
        lo, hi = chunk_range(draw.shape[0], chunks, c)
        t = b = 0
        for d in range(lo, hi):
            f = draw[d]
            a0, a1, a2 = code[faces[f, 0]], code[faces[f, 1]], code[faces[f, 2]]
            if a0 & a1 & a2 == 0:
                t += 1 if a0 | a1 | a2 == 0 else MAX_PIECES
                b += 0 if a0 | a1 | a2 == 0 else MAX_PIECES
        slots[c, 0], slots[c, 1] = t, b
        c = claim(share, chunks)


@kernel
def emit_triangles(clip, faces, draw, code, size, firsts, screen, share):
    """Every drawn face's raster triangle(s), in face order: an unclipped face indexes its own
    vertices' rows of screen.sv; a clipped face takes MAX_PIECES slots and CLIP_VERTICES rows of its
    own.  firsts (chunks, 2): each chunk's first triangle slot and clip-barycentric row."""
    V = clip.shape[0]
    chunks = firsts.shape[0]
    c = claim(share, chunks)
    while c >= 0:
        lo, hi = chunk_range(draw.shape[0], chunks, c)
        t, b = firsts[c, 0], firsts[c, 1]
        for d in range(lo, hi):
            f = draw[d]
            i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
            k0, k1, k2 = code[i0], code[i1], code[i2]
            if k0 & k1 & k2 != 0:
                continue
            if k0 | k1 | k2 == 0:
                screen.tv[t, 0], screen.tv[t, 1], screen.tv[t, 2] = i0, i1, i2
                screen.face[t] = f
                screen.clip_index[t] = -1
                t += 1
            else:
                _clip_face(clip, (i0, i1, i2), k0 | k1 | k2, size, screen,
                           (t, b, V + b // MAX_PIECES * CLIP_VERTICES, f))
                t += MAX_PIECES
                b += MAX_PIECES
        c = claim(share, chunks)


# ------------------------------------------------------------------------------------------------
# Binning: which triangles meet which tile
# ------------------------------------------------------------------------------------------------
@kernel
def edge(ax, ay, bx, by, px, py):
    """Edge function of a -> b at p: > 0 on the inside of a positively oriented triangle (y down)."""
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@kernel
def is_top_left(ax, ay, bx, by):
    """Edge a -> b of a positively oriented triangle (screen y down) is a top or a left edge."""
    return (ay == by and bx > ax) or by < ay


@kernel
def pixel_box(screen, t, width, height):
    """Inclusive pixel range (x0, x1, y0, y1) whose centres may lie in triangle t (empty when
    x0 > x1 or y0 > y1; an unused slot is empty)."""
    if screen.face[t] < 0:
        return 1, 0, 1, 0
    sv, tv = screen.sv, screen.tv
    i0, i1, i2 = tv[t, 0], tv[t, 1], tv[t, 2]
    minx, maxx = min(sv[i0, 0], sv[i1, 0], sv[i2, 0]), max(sv[i0, 0], sv[i1, 0], sv[i2, 0])
    miny, maxy = min(sv[i0, 1], sv[i1, 1], sv[i2, 1]), max(sv[i0, 1], sv[i1, 1], sv[i2, 1])
    return (max(0, int(np.ceil((minx - HALF) / SUBPIXEL))), min(width - 1, int(np.floor((maxx - HALF) / SUBPIXEL))),
            max(0, int(np.ceil((miny - HALF) / SUBPIXEL))), min(height - 1, int(np.floor((maxy - HALF) / SUBPIXEL))))


@kernel
def count_bins(screen, size, tiles_x, bounds, counts, share):
    """bounds (T, 4) every triangle's pixel box; counts (chunks, tiles): how many triangles of each
    chunk of the triangles meet each tile."""
    width, height = size
    chunks = counts.shape[0]
    c = claim(share, chunks)
    while c >= 0:
        counts[c, :] = 0
        lo, hi = chunk_range(screen.face.shape[0], chunks, c)
        for t in range(lo, hi):
            x0, x1, y0, y1 = pixel_box(screen, t, width, height)
            bounds[t, 0], bounds[t, 1], bounds[t, 2], bounds[t, 3] = x0, x1, y0, y1
            if x0 <= x1 and y0 <= y1:
                for ty in range(y0 // TILE, y1 // TILE + 1):
                    for tx in range(x0 // TILE, x1 // TILE + 1):
                        counts[c, ty * tiles_x + tx] += 1
        c = claim(share, chunks)


@kernel
def fill_bins(bounds, tiles_x, offsets, items, share):
    """The tile lists: chunk c of the triangles writes its ones of tile k from offsets[c, k] on
    (offsets (chunks, tiles): tile-major, then chunk order, so each list is in triangle order)."""
    chunks = offsets.shape[0]
    c = claim(share, chunks)
    while c >= 0:
        lo, hi = chunk_range(bounds.shape[0], chunks, c)
        fill = offsets[c]
        for t in range(lo, hi):
            x0, x1, y0, y1 = bounds[t, 0], bounds[t, 1], bounds[t, 2], bounds[t, 3]
            if x0 <= x1 and y0 <= y1:
                for ty in range(y0 // TILE, y1 // TILE + 1):
                    for tx in range(x0 // TILE, x1 // TILE + 1):
                        k = ty * tiles_x + tx
                        items[fill[k]] = t
                        fill[k] += 1
        c = claim(share, chunks)


# ------------------------------------------------------------------------------------------------
# The tile rasterizer: exact integer edge functions, the top-left rule, nearest depth wins
# ------------------------------------------------------------------------------------------------
@kernel
def _span(wr, d, inv_d, m, lo, hi, x0):
    """Narrow the pixel run lo..hi of a row to where the edge w(x) = wr + (x - x0) d (a whole number
    for whole x) is inside, w > m; the float quotient is a first guess, the exact tests decide."""
    if d == 0.0:
        return (lo, hi) if wr > m else (hi + 1, hi)
    q = min(max((m - wr) * inv_d, -1e9), 1e9)
    if d > 0.0:                       # w grows with x: from the first x with w > m
        s = min(max(x0 + int(math.floor(q)) + 1, lo - 1), hi + 1)
        while s <= hi and wr + (s - x0) * d <= m:
            s += 1
        while s > lo and wr + (s - 1 - x0) * d > m:
            s -= 1
        return max(lo, s), hi
    e = min(max(x0 + int(math.ceil(q)) - 1, lo - 1), hi + 1)   # w falls with x: up to the last
    while e >= lo and wr + (e - x0) * d <= m:
        e -= 1
    while e < hi and wr + (e + 1 - x0) * d > m:
        e += 1
    return lo, min(hi, e)


@kernel
def raster_triangle(screen, t, box, rect, depth, tri):
    """Depth-test triangle t over the pixels of box (x0, x1, y0, y1, within the tile) into the
    tile's depth (TILE * TILE,) float64 and tri (TILE * TILE,) int32 buffers, row-major from the
    tile's corner (rect = (x_lo, y_lo)).  A pixel is covered when its centre is inside all three
    edges, or on a top or left one; it keeps the nearer depth, and at equal depth the earlier
    triangle (triangles come in increasing t, and the test is strict)."""
    sv, tv = screen.sv, screen.tv
    i0, i1, i2 = tv[t, 0], tv[t, 1], tv[t, 2]
    ax, ay, za = sv[i0, 0], sv[i0, 1], sv[i0, 2]
    bx, by, zb = sv[i1, 0], sv[i1, 1], sv[i1, 2]
    cx, cy, zc = sv[i2, 0], sv[i2, 1], sv[i2, 2]
    area = edge(ax, ay, bx, by, cx, cy)
    if area == 0.0:
        return
    if area < 0.0:                               # orient positively
        bx, by, cx, cy, zb, zc, area = cx, cy, bx, by, zc, zb, -area
    # inside: w > m, with m = -1 on a top-left edge (w is a whole number: w >= 0 there)
    m0 = -1.0 if is_top_left(bx, by, cx, cy) else 0.0       # edge b -> c, opposite a
    m1 = -1.0 if is_top_left(cx, cy, ax, ay) else 0.0       # edge c -> a, opposite b
    m2 = -1.0 if is_top_left(ax, ay, bx, by) else 0.0       # edge a -> b, opposite c
    inv_area = 1.0 / area
    d0, d1, d2 = (by - cy) * SUBPIXEL, (cy - ay) * SUBPIXEL, (ay - by) * SUBPIXEL    # per pixel in x
    e0, e1, e2 = (cx - bx) * SUBPIXEL, (ax - cx) * SUBPIXEL, (bx - ax) * SUBPIXEL    # per pixel in y
    i_d0 = 1.0 / d0 if d0 != 0.0 else 0.0
    i_d1 = 1.0 / d1 if d1 != 0.0 else 0.0
    i_d2 = 1.0 / d2 if d2 != 0.0 else 0.0
    x0, x1, y0, y1 = box
    x_lo, y_lo = rect
    px, py = x0 * SUBPIXEL + HALF, y0 * SUBPIXEL + HALF
    w0 = edge(bx, by, cx, cy, px, py)
    w1 = edge(cx, cy, ax, ay, px, py)
    w2 = edge(ax, ay, bx, by, px, py)
    tt = np.int32(t)
    for y in range(y0, y1 + 1):
        lo, hi = _span(w0, d0, i_d0, m0, x0, x1, x0)
        lo, hi = _span(w1, d1, i_d1, m1, lo, hi, x0)
        lo, hi = _span(w2, d2, i_d2, m2, lo, hi, x0)
        row = (y - y_lo) * TILE - x_lo
        for x in range(lo, hi + 1):
            k = row + x
            s = x - x0
            z = ((w0 + s * d0) * za + (w1 + s * d1) * zb + (w2 + s * d2) * zc) * inv_area
            if z < depth[k]:
                depth[k] = z
                tri[k] = tt
        w0 += e0
        w1 += e1
        w2 += e2


@kernel
def tile_rect(bins, k, width, height):
    """Pixel rectangle (x_lo, y_lo, x_hi, y_hi, inclusive) of tile k."""
    x_lo, y_lo = (k % bins.tiles_x) * TILE, (k // bins.tiles_x) * TILE
    return x_lo, y_lo, min(x_lo + TILE, width) - 1, min(y_lo + TILE, height) - 1


@kernel
def raster_tile(screen, bins, k, size, depth, tri):
    """Every triangle of tile k's list into its depth and tri buffers (reset first)."""
    x_lo, y_lo, x_hi, y_hi = tile_rect(bins, k, size[0], size[1])
    depth[:] = np.inf
    tri[:] = -1
    for it in range(bins.starts[k], bins.starts[k + 1]):
        t = bins.items[it]
        b = bins.bounds[t]
        box = (max(b[0], x_lo), min(b[1], x_hi), max(b[2], y_lo), min(b[3], y_hi))
        if box[0] <= box[1] and box[2] <= box[3]:
            raster_triangle(screen, t, box, (x_lo, y_lo), depth, tri)


# ------------------------------------------------------------------------------------------------
# Samples: the one pixel path of each shading mode
# ------------------------------------------------------------------------------------------------
@kernel
def bary_planes(screen, t):
    """Perspective-correct barycentrics of triangle t w.r.t. its *face's* vertices, as planes in a
    point's offset (u, v) = (px - ax, py - ay) from its first screen vertex (sub-pixels):
    b_j = (c_j + x_j u + y_j v) / (c + x u + y v).  Returns (ax, ay, c, x, y, c0, x0, y0, c1, x1,
    y1, c2, x2, y2).  The numerators are the edge functions times 1 / w of each vertex; a clipped
    triangle combines them by its clip_bary rows (which sum to 1, so the denominator stays)."""
    sv, tv = screen.sv, screen.tv
    i0, i1, i2 = tv[t, 0], tv[t, 1], tv[t, 2]
    ax, ay, bx, by, cx, cy = sv[i0, 0], sv[i0, 1], sv[i1, 0], sv[i1, 1], sv[i2, 0], sv[i2, 1]
    w0, w1, w2 = sv[i0, 3], sv[i1, 3], sv[i2, 3]
    c0 = edge(bx, by, cx, cy, ax, ay) * w0
    x0, y0 = (by - cy) * w0, (cx - bx) * w0
    x1, y1 = (cy - ay) * w1, (ax - cx) * w1
    x2, y2 = (ay - by) * w2, (bx - ax) * w2
    x, y = x0 + x1 + x2, y0 + y1 + y2
    k = screen.clip_index[t]
    if k >= 0:
        cb = screen.clip_bary[k]
        return (ax, ay, c0, x, y,
                c0 * cb[0, 0], x0 * cb[0, 0] + x1 * cb[1, 0] + x2 * cb[2, 0], y0 * cb[0, 0] + y1 * cb[1, 0] + y2 * cb[2, 0],
                c0 * cb[0, 1], x0 * cb[0, 1] + x1 * cb[1, 1] + x2 * cb[2, 1], y0 * cb[0, 1] + y1 * cb[1, 1] + y2 * cb[2, 1],
                c0 * cb[0, 2], x0 * cb[0, 2] + x1 * cb[1, 2] + x2 * cb[2, 2], y0 * cb[0, 2] + y1 * cb[1, 2] + y2 * cb[2, 2])
    return ax, ay, c0, x, y, c0, x0, y0, 0.0, x1, y1, 0.0, x2, y2


@kernel
def plane_bary(pl, px, py):
    """bary_planes pl at the point (px, py) in sub-pixels: (b0, b1, b2)."""
    u, v = px - pl[0], py - pl[1]
    r = 1.0 / (pl[2] + pl[3] * u + pl[4] * v)
    return (pl[5] + pl[6] * u + pl[7] * v) * r, (pl[8] + pl[9] * u + pl[10] * v) * r, (pl[11] + pl[12] * u + pl[13] * v) * r


@kernel
def _mix3(a, i0, i1, i2, b):
    """sum_j b_j a[i_j] of three rows of the (N, 3) array a."""
    return (b[0] * a[i0, 0] + b[1] * a[i1, 0] + b[2] * a[i2, 0], b[0] * a[i0, 1] + b[1] * a[i1, 1] + b[2] * a[i2, 1],
            b[0] * a[i0, 2] + b[1] * a[i1, 2] + b[2] * a[i2, 2])


@kernel
def sample_color(geom, look, lit, f, b, scratch):
    """The colour of a sample of face f with perspective-correct barycentrics b = (b0, b1, b2)
    w.r.t. its vertices: linear rgb, unclamped.

    flat: the face's lit colour.  Gouraud: its vertices' parts interpolated, the texel at the
    interpolated uv multiplying the textured part.  Phong: position, normal (renormalized unless the
    mistake no-renormalize), tangent and uv interpolated, lit here (surface_terms)."""
    params = look.params
    mode = params[SHADING]
    if mode == FLAT:
        c = lit.front
        return c[f, 0], c[f, 1], c[f, 2]
    i0, i1, i2 = geom.faces[f, 0], geom.faces[f, 1], geom.faces[f, 2]
    mat = look.materials[geom.face_mat[f]]
    back = params[TWO_SIDED] != 0.0 and not geom.face_front[f]
    uv = (0.0, 0.0)
    if mat[DIFFUSE_MAP] >= 0 or mat[NORMAL_MAP] >= 0:
        uv = (b[0] * geom.uv[i0, 0] + b[1] * geom.uv[i1, 0] + b[2] * geom.uv[i2, 0],
              b[0] * geom.uv[i0, 1] + b[1] * geom.uv[i1, 1] + b[2] * geom.uv[i2, 1])
    if mode == GOURAUD:
        c = lit.back if back else lit.front
        ur = b[0] * c[i0, 0] + b[1] * c[i1, 0] + b[2] * c[i2, 0]
        ug = b[0] * c[i0, 1] + b[1] * c[i1, 1] + b[2] * c[i2, 1]
        ub = b[0] * c[i0, 2] + b[1] * c[i1, 2] + b[2] * c[i2, 2]
        xr = b[0] * c[i0, 3] + b[1] * c[i1, 3] + b[2] * c[i2, 3]
        xg = b[0] * c[i0, 4] + b[1] * c[i1, 4] + b[2] * c[i2, 4]
        xb = b[0] * c[i0, 5] + b[1] * c[i1, 5] + b[2] * c[i2, 5]
    else:
        pt = (_mix3(geom.p, i0, i1, i2, b), _mix3(geom.n, i0, i1, i2, b), _mix3(geom.tan, i0, i1, i2, b),
              geom.tan[i0, 3], uv)
        terms = surface_terms(pt, geom.face_obj[f], mat, back, look, scratch)
        ur, ug, ub, xr, xg, xb = lit_parts(terms, params)
    tr, tg, tb = texel_factor(look, mat, uv[0], uv[1])
    return ur + tr * xr, ug + tg * xg, ub + tb * xb


# ------------------------------------------------------------------------------------------------
# Tiles: raster a tile, then colour its pixels while they are in cache
# ------------------------------------------------------------------------------------------------
@kernel
def _render_tile(k, frame, screen, bins, target, buffers):
    """Tile k into target; frame = (geom, look, lit); buffers = (depth, tri, scratch)."""
    geom, look, lit = frame
    depth, tri, scratch = buffers
    height, width = target.color.shape[0], target.color.shape[1]
    x_lo, y_lo, x_hi, y_hi = tile_rect(bins, k, width, height)
    bg = target.background
    if bins.starts[k] == bins.starts[k + 1]:
        tri[:] = -1
    else:
        raster_tile(screen, bins, k, (width, height), depth, tri)
    final = target.final
    last, pl = -1, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for y in range(y_lo, y_hi + 1):
        for x in range(x_lo, x_hi + 1):
            t = tri[(y - y_lo) * TILE + (x - x_lo)]
            if t < 0:
                if final:
                    target.color[y, x, 0], target.color[y, x, 1], target.color[y, x, 2] = bg[0], bg[1], bg[2]
                else:
                    target.face[y, x] = -1
                continue
            f = screen.face[t]
            if t != last:
                last, pl = t, bary_planes(screen, t)
            r, g, b = sample_color(geom, look, lit, f, plane_bary(pl, x * SUBPIXEL + HALF, y * SUBPIXEL + HALF),
                                   scratch)
            if final:
                r, g, b = min(max(r, 0.0), 1.0), min(max(g, 0.0), 1.0), min(max(b, 0.0), 1.0)
            else:
                target.face[y, x] = f
            target.color[y, x, 0], target.color[y, x, 1], target.color[y, x, 2] = r, g, b


@kernel
def render_tiles(frame, screen, bins, target, share):
    """Every tile: raster, then colour (frame = (geom, look, lit)), the tiles of bins.order shared
    by the workers (claim); each tile writes only its own pixels."""
    L = frame[1].lights.shape[1]
    buffers = (np.empty(TILE * TILE), np.empty(TILE * TILE, np.int32), np.empty((L + 1, LIGHT_FIELDS)))
    tiles = bins.order.reshape(-1)
    i = claim(share, tiles.shape[0])
    while i >= 0:
        if tiles[i] >= 0:
            _render_tile(tiles[i], frame, screen, bins, target, buffers)
        i = claim(share, tiles.shape[0])


@kernel
def raster_fragments(screen, bins, frags, share):
    """Fragments of the whole frame, frags = (face (H, W) int32 (-1 empty), bary (H, W, 3) float32
    w.r.t. the face's vertices, depth (H, W) float32 (1 where empty))."""
    face, bary, depth = frags
    height, width = face.shape
    tiles = bins.order.reshape(-1)
    zb, tri = np.empty(TILE * TILE), np.empty(TILE * TILE, np.int32)
    i = claim(share, tiles.shape[0])
    while i >= 0:
        k = tiles[i]
        i = claim(share, tiles.shape[0])
        if k < 0:
            continue
        raster_tile(screen, bins, k, (width, height), zb, tri)
        x_lo, y_lo, x_hi, y_hi = tile_rect(bins, k, width, height)
        for y in range(y_lo, y_hi + 1):
            for x in range(x_lo, x_hi + 1):
                j = (y - y_lo) * TILE + (x - x_lo)
                t = tri[j]
                face[y, x] = screen.face[t] if t >= 0 else -1
                b = plane_bary(bary_planes(screen, t), x * SUBPIXEL + HALF, y * SUBPIXEL + HALF) if t >= 0 \
                    else (0.0, 0.0, 0.0)
                bary[y, x, 0], bary[y, x, 1], bary[y, x, 2] = b
                depth[y, x] = zb[j] if t >= 0 else 1.0


@kernel
def shade_fragments(frame, frags, out, share):
    """sample_color at every covered sample of frags = (face, bary) (Fragments) into out (H, W, 3)."""
    geom, look, lit = frame
    face, bary = frags
    H, W = face.shape
    scratch = np.empty((look.lights.shape[1] + 1, LIGHT_FIELDS))
    lo, hi = claim_range(share, H, 4)
    while lo < hi:
        for y in range(lo, hi):
            for x in range(W):
                f = face[y, x]
                if f >= 0:
                    b = (np.float64(bary[y, x, 0]), np.float64(bary[y, x, 1]), np.float64(bary[y, x, 2]))
                    out[y, x, 0], out[y, x, 1], out[y, x, 2] = sample_color(geom, look, lit, f, b, scratch)
        lo, hi = claim_range(share, H, 4)


@kernel
def resolve(color, face, background, samples, out, share):
    """Box-filter samples x samples blocks of color (H s, W s, 3) into out (H, W, 3); each sample,
    the background (where face < 0) too, clamped to [0, 1] first."""
    H, W = out.shape[0], out.shape[1]
    inv = 1.0 / (samples * samples)
    bg = (min(max(background[0], 0.0), 1.0), min(max(background[1], 0.0), 1.0), min(max(background[2], 0.0), 1.0))
    lo, hi = claim_range(share, H, 4)
    while lo < hi:
        for y in range(lo, hi):
            for x in range(W):
                a0 = a1 = a2 = 0.0
                for j in range(samples):
                    for i in range(samples):
                        yy, xx = y * samples + j, x * samples + i
                        if face[yy, xx] < 0:
                            a0, a1, a2 = a0 + bg[0], a1 + bg[1], a2 + bg[2]
                        else:
                            a0 += min(max(color[yy, xx, 0], 0.0), 1.0)
                            a1 += min(max(color[yy, xx, 1], 0.0), 1.0)
                            a2 += min(max(color[yy, xx, 2], 0.0), 1.0)
                out[y, x, 0], out[y, x, 1], out[y, x, 2] = a0 * inv, a1 * inv, a2 * inv
        lo, hi = claim_range(share, H, 4)
