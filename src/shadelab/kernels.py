"""The CPU engine: every Numba kernel of shadelab, in one module, top to bottom.

    vertex stage   transform_vertices, prepare_faces    object -> lighting frame and clip space
    lighting       shade_points                         the contract's equations, once, for points:
                                                        normal maps, tangent space, two-sided
    lit points     light_points                         flat: per face; Gouraud: per vertex
    set-up         snap_vertices, count_slots,          clip (near/far, guard band), divide, snap
                   emit_triangles
    binning        count_bins, fill_bins                per-tile lists, in triangle order
    tile raster    raster_tile                          exact edge functions, top-left rule, depth
    tile samples   tile_samples                         covered pixels as samples, barycentrics
    samples        color_samples                        the one pixel path of each shading mode
    tiles          render_tiles                         raster a tile, then colour its pixels
    resolve        resolve                              clamp each sample, box filter

Why one module: Numba's cache keys a compiled kernel on the source file it is defined in, not on
the files of the functions and constants it compiles in.  With every kernel, and everything they
compile in, in this file (it imports nothing from shadelab), editing any of it invalidates the
cache; tests/test_kernel_cache.py checks both halves of that.

Data travels in a few named tuples of arrays (Geometry, Look, Screen, Bins, Target): Numba
types a NamedTuple by its fields.  A kernel takes them apart once per call (per tile, per
chunk): a field read inside a pixel loop would cost a reference count at every pixel, so the
per-pixel functions take arrays.  The shading mode, the lighting model, the classic mistakes and
the terms summed into the colour are numbers in ``look.params``, not different kernels: one
compile covers every combination.

Frames: positions, normals and lights are in the lighting frame (object, world or eye space; for
space = "tangent", eye space, with tangent space entered per point in shade_points).  Screen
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
SPAN_PIXELS = 16       # rows of triangles wider than this are cut to their inside run first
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

# packed rows of the vertices (vtx, VTX_FIELDS float64) and of the faces (fc, FC_FIELDS int64)
VP, VN, VT, VW, VUV = 0, 3, 6, 9, 10   # position xyz, unit normal xyz, unit tangent xyz, handedness w, uv
VTX_FIELDS = 12
I0, I1, I2, FOBJ, FMAT, FFRONT = 0, 1, 2, 3, 4, 5   # vertex rows, object, material row, 1 = front
FC_FIELDS = 6
# objs (O, OBJ_FIELDS float64): per object, the viewer in its lighting frame (the eye for a local
# viewer, else the unit v) and the scale from frame lengths to world lengths (attenuation)
OV, OSCALE = 0, 3
OBJ_FIELDS = 4

# lit (N, sides, LIT_FIELDS): the colours lit before the pixels, per face for flat (the texel
# applied) or per vertex for Gouraud, side 1 the back of two-sided lighting; each the untextured rgb
# (emission + specular) and the textured rgb (global ambient + ambient + diffuse, which a diffuse
# map's texel multiplies).  Phong: no rows.
LIT_FIELDS = 6

# per-term images (../shared/spec/teaching.md): a wide `out` of shade_points (and a wide `lit`,
# color_samples' out) carries, after its first LIT_FIELDS columns, TERM columns (rgb each): TERM_E
# emission k_e, TERM_G k_a global ambient, TERM_A, TERM_D, TERM_S the ambient, diffuse and specular
# summed over the lights, then per light i at TERM_LIGHTS + 3 i its textured part ambient_i +
# diffuse_i, then the unit shading normal (in the lighting frame; eye space for tangent space):
# term_columns(L) in all, what Target.terms keeps; then each light's untextured part specular_i
# (term_columns(L) + 3 i): wide_columns(L) in all.  Where the material has a diffuse map,
# texture_terms applies its texel to the textured ones and folds each light's parts into its
# TERM_LIGHTS column (= light<i>); without one shade_points writes them folded.  A plain render's
# are LIT_FIELDS wide: no terms are written.
TERM_E, TERM_G, TERM_A, TERM_D, TERM_S, TERM_LIGHTS = 0, 3, 6, 9, 12, 15


def term_columns(n_lights: int) -> int:
    """How many TERM columns Target.terms has for n_lights lights (Python only)."""
    return TERM_LIGHTS + 3 * n_lights + 3


def wide_columns(n_lights: int) -> int:
    """How many TERM columns a wide out or lit has (the untextured parts too; Python only)."""
    return TERM_LIGHTS + 6 * n_lights + 3


# the probe's columns, after the wide terms (an out wider still; ../shared/spec/teaching.md "The probe"):
# per point PR_P the point, PR_N the shading normal, PR_V v, all in the frame the lighting was
# evaluated in (tangent space: T, B, N, the point at its origin), PR_TBN that frame's axes T, B, N
# in the lighting frame (rows; the identity but in tangent space); then per light at PR_LIGHTS +
# PR_PER_LIGHT i: PL_L l, PL_D d (world units, 0 directional), PL_A A, PL_SPOT the spot factor,
# PL_R r, PL_H h, PL_NL n.l, PL_RV r.v, PL_NH n.h, PL_AMB, PL_DIF, PL_SPE its three terms (rgb;
# texture_terms applies the texel to the first two)
PR_P, PR_N, PR_V, PR_TBN, PR_LIGHTS, PR_PER_LIGHT = 0, 3, 6, 9, 18, 24
PL_L, PL_D, PL_A, PL_SPOT, PL_R, PL_H, PL_NL, PL_RV, PL_NH = 0, 3, 4, 5, 6, 9, 12, 13, 14
PL_AMB, PL_DIF, PL_SPE = 15, 18, 21


def probe_columns(n_lights: int) -> int:
    """How many probe columns (PR_P...) follow the wide terms (Python only)."""
    return PR_LIGHTS + PR_PER_LIGHT * n_lights

MAX_PIECES = 7         # a triangle clipped by 6 planes has at most 9 vertices: 7 fan triangles
CLIP_VERTICES = MAX_PIECES + 2
CHUNK = 1024           # items per task of the parallel loops over vertices, faces and triangles
_MAX_INT_EXPONENT = 4096   # whole exponents up to this are raised by repeated squaring

#: every kernel and helper: cached on disk; no Python error checks on division (NumPy's rules);
#: the GIL released, so that Python threads run the parallel ones side by side (threads.py)
kernel = njit(cache=True, error_model="numpy", nogil=True)
#: small helpers inlined at Numba's level: those of scalars only, and a few branch-free ones that
#: read arrays.  An inlined function's array arguments become variables of its caller, which Numba
#: reference-counts at every call where its pruning cannot pair them (an atomic operation and a call
#: per array, at every pixel); a plain function borrows them.  For the same reason the per-pixel and
#: per-point functions take arrays, not the structures, whose field reads are counted too.
#: Also inlined: render_tiles' steps per tile and per batch (_render_tile, _flush), a call site
#: each.  Every kernel called as a function is a library that its caller links in whole and
#: optimizes and emits again, so each level above the pixel code would re-compile all of it
#: (about 10 s of the first compile); per tile, the reference counts cost nothing that shows.
inlined = njit(cache=True, error_model="numpy", nogil=True, inline="always")


@inlined
def wide_columns_at(L):
    """Where a wide out's columns start for L lights (column indices, LIT_FIELDS included): (the
    shading normal's, the probe's first).  Each light's untextured part follows the normal."""
    return LIT_FIELDS + TERM_LIGHTS + 3 * L, LIT_FIELDS + TERM_LIGHTS + 6 * L + 3


# ------------------------------------------------------------------------------------------------
# The structures between the stages
# ------------------------------------------------------------------------------------------------
class Geometry(NamedTuple):
    """Every object's vertices and faces, concatenated, in the lighting frame.

    vtx (V, VTX_FIELDS) float64: per vertex its position, unit normal, unit tangent and handedness
    w ((0, 0, 0, 1) without tangents) and uv (columns VP, VN, VT, VW, VUV); vert_obj, vert_mat (V,)
    int32: its object and material row.  fc (F, FC_FIELDS) int32: per face its three rows of vtx,
    its object and material row, and FFRONT 1 when it is counter-clockwise as seen by the camera
    (computed only when culling or two-sided lighting asks; else 1).
    """
    vtx: np.ndarray
    vert_obj: np.ndarray
    vert_mat: np.ndarray
    fc: np.ndarray


class Look(NamedTuple):
    """What lights the surfaces.  materials (M, MAT_FIELDS); lights (O, L, LIGHT_FIELDS): the lights
    in each object's lighting frame; objs (O, OBJ_FIELDS): each object's viewer and distance scale;
    params (PARAM_FIELDS,); tex_data (N, 3) float32 texels of every map, row-major from the top row;
    tex_info (K, 3) int64 [offset, width, height] per map."""
    materials: np.ndarray
    lights: np.ndarray
    objs: np.ndarray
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


class Target(NamedTuple):
    """Where render_tiles writes: color (H, W, 3) float32; face (H, W) int32 (-1: empty), both
    C-contiguous (written through flat views, pixel y W + x); background
    (3,); final: one sample per pixel, so colours are clamped and the background written, and face
    is not written; else raw sample colours and face ids for resolve.  terms (H * W,
    term_columns(L)) float32, row y W + x: every covered sample's terms (TERM_E...), unclamped, 0
    where uncovered; (1, 0) for none."""
    color: np.ndarray
    face: np.ndarray
    background: np.ndarray
    final: bool
    terms: np.ndarray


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
    normals_to_frame (the inverse transpose, 3x3 in the corner), view_from_object.  out = (clip
    (., 4), geom, view_p (., 3) view-space positions, or no rows).  share: see claim.
    """
    clip, geom, view_p = out
    vtx, vert_obj, vert_mat = geom.vtx, geom.vert_obj, geom.vert_mat
    positions, normals, tangents, uvs, vmat = src
    cm, fm, nm, vm = matrices[0], matrices[1], matrices[2], matrices[3]
    has_t, has_uv, has_view = tangents.shape[0] > 0, uvs.shape[0] > 0, view_p.shape[0] > 0
    lo, hi = claim_range(share, positions.shape[0], CHUNK)
    while lo < hi:
        for i in range(lo, hi):
            x, y, z = positions[i, 0], positions[i, 1], positions[i, 2]
            o = offset + i
            for r in range(4):
                clip[o, r] = cm[r, 0] * x + cm[r, 1] * y + cm[r, 2] * z + cm[r, 3]
            vtx[o, VP], vtx[o, VP + 1], vtx[o, VP + 2] = _affine(fm, x, y, z)
            if has_view:
                view_p[o, 0], view_p[o, 1], view_p[o, 2] = _affine(vm, x, y, z)
            vtx[o, VN], vtx[o, VN + 1], vtx[o, VN + 2] = _linear_unit(nm, normals[i, 0], normals[i, 1], normals[i, 2])
            if has_t:
                vtx[o, VT], vtx[o, VT + 1], vtx[o, VT + 2] = _linear_unit(fm, tangents[i, 0], tangents[i, 1],
                                                                          tangents[i, 2])
                vtx[o, VW] = tangents[i, 3]
            else:
                vtx[o, VT], vtx[o, VT + 1], vtx[o, VT + 2], vtx[o, VW] = 0.0, 0.0, 0.0, 1.0
            vtx[o, VUV], vtx[o, VUV + 1] = (uvs[i, 0], uvs[i, 1]) if has_uv else (0.0, 0.0)
            vert_obj[o] = obj
            vert_mat[o] = vmat[0] if vmat.shape[0] == 1 else vmat[i]
        lo, hi = claim_range(share, positions.shape[0], CHUNK)


@kernel
def prepare_faces(faces, fmat, obj, offsets, facing, geom, share):
    """One object's faces into geom.fc at rows f_offset + f (offsets = (v_offset, f_offset)): faces
    + v_offset, the object, the material row (fmat (F,), or (1,): one row for all) and FFRONT.
    facing = (test, perspective, view_p (., 3) view-space positions, or no rows when the lighting
    frame is view space: then geom.vtx's positions are): with test, FFRONT is 1 when the face is
    counter-clockwise as seen by the camera, which sits at the origin (perspective) or looks along -Z
    (orthographic): ((p1 - p0) x (p2 - p0)) . (eye - p0) > 0; else 1."""
    test, perspective, view_p = facing
    fc = geom.fc
    pos, c = (view_p, 0) if view_p.shape[0] > 0 else (geom.vtx, VP)
    v_offset, f_offset = offsets
    lo, hi = claim_range(share, faces.shape[0], CHUNK)
    while lo < hi:
        for f in range(lo, hi):
            i0, i1, i2 = faces[f, 0] + v_offset, faces[f, 1] + v_offset, faces[f, 2] + v_offset
            o = f_offset + f
            fc[o, I0], fc[o, I1], fc[o, I2] = i0, i1, i2
            fc[o, FOBJ] = obj
            fc[o, FMAT] = fmat[0] if fmat.shape[0] == 1 else fmat[f]
            front = True
            if test:
                ax, ay, az = pos[i0, c], pos[i0, c + 1], pos[i0, c + 2]
                e1x, e1y, e1z = pos[i1, c] - ax, pos[i1, c + 1] - ay, pos[i1, c + 2] - az
                e2x, e2y, e2z = pos[i2, c] - ax, pos[i2, c + 1] - ay, pos[i2, c + 2] - az
                nx, ny, nz = e1y * e2z - e1z * e2y, e1z * e2x - e1x * e2z, e1x * e2y - e1y * e2x
                front = (-(nx * ax + ny * ay + nz * az) > 0.0) if perspective else (nz > 0.0)
            fc[o, FFRONT] = 1 if front else 0
        lo, hi = claim_range(share, faces.shape[0], CHUNK)


# ------------------------------------------------------------------------------------------------
# Lighting: the contract's equations ("Lighting, exactly"), written once
# ------------------------------------------------------------------------------------------------
@inlined
def normalize3(x, y, z):
    """(x, y, z) / |(x, y, z)|; the zero vector stays zero."""
    n = math.sqrt(x * x + y * y + z * z)
    if n > 0.0:
        inv = 1.0 / n
        return x * inv, y * inv, z * inv
    return 0.0, 0.0, 0.0


@inlined
def incident(kind, pos, dirn, falloff, p, dist_scale, mistakes):
    """Light arriving at p from a light of type `kind` at pos, travelling along the unit dirn,
    falloff = (a, b, c): (l unit towards the light, A = 1 / (a + b d + c d^2), the spot's cosine
    -l.dirn (1 for the other types; spot_factor turns it into the factor), d).  d is in world
    units (0 for a directional light): dist_scale turns the frame's lengths into world's.  No
    branch but on the light type and the settings, which a batch shares (its loops vectorize)."""
    if kind == DIRECTIONAL:
        return (-dirn[0], -dirn[1], -dirn[2]), 1.0, 1.0, 0.0
    dx, dy, dz = pos[0] - p[0], pos[1] - p[1], pos[2] - p[2]
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    inv = 1.0 / d if d > 0.0 else 0.0
    l = (dx * inv, dy * inv, dz * inv)
    a, b, c = falloff
    dw = d * dist_scale
    plain = (mistakes & NO_ATTENUATION) != 0 or (a == 1.0 and b == 0.0 and c == 0.0)
    att = 1.0 if plain else 1.0 / (a + b * dw + c * dw * dw)
    cos_axis = -(l[0] * dirn[0] + l[1] * dirn[1] + l[2] * dirn[2]) if kind == SPOT else 1.0
    return l, att, cos_axis, dw


@inlined
def reflect(n, l, dot_nl, mistakes):
    """r = 2 (n.l) n - l; the mistake reflect-sign: -r (GLSL's reflect(l, n))."""
    sign = -1.0 if mistakes & REFLECT_SIGN else 1.0
    return (sign * (2.0 * dot_nl * n[0] - l[0]), sign * (2.0 * dot_nl * n[1] - l[1]),
            sign * (2.0 * dot_nl * n[2] - l[2]))


@inlined
def half(l, v, mistakes):
    """h = normalize(l + v); the mistake unnormalized-half: (l + v) / 2."""
    hx, hy, hz = l[0] + v[0], l[1] + v[1], l[2] + v[2]
    if mistakes & UNNORMALIZED_HALF:
        return 0.5 * hx, 0.5 * hy, 0.5 * hz
    return normalize3(hx, hy, hz)


@inlined
def specular_base(n, l, v, dot_nl, blinn, mistakes):
    """What the specular exponent raises: r.v (Phong, r = 2 (n.l) n - l) or n.h (Blinn-Phong, h =
    normalize(l + v)), clamped at 0 (not with the mistake clamp-after-pow, which clamps after)."""
    h = half(l, v, mistakes)
    r = reflect(n, l, dot_nl, mistakes)
    base = (n[0] * h[0] + n[1] * h[1] + n[2] * h[2]) if blinn else (r[0] * v[0] + r[1] * v[1] + r[2] * v[2])
    return base if mistakes & CLAMP_AFTER_POW else max(base, 0.0)


@inlined
def specular_factor(base_power, dot_nl, mistakes):
    """S from the raised base (power_rows of specular_base): max(it, 0), and 0 where n.l <= 0 (not
    with the mistake no-specular-guard)."""
    if dot_nl <= 0.0 and not (mistakes & NO_SPECULAR_GUARD):
        return 0.0
    return max(base_power, 0.0)


@inlined
def spot_factor(cos_axis, powered, cos_cutoff):
    """The spot factor: max(-l.dirn, 0) ** spot_exponent (powered, by power_rows) inside the cone
    cos_axis >= cos_cutoff, else 0 (1 for the other light types: cos_axis 1, cos_cutoff -2)."""
    return 0.0 if cos_axis < cos_cutoff else powered


@kernel
def sample_texture(t, info, tid, u, v):
    """Map tid at (u, v), bilinear between the four nearest texel centres, wrapping both ways; t,
    info: Look.tex_data, tex_info.  Texel (i, j) (row 0 = the image's top row) is centred at
    ((i + 0.5) / W, 1 - (j + 0.5) / H)."""
    off, w, h = info[tid, 0], info[tid, 1], info[tid, 2]
    x = u * w - 0.5
    y = (1.0 - v) * h - 0.5
    fx, fy = math.floor(x), math.floor(y)
    ax, ay = x - fx, y - fy
    i0, j0 = int(fx) % w, int(fy) % h
    i1, j1 = (i0 + 1) % w, (j0 + 1) % h
    k00, k01, k10, k11 = off + j0 * w + i0, off + j0 * w + i1, off + j1 * w + i0, off + j1 * w + i1
    w00, w01, w10, w11 = (1.0 - ax) * (1.0 - ay), ax * (1.0 - ay), (1.0 - ax) * ay, ax * ay
    return (w00 * t[k00, 0] + w01 * t[k01, 0] + w10 * t[k10, 0] + w11 * t[k11, 0],
            w00 * t[k00, 1] + w01 * t[k01, 1] + w10 * t[k10, 1] + w11 * t[k11, 1],
            w00 * t[k00, 2] + w01 * t[k01, 2] + w10 * t[k10, 2] + w11 * t[k11, 2])


@kernel
def texel_factor(mats, mat, tex_data, tex_info, u, v):
    """Material row mat's diffuse map's factor at (u, v) (1, 1, 1 without one).  (The texture
    arrays apart, not as a tuple: a tuple's arrays are reference-counted at each call, an atomic
    operation on arrays that every thread shares, which was a fifth of a Phong frame.)"""
    tid = int(mats[mat, DIFFUSE_MAP])
    if tid < 0:
        return 1.0, 1.0, 1.0
    return sample_texture(tex_data, tex_info, tid, u, v)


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


@inlined
def to_frame(tbn, x, y, z):
    """(x, y, z) in the basis tbn = (T, B, N): the rotation into tangent space."""
    tf, bf, nf = tbn
    return (tf[0] * x + tf[1] * y + tf[2] * z, bf[0] * x + bf[1] * y + bf[2] * z,
            nf[0] * x + nf[1] * y + nf[2] * z)


@inlined
def from_frame(tbn, q):
    """The vector of components q in the basis tbn = (T, B, N): q.x T + q.y B + q.z N (to_frame's
    inverse, the rotation out of tangent space)."""
    tf, bf, nf = tbn
    return (q[0] * tf[0] + q[1] * bf[0] + q[2] * nf[0], q[0] * tf[1] + q[1] * bf[1] + q[2] * nf[1],
            q[0] * tf[2] + q[1] * bf[2] + q[2] * nf[2])


# points lit together (shade_points): pts, a flat float64 buffer (point_rows) of POINT_ROWS rows of
# ROW values, holds up to BATCH points, a point per column (its rows: position, normal (any length),
# tangent xyz and handedness w, uv, object, material row, 1 = lit from behind (two-sided)), then
# shade_points' work rows: the shading normal WS, v WV, the tangent frame's T, B, N WTBN (tangent
# space only), and per light l WL, A WATT, the spot's cosine WCOS and factor WSPOT, d WDIST, n.l
# WNL, the specular base then factor WSPEC, the ambient and diffuse factors WFA, WFD; the sums over
# the lights WACC (ambient, diffuse, specular rgb); power_rows' WBASE, WSIGN.  Value j of row r is
# pts[_at(r, j)].  Rows, not columns, and a row length known when compiling: each step is a loop
# over the points that LLVM vectorizes, as it can tell the rows apart.
PP, PN, PT, PW, PUV, POBJ, PMAT, PBACK = 0, 3, 6, 9, 10, 12, 13, 14
WS, WV, WTBN, WL, WATT, WCOS, WSPOT, WDIST, WNL, WSPEC, WFA, WFD, WACC, WBASE, WSIGN = (
    15, 18, 21, 30, 33, 34, 35, 36, 37, 38, 39, 40, 41, 50, 51)
POINT_ROWS = 52
BATCH = 512            # points per shade_points call (about 216 KB of rows: they stay in a core's L2;
                       # each call reference-counts its arrays: 512 made Phong 3-6 % faster than 128)
ROW = BATCH + 8        # (8 more: rows that start at the same place in a 4 KiB page share few cache sets)


@kernel
def point_rows():
    """Room for BATCH points and shade_points' work (see above), zeroed."""
    return np.zeros(POINT_ROWS * ROW)


def point_view(pts: np.ndarray) -> np.ndarray:
    """pts as (POINT_ROWS, ROW) rows (Python only: tests, probes)."""
    return pts.reshape(POINT_ROWS, ROW)


@inlined
def _at(row, j):
    """Where value j of row `row` is in a point_rows buffer (unsigned: no negative-index tests)."""
    return np.uint64(row * ROW) + np.uint64(j)


@inlined
def _vec3(a, c):
    """a[c], a[c + 1], a[c + 2] of a 1-d array: a 3-vector."""
    return a[c], a[c + 1], a[c + 2]


@inlined
def _row3(a, i, c):
    """a[i, c], a[i, c + 1], a[i, c + 2]: a 3-vector in a row of a 2-d array."""
    return a[i, c], a[i, c + 1], a[i, c + 2]


@inlined
def _col3(w, row, j):
    """Rows row..row + 2 of column j: a 3-vector."""
    return w[_at(row, j)], w[_at(row + 1, j)], w[_at(row + 2, j)]


@inlined
def _put3(w, row, j, x):
    """Column j of rows row..row + 2 = the 3-vector x."""
    w[_at(row, j)], w[_at(row + 1, j)], w[_at(row + 2, j)] = x[0], x[1], x[2]


@inlined
def _frame_at(w, j):
    """The tangent frame (T, B, N) of column j (rows WTBN)."""
    return _col3(w, WTBN, j), _col3(w, WTBN + 3, j), _col3(w, WTBN + 6, j)


@kernel
def power_rows(w, row, run, alpha, signed):
    """w[_at(row, j)] = x ** alpha for the columns j of run = (a, b) (unsigned), x >= 0, with 0 ** 0 = 1;
    a whole exponent up to _MAX_INT_EXPONENT by repeated squaring (the exponent is shared, so each
    squaring is one loop over the points).  signed: any x, the mistake clamp-after-pow's real power
    (a whole exponent keeps or flips the sign; none exists otherwise: 0)."""
    a, b = run
    for j in range(a, b):
        x = w[_at(row, j)]
        w[_at(WSIGN, j)], w[_at(WBASE, j)], w[_at(row, j)] = x, abs(x), 1.0
    if alpha == 0.0:
        return
    whole = alpha == math.floor(alpha)
    if whole and alpha <= _MAX_INT_EXPONENT:
        n = int(alpha)
        while n > 0:
            if n & 1:
                for j in range(a, b):
                    w[_at(row, j)] *= w[_at(WBASE, j)]
            n >>= 1
            if n > 0:
                for j in range(a, b):
                    w[_at(WBASE, j)] *= w[_at(WBASE, j)]
    else:
        for j in range(a, b):
            w[_at(row, j)] = w[_at(WBASE, j)] ** alpha
    odd = whole and int(alpha) % 2 == 1
    for j in range(a, b):
        x, p = w[_at(WSIGN, j)], w[_at(row, j)]
        w[_at(row, j)] = p if x > 0.0 else ((-p if odd else (p if whole else 0.0)) if signed and x < 0.0 else 0.0)


@kernel
def shading_normals(pts, run, nmap, tex_data, tex_info, flags):
    """Rows WS: the shading normal of each point of run, in the frame the lights are evaluated in:
    n renormalized (not with the mistake no-renormalize), or the normal map's normalize(n_t.x T +
    n_t.y B + n_t.z N) with n_t = normalize(2 t - 1); negated when lit from behind.  In tangent
    space (flags = (tangent_space, mistakes)) the point's T, B, N go to rows WTBN and the normal is
    n_t (or (0, 0, 1)) in them.  nmap: the material's normal map (-1 none) in the textures tex_data,
    tex_info (Look's)."""
    a, b = run
    tangent_space, mistakes = flags
    if not tangent_space and nmap < 0:
        for j in range(a, b):
            n = _col3(pts, PN, j)
            s = n if mistakes & NO_RENORMALIZE else normalize3(n[0], n[1], n[2])
            sign = -1.0 if pts[_at(PBACK, j)] != 0.0 else 1.0
            _put3(pts, WS, j, (sign * s[0], sign * s[1], sign * s[2]))
        return
    for j in range(a, b):
        tf, bf, nf, t_ok = tangent_frame(_col3(pts, PN, j), _col3(pts, PT, j), pts[_at(PW, j)])
        q = (0.0, 0.0, 1.0)
        if nmap >= 0 and t_ok:
            r, g, b_ = sample_texture(tex_data, tex_info, nmap, pts[_at(PUV, j)], pts[_at(PUV + 1, j)])
            qq = normalize3(2.0 * r - 1.0, 2.0 * g - 1.0, 2.0 * b_ - 1.0)
            if qq[0] != 0.0 or qq[1] != 0.0 or qq[2] != 0.0:
                q = qq
        if pts[_at(PBACK, j)] != 0.0:
            q = (-q[0], -q[1], -q[2])
        if tangent_space:                        # the point is the origin, the axes T, B, N
            _put3(pts, WS, j, q)
            _put3(pts, WTBN, j, tf)
            _put3(pts, WTBN + 3, j, bf)
            _put3(pts, WTBN + 6, j, nf)
        else:
            m = from_frame((tf, bf, nf), q)
            _put3(pts, WS, j, normalize3(m[0], m[1], m[2]))


@kernel
def view_vectors(pts, run, eye, flags):
    """Rows WV: v towards the eye (local viewer; the mistake viewer-at-origin: towards the frame's
    origin) or the constant unit v = eye (infinite), turned into T, B, N in tangent space (flags =
    (local, rotate, mistakes))."""
    a, b = run
    local, rotate, mistakes = flags
    e = (0.0, 0.0, 0.0) if mistakes & VIEWER_AT_ORIGIN else eye
    if rotate:
        for j in range(a, b):
            p, tbn = _col3(pts, PP, j), _frame_at(pts, j)
            d = to_frame(tbn, e[0] - p[0], e[1] - p[1], e[2] - p[2])
            _put3(pts, WV, j, normalize3(d[0], d[1], d[2]) if local else to_frame(tbn, eye[0], eye[1], eye[2]))
    else:
        for j in range(a, b):
            p = _col3(pts, PP, j)
            _put3(pts, WV, j, normalize3(e[0] - p[0], e[1] - p[1], e[2] - p[2]) if local else eye)


@inlined
def _light_values(p, s, v, where, light, flags):
    """light_rows at a point p with shading normal s and v, the light at where = (its position,
    its direction, the point) in the frame it is evaluated in: (l, (A, spot cosine, its max(., 0),
    d, n.l, specular base)).  (Values in, values out: an inlined function that takes an array and
    branches costs a reference count per point, which also keeps the loop from vectorizing.)"""
    kind, pos, dirn, falloff, cone, alpha = light
    dscale, rotate, blinn, mistakes = flags
    pj, dj, at = where
    l, att, cos_axis, dist = incident(kind, pj, dj, falloff, at, dscale, mistakes)
    dot_nl = s[0] * l[0] + s[1] * l[1] + s[2] * l[2]
    return l, (att, cos_axis, max(cos_axis, 0.0), dist, dot_nl, specular_base(s, l, v, dot_nl, blinn, mistakes))


@inlined
def _put_light(pts, j, values):
    """Column j of light_rows' rows from _light_values (straight-line: see there)."""
    l, (att, cos_axis, spot, dist, dot_nl, base) = values
    _put3(pts, WL, j, l)
    pts[_at(WATT, j)], pts[_at(WCOS, j)], pts[_at(WSPOT, j)], pts[_at(WDIST, j)] = att, cos_axis, spot, dist
    pts[_at(WNL, j)], pts[_at(WSPEC, j)] = dot_nl, base


@kernel
def light_rows(pts, run, light, flags):
    """One light's rows at the points of run: WL l, WATT A, WCOS and WSPOT the spot's cosine and
    factor, WDIST d, WNL n.l and WSPEC the specular base (specular_base), then its power.
    light = (kind, pos, dirn, (a, b, c), (cos_cutoff, spot_exponent), alpha) in the lighting frame;
    flags = (dist_scale, rotate (tangent space), blinn, mistakes).  (Two loops, one per frame, so
    that each has no branch on it and vectorizes.)"""
    a, b = run
    kind, pos, dirn, falloff, cone, alpha = light
    mistakes = flags[3]
    if flags[1]:                 # tangent space: the light into the point's T, B, N, the point at 0
        for j in range(a, b):
            p, tbn = _col3(pts, PP, j), _frame_at(pts, j)
            where = (to_frame(tbn, pos[0] - p[0], pos[1] - p[1], pos[2] - p[2]), to_frame(tbn, dirn[0], dirn[1], dirn[2]),
                     (0.0, 0.0, 0.0))
            _put_light(pts, j, _light_values(p, _col3(pts, WS, j), _col3(pts, WV, j), where, light, flags))
    else:
        for j in range(a, b):
            p = _col3(pts, PP, j)
            _put_light(pts, j, _light_values(p, _col3(pts, WS, j), _col3(pts, WV, j), (pos, dirn, p), light, flags))
    if kind == SPOT:
        power_rows(pts, WSPOT, run, cone[1], False)
        for j in range(a, b):
            pts[_at(WSPOT, j)] = spot_factor(pts[_at(WCOS, j)], pts[_at(WSPOT, j)], cone[0])
    power_rows(pts, WSPEC, run, alpha, (mistakes & CLAMP_AFTER_POW) != 0)


@kernel
def light_sums(pts, run, colours, flags):
    """One light's factors at the points of run, and its terms added to the sums WACC: A s (times
    n.l, S) into WFA (ambient: 1, or A s when attenuate_ambient), WFD, WSPEC; colours = (L_a, L_d,
    L_s) the light's; flags = (attenuate_ambient, mistakes)."""
    a, b = run
    la, ld, ls = colours
    att_amb, mistakes = flags
    for j in range(a, b):
        att, sp, dot_nl = pts[_at(WATT, j)], pts[_at(WSPOT, j)], pts[_at(WNL, j)]
        fa = att * sp if att_amb else 1.0
        fd = att * sp * (dot_nl if mistakes & UNCLAMPED_DIFFUSE else max(dot_nl, 0.0))
        fs = att * sp * specular_factor(pts[_at(WSPEC, j)], dot_nl, mistakes)
        pts[_at(WFA, j)], pts[_at(WFD, j)], pts[_at(WSPEC, j)] = fa, fd, fs
        for k in range(3):
            pts[_at(WACC + k, j)] += la[k] * fa
            pts[_at(WACC + 3 + k, j)] += ld[k] * fd
            pts[_at(WACC + 6 + k, j)] += ls[k] * fs


@kernel
def shade_points(pts, count, look, out):
    """The lighting of the contract at the surface points 0..count-1 of pts (point_rows; in each
    object's lighting frame; eye space for tangent space), written once for every path (per face,
    per vertex, per pixel).  out[j] (LIT_FIELDS): the untextured and textured parts, the terms
    weighted by params[TERMS:] (kernels' params; ONLY_LIGHT >= 0 sums that light alone); a wider
    out also gets each term and the shading normal (TERM_E...), untextured, and the probe's
    columns (PR_P...) where it is wider still.

    Per point: the shading normal s (shading_normals), v (view_vectors); space = "tangent" carries
    every light and the viewer into T, B, N and evaluates there.  Per light i, with A = 1 / (a + b
    d + c d^2) and the spot factor s: ambient_i = k_a L_a (times A s when attenuate_ambient),
    diffuse_i = A s k_d L_d max(n.l, 0), specular_i = A s k_s L_s S (light_rows, light_sums).  The
    colour is emission + k_a global_ambient + the sum of the three terms over the lights.  The
    points go in runs of one object and material, each step a loop over a run's points."""
    j0, n = np.uint64(0), np.uint64(count)
    while j0 < n:
        j1 = j0 + np.uint64(1)
        while j1 < n and pts[_at(POBJ, j1)] == pts[_at(POBJ, j0)] and pts[_at(PMAT, j1)] == pts[_at(PMAT, j0)]:
            j1 += np.uint64(1)
        _shade_run(pts, (j0, j1), look, out)
        j0 = j1


@inlined
def _light3(lights, obj, i, c):
    """Fields c..c + 2 of light i in object obj's frame (Look.lights (O, L, LIGHT_FIELDS))."""
    return lights[obj, i, c], lights[obj, i, c + 1], lights[obj, i, c + 2]


@kernel
def _shade_run(pts, run, look, out):
    """shade_points for the points of run = (a, b), of one object and material."""
    mats, lights, objs, params, tex, info = look
    a, b = run
    obj, mat = np.uint64(pts[_at(POBJ, a)]), np.uint64(pts[_at(PMAT, a)])
    L = lights.shape[1]
    mistakes = int(params[MISTAKES])
    local, blinn = params[LOCAL_VIEWER] != 0.0, params[BLINN] != 0.0
    att_amb, rotate = params[ATT_AMBIENT] != 0.0, params[TANGENT_SPACE] != 0.0
    only = int(params[ONLY_LIGHT])
    wide = out.shape[1] > LIT_FIELDS
    nrm, pr = wide_columns_at(L)                                  # the normal's column, the probe's first
    probe = out.shape[1] > pr
    ka, kd, ks = _row3(mats, mat, KA), _row3(mats, mat, KD), _row3(mats, mat, KS)
    untextured = mats[mat, DIFFUSE_MAP] < 0      # wide: no texel to come, light<i> folded here
    shading_normals(pts, run, int(mats[mat, NORMAL_MAP]), tex, info, (rotate, mistakes))
    view_vectors(pts, run, _row3(objs, obj, OV), (local, rotate, mistakes))
    for r in range(WACC, WACC + 9):
        for j in range(a, b):
            pts[_at(r, j)] = 0.0
    for i in range(L):
        if only >= 0 and i != only:
            if wide:
                for j in range(a, b):
                    for c in range(3):
                        out[j, LIT_FIELDS + TERM_LIGHTS + 3 * i + c] = 0.0
                        out[j, nrm + 3 + 3 * i + c] = 0.0
            continue
        light_rows(pts, run, (lights[obj, i, TYPE], _light3(lights, obj, i, POS), _light3(lights, obj, i, DIR),
                              _light3(lights, obj, i, ATT), (lights[obj, i, COS_CUTOFF], lights[obj, i, SPOT_EXP]),
                              mats[mat, SHININESS]),
                   (objs[obj, OSCALE], rotate, blinn, mistakes))
        la, ld, ls = _light3(lights, obj, i, AMB), _light3(lights, obj, i, DIF), _light3(lights, obj, i, SPE)
        light_sums(pts, run, (la, ld, ls), (att_amb, mistakes))
        if wide:
            _light_columns(pts, run, (i, L, untextured, probe, mistakes), ((ka, kd, ks), (la, ld, ls)), out)
    we, wg, wa = params[TERMS + EMISSION_TERM], params[TERMS + GLOBAL_TERM], params[TERMS + AMBIENT_TERM]
    wd, ws = params[TERMS + DIFFUSE_TERM], params[TERMS + SPECULAR_TERM]
    ke, g = _row3(mats, mat, KE), _vec3(params, GLOBAL_AMBIENT)
    for j in range(a, b):
        # untextured: emission + specular; textured: global ambient + ambient + diffuse
        for k in range(3):
            out[j, k] = we * ke[k] + ws * ks[k] * pts[_at(WACC + 6 + k, j)]
            out[j, 3 + k] = wg * ka[k] * g[k] + wa * ka[k] * pts[_at(WACC + k, j)] + wd * kd[k] * pts[_at(WACC + 3 + k, j)]
    if wide:
        _point_columns(pts, run, ((ka, kd, ks, ke), g), (rotate, probe, pr, nrm), out)


@kernel
def _light_columns(pts, run, which, colours, out):
    """A wide out's columns of light i (which = (i, L, untextured, probe, mistakes)): its textured
    part ambient_i + diffuse_i (with specular_i folded in where the material is untextured) and its
    untextured part specular_i; the probe's l, d, A, spot, r, h, n.l, r.v, n.h and three terms.
    colours = ((k_a, k_d, k_s), (L_a, L_d, L_s))."""
    a, b = run
    i, L, untextured, probe, mistakes = which
    (ka, kd, ks), (la, ld, ls) = colours
    nrm, pr = wide_columns_at(L)
    c, cu, cp = LIT_FIELDS + TERM_LIGHTS + 3 * i, nrm + 3 + 3 * i, pr + PR_LIGHTS + PR_PER_LIGHT * i
    for j in range(a, b):
        fa, fd, fs = pts[_at(WFA, j)], pts[_at(WFD, j)], pts[_at(WSPEC, j)]
        for k in range(3):
            spec = ks[k] * ls[k] * fs
            out[j, c + k] = ka[k] * la[k] * fa + kd[k] * ld[k] * fd + (spec if untextured else 0.0)
            out[j, cu + k] = spec
        if probe:                        # the numbers just used, and r and h by the same helpers
            s, l, v, dot_nl = _col3(pts, WS, j), _col3(pts, WL, j), _col3(pts, WV, j), pts[_at(WNL, j)]
            rv, hv = reflect(s, l, dot_nl, mistakes), half(l, v, mistakes)
            for k in range(3):
                out[j, cp + PL_L + k], out[j, cp + PL_R + k], out[j, cp + PL_H + k] = l[k], rv[k], hv[k]
                out[j, cp + PL_AMB + k] = ka[k] * la[k] * fa
                out[j, cp + PL_DIF + k] = kd[k] * ld[k] * fd
                out[j, cp + PL_SPE + k] = ks[k] * ls[k] * fs
            out[j, cp + PL_D], out[j, cp + PL_A], out[j, cp + PL_SPOT] = pts[_at(WDIST, j)], pts[_at(WATT, j)], pts[_at(WSPOT, j)]
            out[j, cp + PL_NL] = dot_nl
            out[j, cp + PL_RV] = rv[0] * v[0] + rv[1] * v[1] + rv[2] * v[2]
            out[j, cp + PL_NH] = s[0] * hv[0] + s[1] * hv[1] + s[2] * hv[2]


@kernel
def _point_columns(pts, run, material, where, out):
    """A wide out's per-point columns: each term summed over the lights (TERM_E...) and the unit
    shading normal in the lighting frame (turned back from T, B, N in tangent space); the probe's
    p, n, v and frame.  material = ((k_a, k_d, k_s, k_e), global ambient); where = (rotate, probe,
    the probe's first column, the normal's)."""
    a, b = run
    (ka, kd, ks, ke), g = material
    rotate, probe, pr, nrm = where
    c = LIT_FIELDS
    for j in range(a, b):
        for k in range(3):
            out[j, c + TERM_E + k] = ke[k]
            out[j, c + TERM_G + k] = ka[k] * g[k]
            out[j, c + TERM_A + k] = ka[k] * pts[_at(WACC + k, j)]
            out[j, c + TERM_D + k] = kd[k] * pts[_at(WACC + 3 + k, j)]
            out[j, c + TERM_S + k] = ks[k] * pts[_at(WACC + 6 + k, j)]
        s = _col3(pts, WS, j)
        tbn = _frame_at(pts, j) if rotate else ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
        if probe:
            for k in range(3):
                out[j, pr + PR_P + k], out[j, pr + PR_N + k], out[j, pr + PR_V + k] = pts[_at(PP + k, j)], s[k], pts[_at(WV + k, j)]
                out[j, pr + PR_TBN + k], out[j, pr + PR_TBN + 3 + k] = tbn[0][k], tbn[1][k]
                out[j, pr + PR_TBN + 6 + k] = tbn[2][k]
        if rotate:                   # the normal back from T, B, N to eye space
            m = from_frame(tbn, s)
            s = normalize3(m[0], m[1], m[2])
        out[j, nrm], out[j, nrm + 1], out[j, nrm + 2] = s[0], s[1], s[2]


@kernel
def texture_terms(out, j, texel, L):
    """A wide row j of out (TERM_E..., L lights): the texel factor multiplies its textured terms
    (the global ambient, the ambient and diffuse, each light's textured part, and the probe's
    ambient_i and diffuse_i where out has its columns), as it multiplies the textured part of the
    colour; each light's TERM_LIGHTS column becomes light<i> = textured + untextured part."""
    nrm, pr = wide_columns_at(L)
    if out.shape[1] > pr:
        for i in range(L):
            c = pr + PR_LIGHTS + PR_PER_LIGHT * i
            for k in range(3):
                out[j, c + PL_AMB + k] *= texel[k]
                out[j, c + PL_DIF + k] *= texel[k]
    for k in range(3):
        out[j, LIT_FIELDS + TERM_G + k] *= texel[k]
        out[j, LIT_FIELDS + TERM_A + k] *= texel[k]
        out[j, LIT_FIELDS + TERM_D + k] *= texel[k]
        for i in range(L):
            c = LIT_FIELDS + TERM_LIGHTS + 3 * i
            out[j, c + k] = texel[k] * out[j, c + k] + out[j, nrm + 3 + 3 * i + k]


# ------------------------------------------------------------------------------------------------
# Lit points: flat lights each face once, Gouraud each vertex
# ------------------------------------------------------------------------------------------------
@inlined
def put_point(pts, j, geo, attrs):
    """Column j of pts (point_rows): geo = (p, n, tangent, w, uv), attrs = (object, material row,
    1.0 where lit from behind else 0.0).  (Straight-line, like every inlined helper that takes an
    array: one that branches costs a reference count at each call.)"""
    p, n, t, w, uv = geo
    obj, mat, back = attrs
    _put3(pts, PP, j, p)
    _put3(pts, PN, j, n)
    _put3(pts, PT, j, t)
    pts[_at(PW, j)], pts[_at(PUV, j)], pts[_at(PUV + 1, j)] = w, uv[0], uv[1]
    pts[_at(POBJ, j)], pts[_at(PMAT, j)], pts[_at(PBACK, j)] = obj, mat, back


@inlined
def vertex_point(vtx, i):
    """Vertex i as a surface point (p, n, tangent, w, uv)."""
    return ((vtx[i, VP], vtx[i, VP + 1], vtx[i, VP + 2]), (vtx[i, VN], vtx[i, VN + 1], vtx[i, VN + 2]),
            (vtx[i, VT], vtx[i, VT + 1], vtx[i, VT + 2]), vtx[i, VW], (vtx[i, VUV], vtx[i, VUV + 1]))


@inlined
def face_point(q, provoking):
    """Where flat shading lights the face of the vertices q = (vertex_point of each): its last vertex
    (provoking), or its centroid with the unit geometric normal (p1 - p0) x (p2 - p0), the summed
    tangent, the first vertex's w and the centroid's uv."""
    q0, q1, q2 = q
    if provoking:
        return q2
    (a, _, ta, w, ua), (b, _, tb, _, ub), (c, _, tc, _, uc) = q0, q1, q2
    e1 = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
    e2 = (c[0] - a[0], c[1] - a[1], c[2] - a[2])
    p = ((a[0] + b[0] + c[0]) / 3.0, (a[1] + b[1] + c[1]) / 3.0, (a[2] + b[2] + c[2]) / 3.0)
    t = (ta[0] + tb[0] + tc[0], ta[1] + tb[1] + tc[1], ta[2] + tb[2] + tc[2])
    uv = ((ua[0] + ub[0] + uc[0]) / 3.0, (ua[1] + ub[1] + uc[1]) / 3.0)
    n = normalize3(e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0])
    return p, n, t, w, uv


@kernel
def light_points(geom, look, side, lit, share):
    """lit[:, side] (kernels: lit): flat, every face's colour, the texel at its point applied (a
    back face of two-sided lighting lit from behind); Gouraud, every vertex's parts, lit from behind
    for side 1 (the back side of two-sided lighting; the mistake gl-vertex-clamp clamps them)."""
    vtx, vert_obj, vert_mat, fc = geom
    mats, params, L = look.materials, look.params, look.lights.shape[1]
    tex_data, tex_info = look.tex_data, look.tex_info
    per_face = params[SHADING] == FLAT
    provoking, two_sided = params[PROVOKING] != 0.0, params[TWO_SIDED] != 0.0
    clamp = int(params[MISTAKES]) & GL_VERTEX_CLAMP
    n = fc.shape[0] if per_face else vtx.shape[0]
    width = lit.shape[2]             # LIT_FIELDS, or wide: the terms too (TERM_E...)
    pts, out = point_rows(), np.empty((BATCH, width))
    lo, hi = claim_range(share, n, CHUNK)
    while lo < hi:
        for first in range(lo, hi, BATCH):
            last = min(first + BATCH, hi)
            for i in range(first, last):
                if per_face:
                    q = (vertex_point(vtx, fc[i, I0]), vertex_point(vtx, fc[i, I1]), vertex_point(vtx, fc[i, I2]))
                    back = 1.0 if two_sided and fc[i, FFRONT] == 0 else 0.0
                    put_point(pts, i - first, face_point(q, provoking), (fc[i, FOBJ], fc[i, FMAT], back))
                else:
                    put_point(pts, i - first, vertex_point(vtx, i), (vert_obj[i], vert_mat[i], 1.0 if side == 1 else 0.0))
            shade_points(pts, np.uint64(last - first), look, out)
            for i in range(first, last):
                j = i - first
                ur, ug, ub, xr, xg, xb = out[j, 0], out[j, 1], out[j, 2], out[j, 3], out[j, 4], out[j, 5]
                if per_face:                 # the face's texel is known: bake it in
                    m = np.uint64(pts[_at(PMAT, j)])
                    textured = mats[m, DIFFUSE_MAP] >= 0
                    tr, tg, tb = (texel_factor(mats, m, tex_data, tex_info, pts[_at(PUV, j)], pts[_at(PUV + 1, j)])
                                  if textured else (1.0, 1.0, 1.0))
                    ur, ug, ub, xr, xg, xb = ur + tr * xr, ug + tg * xg, ub + tb * xb, 0.0, 0.0, 0.0
                    if width > LIT_FIELDS and textured:
                        texture_terms(out, j, (tr, tg, tb), L)
                elif clamp:                  # the mistake gl-vertex-clamp: OpenGL's per-vertex clamp
                    ur, ug, ub = min(max(ur + xr, 0.0), 1.0), min(max(ug + xg, 0.0), 1.0), min(max(ub + xb, 0.0), 1.0)
                    xr = xg = xb = 0.0
                lit[i, side, 0], lit[i, side, 1], lit[i, side, 2] = ur, ug, ub
                lit[i, side, 3], lit[i, side, 4], lit[i, side, 5] = xr, xg, xb
                for c in range(LIT_FIELDS, width):
                    lit[i, side, c] = out[j, c]
        lo, hi = claim_range(share, n, CHUNK)


# ------------------------------------------------------------------------------------------------
# Set-up: clip against near/far and the guard band, divide by w, snap to sub-pixels
# ------------------------------------------------------------------------------------------------
@kernel
def _guard(width, height):
    """The guard band in NDC units: GUARD_PIXELS on screen, and never inside the frame."""
    return max(GUARD_PIXELS / (0.5 * width), 1.0), max(GUARD_PIXELS / (0.5 * height), 1.0)


@inlined
def outcode(x, y, z, w, gx, gy):
    """Bits of the planes a clip-space point is outside of: near, far, then the guard band."""
    return ((z < -w) * 1 | (z > w) * 2 | (x > gx * w) * 4 | (x < -gx * w) * 8 | (y > gy * w) * 16
            | (y < -gy * w) * 32)


@inlined
def _plane_dist(k, q, gx, gy):
    """Signed distance of clip-space point q = (x, y, z, w) inside plane k of outcode."""
    x, y, z, w = q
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


@inlined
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
            di = _plane_dist(plane, (P[i, 0], P[i, 1], P[i, 2], P[i, 3]), gx, gy)
            dj = _plane_dist(plane, (P[j, 0], P[j, 1], P[j, 2], P[j, 3]), gx, gy)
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


@inlined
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
    tv, face, clip_index = screen.tv, screen.face, screen.clip_index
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
                tv[t, 0], tv[t, 1], tv[t, 2] = i0, i1, i2
                face[t] = f
                clip_index[t] = -1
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
@inlined
def edge(ax, ay, bx, by, px, py):
    """Edge function of a -> b at p: > 0 on the inside of a positively oriented triangle (y down)."""
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@inlined
def is_top_left(ax, ay, bx, by):
    """Edge a -> b of a positively oriented triangle (screen y down) is a top or a left edge."""
    return (ay == by and bx > ax) or by < ay


@kernel
def pixel_box(sv, tv, t, width, height):
    """Inclusive pixel range (x0, x1, y0, y1) whose centres may lie in triangle t (empty when
    x0 > x1 or y0 > y1)."""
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
    sv, tv, face = screen.sv, screen.tv, screen.face
    c = claim(share, chunks)
    while c >= 0:
        counts[c, :] = 0
        lo, hi = chunk_range(face.shape[0], chunks, c)
        for t in range(lo, hi):
            x0, x1, y0, y1 = pixel_box(sv, tv, t, width, height) if face[t] >= 0 else (1, 0, 1, 0)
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
@inlined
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


@inlined
def widen(n):
    """How many items the loop over a run of n >= 1 does: from two on, whole groups of 8, so that
    LLVM's vectorized body does them all, not its one-by-one remainder.  The extra items are
    written where a later run (or the padding of the rows) is written again."""
    return np.uint64(n if n < 2 else (n + 7) // 8 * 8)


@inlined
def run8(a, b):
    """The run of pixels a..b of a tile row (0 <= a <= b < TILE) as (first, count): widened
    (widen) inside the row, so that the vectorized loop does all of it.  Pixels outside a triangle
    fail its exact edge tests, so the extra ones change nothing."""
    n = widen(b - a + 1)
    return min(a, TILE - int(n)), n


@kernel
def raster_triangle(sv, tv, t, box, rect, depth, tri):
    """Depth-test triangle t over the pixels of box (x0, x1, y0, y1, within the tile) into the
    tile's depth (TILE * TILE,) float64 and tri (TILE * TILE,) int32, row-major from the tile's
    corner; rect = (x_lo, y_lo, late); sv, tv: Screen's.  A pixel is covered when its centre
    is inside all three edges, or on a top or left one.  It keeps the least (depth, t): the nearer
    triangle, and at equal depth the earlier one.  Triangles come in increasing t within each of
    raster_tile's two passes, so the first pass keeps the first on equal depth by a strict test;
    the late pass compares t too."""
    x_lo, y_lo, late = rect
    i0, i1, i2 = tv[t, 0], tv[t, 1], tv[t, 2]
    ax, ay, za = sv[i0, 0], sv[i0, 1], sv[i0, 2]
    bx, by, zb = sv[i1, 0], sv[i1, 1], sv[i1, 2]
    cx, cy, zc = sv[i2, 0], sv[i2, 1], sv[i2, 2]
    area = edge(ax, ay, bx, by, cx, cy)
    if area == 0.0:
        return
    if area < 0.0:                               # orient positively
        bx, by, cx, cy, zb, zc, area = cx, cy, bx, by, zc, zb, -area
    x0, x1, y0, y1 = box
    if late:            # skip it where all of its box is nearer already: its depths are no less
        zmin = min(za, zb, zc) * (1.0 - 1e-12)          # than zmin (a convex combination)
        first, count = run8(x0 - x_lo, x1 - x_lo)          # (a wider box: a bound no less)
        behind = zmin > 0.0
        for y in range(y0, y1 + 1):
            row, ahead = np.uint64((y - y_lo) * TILE + first), 0
            for i in range(count):                       # (a count, not a max: it vectorizes)
                ahead += depth[row + i] >= zmin
            if ahead > 0:
                behind = False
                break
        if behind:
            return
    # Edge functions in whole units (int64: exact; the coordinates are whole sub-pixels).  Inside:
    # w > m, with m = -1 on a top-left edge (w >= 0 there), else 0.
    m0 = -1 if is_top_left(bx, by, cx, cy) else 0       # edge b -> c, opposite a
    m1 = -1 if is_top_left(cx, cy, ax, ay) else 0       # edge c -> a, opposite b
    m2 = -1 if is_top_left(ax, ay, bx, by) else 0       # edge a -> b, opposite c
    inv_area = 1.0 / area
    d0, d1, d2 = int((by - cy) * SUBPIXEL), int((cy - ay) * SUBPIXEL), int((ay - by) * SUBPIXEL)  # per pixel in x
    e0, e1, e2 = int((cx - bx) * SUBPIXEL), int((ax - cx) * SUBPIXEL), int((bx - ax) * SUBPIXEL)  # per pixel in y
    px, py = x0 * SUBPIXEL + HALF, y0 * SUBPIXEL + HALF
    w0, w1, w2 = int(edge(bx, by, cx, cy, px, py)), int(edge(cx, cy, ax, ay, px, py)), int(edge(ax, ay, bx, by, px, py))
    tt = np.int32(t)
    wide = x1 - x0 >= SPAN_PIXELS
    inv = (1.0 / d0 if d0 != 0 else 0.0, 1.0 / d1 if d1 != 0 else 0.0, 1.0 / d2 if d2 != 0 else 0.0)
    for y in range(y0, y1 + 1):
        lo, hi = x0, x1
        if wide:                        # a wide row: first its run inside all three edges
            lo, hi = _span(float(w0), float(d0), inv[0], float(m0), x0, x1, x0)
            lo, hi = _span(float(w1), float(d1), inv[1], float(m1), lo, hi, x0)
            lo, hi = _span(float(w2), float(d2), inv[2], float(m2), lo, hi, x0)
        if lo <= hi:
            first, count = run8(lo - x_lo, hi - x_lo)
            lo = x_lo + first
            k0 = np.uint64((y - y_lo) * TILE + first)
            v0, v1, v2 = w0 + (lo - x0) * d0, w1 + (lo - x0) * d1, w2 + (lo - x0) * d2
            for i in range(count):     # each pixel tested without a branch
                k = k0 + i
                q0, q1, q2 = v0 + np.int64(i) * d0, v1 + np.int64(i) * d1, v2 + np.int64(i) * d2
                z = (float(q0) * za + float(q1) * zb + float(q2) * zc) * inv_area
                zk, tk = depth[k], tri[k]
                hit = (q0 > m0) & (q1 > m1) & (q2 > m2) & ((z < zk) | (late & (z == zk) & (tt < tk)))
                depth[k] = z if hit else zk
                tri[k] = tt if hit else tk
        w0 += e0
        w1 += e1
        w2 += e2


@kernel
def tile_rect(bins, k, width, height):
    """Pixel rectangle (x_lo, y_lo, x_hi, y_hi, inclusive) of tile k."""
    x_lo, y_lo = (k % bins.tiles_x) * TILE, (k // bins.tiles_x) * TILE
    return x_lo, y_lo, min(x_lo + TILE, width) - 1, min(y_lo + TILE, height) - 1


@kernel
def raster_tile(screen, bins, k, size, buffers):
    """Every triangle of tile k's list into its buffers = (depth, tri), reset first.

    In two passes, one per sign of the triangles' area on the screen (the two sides of a closed
    mesh: one faces the camera), the group nearer on average first: the far side then lies
    behind pixels already drawn and is mostly skipped a triangle at a time (raster_triangle's late
    test).  Each pixel keeps the least (depth, t), which the order does not change."""
    depth, tri = buffers
    x_lo, y_lo, x_hi, y_hi = tile_rect(bins, k, size[0], size[1])
    for i in range(np.uint64(TILE * TILE)):
        depth[i], tri[i] = np.inf, -1
    sv, tv, bounds, items = screen.sv, screen.tv, bins.bounds, bins.items
    start, end = bins.starts[k], bins.starts[k + 1]
    if start == end:
        return
    # split by sign in one pass: negative (or zero) areas from the front of `split` (increasing t),
    # positive ones from its back (so increasing t read backwards); and each group's summed depth
    n = end - start
    split = np.empty(n, np.int32)
    n_neg, back = 0, n - 1
    z_neg = z_pos = 0.0
    for it in range(start, end):
        t = items[it]
        i0, i1, i2 = tv[t, 0], tv[t, 1], tv[t, 2]
        z = sv[i0, 2] + sv[i1, 2] + sv[i2, 2]
        if edge(sv[i0, 0], sv[i0, 1], sv[i1, 0], sv[i1, 1], sv[i2, 0], sv[i2, 1]) > 0.0:
            split[back] = t
            back -= 1
            z_pos += z
        else:
            split[n_neg] = t
            n_neg += 1
            z_neg += z
    first_neg = z_neg * max(n - n_neg, 1) <= z_pos * max(n_neg, 1)
    for p in range(2):
        neg = first_neg if p == 0 else not first_neg
        first, stop, step = (0, n_neg, 1) if neg else (n - 1, n_neg - 1, -1)
        for it in range(first, stop, step):
            t = split[it]
            box = (max(bounds[t, 0], x_lo), min(bounds[t, 1], x_hi), max(bounds[t, 2], y_lo), min(bounds[t, 3], y_hi))
            if box[0] <= box[1] and box[2] <= box[3]:
                raster_triangle(sv, tv, t, box, (x_lo, y_lo, p == 1), depth, tri)


# ------------------------------------------------------------------------------------------------
# Samples: the one pixel path of each shading mode
# ------------------------------------------------------------------------------------------------
@kernel
def bary_planes(sv, tv, clip_index, clip_bary, t):
    """Perspective-correct barycentrics of triangle t w.r.t. its *face's* vertices, as planes in a
    point's offset (u, v) = (px - ax, py - ay) from its first screen vertex (sub-pixels):
    b_j = (c_j + x_j u + y_j v) / (c + x u + y v).  Returns (ax, ay, c, x, y, c0, x0, y0, c1, x1,
    y1, c2, x2, y2).  The numerators are the edge functions times 1 / w of each vertex; a clipped
    triangle combines them by its clip_bary rows (which sum to 1, so the denominator stays).
    sv, tv, clip_index, clip_bary: Screen's.  (Arrays, not a tuple of them: a tuple's arrays would be
    reference-counted at each call, an atomic operation on arrays that every thread shares.)"""
    i0, i1, i2 = tv[t, 0], tv[t, 1], tv[t, 2]
    ax, ay, bx, by, cx, cy = sv[i0, 0], sv[i0, 1], sv[i1, 0], sv[i1, 1], sv[i2, 0], sv[i2, 1]
    w0, w1, w2 = sv[i0, 3], sv[i1, 3], sv[i2, 3]
    c0 = edge(bx, by, cx, cy, ax, ay) * w0
    x0, y0 = (by - cy) * w0, (cx - bx) * w0
    x1, y1 = (cy - ay) * w1, (ax - cx) * w1
    x2, y2 = (ay - by) * w2, (bx - ax) * w2
    x, y = x0 + x1 + x2, y0 + y1 + y2
    k = clip_index[t]
    if k >= 0:
        cb = clip_bary
        return (ax, ay, c0, x, y,
                c0 * cb[k, 0, 0], x0 * cb[k, 0, 0] + x1 * cb[k, 1, 0] + x2 * cb[k, 2, 0],
                y0 * cb[k, 0, 0] + y1 * cb[k, 1, 0] + y2 * cb[k, 2, 0],
                c0 * cb[k, 0, 1], x0 * cb[k, 0, 1] + x1 * cb[k, 1, 1] + x2 * cb[k, 2, 1],
                y0 * cb[k, 0, 1] + y1 * cb[k, 1, 1] + y2 * cb[k, 2, 1],
                c0 * cb[k, 0, 2], x0 * cb[k, 0, 2] + x1 * cb[k, 1, 2] + x2 * cb[k, 2, 2],
                y0 * cb[k, 0, 2] + y1 * cb[k, 1, 2] + y2 * cb[k, 2, 2])
    return ax, ay, c0, x, y, c0, x0, y0, 0.0, x1, y1, 0.0, x2, y2


@inlined
def plane_bary(pl, px, py):
    """bary_planes pl at the point (px, py) in sub-pixels: (b0, b1, b2)."""
    u, v = px - pl[0], py - pl[1]
    r = 1.0 / (pl[2] + pl[3] * u + pl[4] * v)
    return (pl[5] + pl[6] * u + pl[7] * v) * r, (pl[8] + pl[9] * u + pl[10] * v) * r, (pl[11] + pl[12] * u + pl[13] * v) * r


@inlined
def mix3(a, b_, c, b):
    """b[0] a + b[1] b_ + b[2] c for three 3-vectors."""
    return (b[0] * a[0] + b[1] * b_[0] + b[2] * c[0], b[0] * a[1] + b[1] * b_[1] + b[2] * c[1],
            b[0] * a[2] + b[1] * b_[2] + b[2] * c[2])


@inlined
def mix_uv(uvs, b):
    """b[0] uvs[0] + b[1] uvs[1] + b[2] uvs[2] for three (u, v)."""
    return (b[0] * uvs[0][0] + b[1] * uvs[1][0] + b[2] * uvs[2][0],
            b[0] * uvs[0][1] + b[1] * uvs[1][1] + b[2] * uvs[2][1])


@inlined
def lit_corner(lit, i, side):
    """Vertex i's lit parts (side 1: the back's): (untextured rgb, textured rgb)."""
    return ((lit[i, side, 0], lit[i, side, 1], lit[i, side, 2]), (lit[i, side, 3], lit[i, side, 4], lit[i, side, 5]))


@inlined
def gouraud_color(g, b, texel):
    """Gouraud: the corners' lit parts g = (lit_corner of each) interpolated by b, the texel factor
    multiplying the textured part."""
    (u0, x0), (u1, x1), (u2, x2) = g
    return (b[0] * u0[0] + b[1] * u1[0] + b[2] * u2[0] + texel[0] * (b[0] * x0[0] + b[1] * x1[0] + b[2] * x2[0]),
            b[0] * u0[1] + b[1] * u1[1] + b[2] * u2[1] + texel[1] * (b[0] * x0[1] + b[1] * x1[1] + b[2] * x2[1]),
            b[0] * u0[2] + b[1] * u1[2] + b[2] * u2[2] + texel[2] * (b[0] * x0[2] + b[1] * x1[2] + b[2] * x2[2]))


# A run of the samples' pixels (sample_rows): a flat float64 buffer of SAMPLE_ROWS rows of SPAN
# values, a sample per column: the face it shows SF, its perspective-correct barycentrics w.r.t.
# the face's vertices SB (three rows), its pixel SX, SY, where its run of samples of one face ends
# SEND (exclusive; the tiles' runs are of one triangle, a part of a face; not for flat), and the
# colour color_samples gives it SRGB (linear rgb, unclamped).  Like point_rows: rows of a length
# known when compiling, so that the loops over a run of samples of one face vectorize.
SF, SB, SX, SY, SEND, SRGB = 0, 1, 4, 5, 6, 7
SAMPLE_ROWS = 10
SPAN = TILE * TILE + 8     # a tile's samples, and room for a widened run's last group (widen)
PLANE_SLOTS = 256          # bary_planes of the triangles met last, by t mod PLANE_SLOTS (a triangle
                           # has a run of pixels in each of its rows)


@kernel
def sample_rows():
    """Room for a tile's samples (see above), zeroed."""
    return np.zeros(SAMPLE_ROWS * SPAN)


@inlined
def _sa(row, j):
    """Where value j of row `row` is in a sample_rows buffer."""
    return np.uint64(row * SPAN) + np.uint64(j)


@inlined
def _bary(s, j):
    """Sample j's barycentrics (rows SB) of a sample_rows buffer."""
    return s[_sa(SB, j)], s[_sa(SB + 1, j)], s[_sa(SB + 2, j)]


@kernel
def color_samples(samples, run, frame, pts, out):
    """The one pixel path of each shading mode, for the samples run = (c0, c1) of samples
    (sample_rows: SF, SB, SX, SY, SEND given; c1 - c0 <= BATCH for Phong or a wide out), in runs
    of one face: writes their SRGB rows.  frame = (geom, look, lit); pts (a point_rows buffer) and out
    (BATCH, LIT_FIELDS + C) are work space for shade_points, row j - c0 for sample j; a wide out
    (C > 0) gets the terms too (TERM_E..., from LIT_FIELDS on), held, interpolated or lit the same
    way, the texel applied.  (A call reference-counts every array of frame: flat and Gouraud take
    a tile's samples in one call.)

    flat: the face's lit colour.  Gouraud: its vertices' lit parts interpolated, the texel at the
    interpolated uv multiplying the textured part.  Phong: position, normal, tangent and uv
    interpolated and lit (shade_points); the texel multiplies the textured part."""
    geom, look, lit = frame
    vtx, fc = geom.vtx, geom.fc
    mats, params, L = look.materials, look.params, look.lights.shape[1]
    tex_data, tex_info = look.tex_data, look.tex_info
    mode, two_sided, tangent_space = params[SHADING], params[TWO_SIDED] != 0.0, params[TANGENT_SPACE] != 0.0
    width = out.shape[1]
    s = samples
    c0, c1 = run
    if mode == FLAT:                                 # (sample by sample: a face's runs are short)
        for j in range(c0, c1):
            f = np.uint64(s[_sa(SF, j)])
            s[_sa(SRGB, j)], s[_sa(SRGB + 1, j)], s[_sa(SRGB + 2, j)] = lit[f, 0, 0], lit[f, 0, 1], lit[f, 0, 2]
            for c in range(LIT_FIELDS, width):
                out[j - c0, c] = lit[f, 0, c]
        return
    j0 = c0
    while j0 < c1:                                   # a run of samples of one face
        j1 = min(np.uint64(s[_sa(SEND, j0)]), c1)
        f, end = np.uint64(s[_sa(SF, j0)]), j0 + widen(j1 - j0)
        i0, i1, i2 = np.uint64(fc[f, I0]), np.uint64(fc[f, I1]), np.uint64(fc[f, I2])
        mat, back = np.uint64(fc[f, FMAT]), two_sided and fc[f, FFRONT] == 0
        textured = mats[mat, DIFFUSE_MAP] >= 0
        maps = textured or mats[mat, NORMAL_MAP] >= 0
        z2 = (0.0, 0.0)
        uvs = (((vtx[i0, VUV], vtx[i0, VUV + 1]), (vtx[i1, VUV], vtx[i1, VUV + 1]), (vtx[i2, VUV], vtx[i2, VUV + 1]))
               if maps else (z2, z2, z2))           # (read only where needed: the rows are far apart)
        if mode == GOURAUD:
            side = np.uint64(1 if back and lit.shape[1] == 2 else 0)
            g = (lit_corner(lit, i0, side), lit_corner(lit, i1, side), lit_corner(lit, i2, side))
            if not textured:                         # the texel factor is 1
                for j in range(j0, end):
                    rgb = gouraud_color(g, _bary(s, j), (1.0, 1.0, 1.0))
                    s[_sa(SRGB, j)], s[_sa(SRGB + 1, j)], s[_sa(SRGB + 2, j)] = rgb
            for j in range(j0, j1 if textured or width > LIT_FIELDS else j0):
                b = _bary(s, j)
                uv = mix_uv(uvs, b)
                texel = texel_factor(mats, mat, tex_data, tex_info, uv[0], uv[1]) if textured else (1.0, 1.0, 1.0)
                if textured:
                    s[_sa(SRGB, j)], s[_sa(SRGB + 1, j)], s[_sa(SRGB + 2, j)] = gouraud_color(g, b, texel)
                for c in range(LIT_FIELDS, width):
                    out[j - c0, c] = b[0] * lit[i0, side, c] + b[1] * lit[i1, side, c] + b[2] * lit[i2, side, c]
                if width > LIT_FIELDS and textured:
                    texture_terms(out, j - c0, texel, L)
        else:                                        # Phong: the points to light, column j - c0 of pts
            q0, q1, q2 = vertex_point(vtx, i0), vertex_point(vtx, i1), vertex_point(vtx, i2)
            frames = tangent_space or mats[mat, NORMAL_MAP] >= 0       # the tangent is needed
            attrs = (float(fc[f, FOBJ]), float(mat), 1.0 if back else 0.0)
            z3 = (0.0, 0.0, 0.0)
            for j in range(j0, end):                 # (put_point's fields in two loops: fewer
                b = _bary(s, j)                      # values live at once, none spilled)
                _put3(pts, PP, j - c0, mix3(q0[0], q1[0], q2[0], b))
                _put3(pts, PN, j - c0, mix3(q0[1], q1[1], q2[1], b))
            for j in range(j0, end):
                b = _bary(s, j)
                k = j - c0
                _put3(pts, PT, k, mix3(q0[2], q1[2], q2[2], b) if frames else z3)
                pts[_at(PW, k)], pts[_at(POBJ, k)], pts[_at(PMAT, k)], pts[_at(PBACK, k)] = q0[3], attrs[0], attrs[1], attrs[2]
                uv = mix_uv(uvs, b) if maps else z2
                pts[_at(PUV, k)], pts[_at(PUV + 1, k)] = uv[0], uv[1]
        j0 = j1
    if mode != PHONG:
        return
    shade_points(pts, c1 - c0, look, out)
    for j in range(c1 - c0):
        m = np.uint64(pts[_at(PMAT, j)])
        textured = mats[m, DIFFUSE_MAP] >= 0
        tr, tg, tb = texel_factor(mats, m, tex_data, tex_info, pts[_at(PUV, j)], pts[_at(PUV + 1, j)]) if textured else (1.0, 1.0, 1.0)
        k = j + c0
        s[_sa(SRGB, k)], s[_sa(SRGB + 1, k)], s[_sa(SRGB + 2, k)] = out[j, 0] + tr * out[j, 3], out[j, 1] + tg * out[j, 4], out[j, 2] + tb * out[j, 5]
        if width > LIT_FIELDS and textured:
            texture_terms(out, j, (tr, tg, tb), L)


# ------------------------------------------------------------------------------------------------
# Tiles: raster a tile, then colour its pixels while they are in cache
# ------------------------------------------------------------------------------------------------
@inlined
def _flush(samples, run, work, frame, target):
    """Colour the samples run = (c0, c1) (color_samples; work = (pts, out)) and write them into
    target at their pixels."""
    pts, out = work
    color, face_out, bg, final, terms = target
    color_samples(samples, run, frame, pts, out)
    (c0, c1), width, n_terms = run, np.uint64(color.shape[1]), np.uint64(terms.shape[1])
    rgb, faces, s = color.reshape(-1), face_out.reshape(-1), samples
    for j in range(c0, c1):
        p = np.uint64(s[_sa(SY, j)]) * width + np.uint64(s[_sa(SX, j)])      # (y, x) as y W + x
        for c in range(n_terms):
            terms[p, c] = out[j - c0, np.uint64(LIT_FIELDS) + c]
        r, g, b = s[_sa(SRGB, j)], s[_sa(SRGB + 1, j)], s[_sa(SRGB + 2, j)]
        if final:
            r, g, b = min(max(r, 0.0), 1.0), min(max(g, 0.0), 1.0), min(max(b, 0.0), 1.0)
        else:
            faces[p] = int(s[_sa(SF, j)])
        q = np.uint64(3) * p
        rgb[q], rgb[q + np.uint64(1)], rgb[q + np.uint64(2)] = r, g, b


@kernel
def tile_samples(k, grid, target, shading, buffers):
    """Tile k's samples: raster, then its covered pixels, in order, as samples (SF, SX, SY), their
    barycentrics (SB) and run ends (SEND) computed a run of one triangle at a time (not for flat,
    which needs none: shading is params[SHADING]); its uncovered pixels get the background (or face
    -1 and zero terms) in target.  Returns the number of samples.
    grid = (screen, bins); buffers = (depth, tri, sample_tri (SPAN,) int32, samples, planes
    (PLANE_SLOTS, 14), plane_tri (PLANE_SLOTS,) int32: whose planes each row holds, -1 none)."""
    screen, bins = grid
    depth, tri, st, samples, planes, plane_tri = buffers
    color, face_out, bg, final, terms = target
    sv, tv, sface, clip_index, clip_bary = screen.sv, screen.tv, screen.face, screen.clip_index, screen.clip_bary
    s = samples
    height, width = color.shape[0], color.shape[1]
    x_lo, y_lo, x_hi, y_hi = tile_rect(bins, k, width, height)
    if bins.starts[k] == bins.starts[k + 1]:
        for i in range(np.uint64(TILE * TILE)):
            tri[i] = -1
    else:
        raster_tile(screen, bins, k, (width, height), (depth, tri))
    n, rgb, faces, n_terms = np.uint64(0), color.reshape(-1), face_out.reshape(-1), np.uint64(terms.shape[1])
    for y in range(y_lo, y_hi + 1):
        row, p = np.uint64((y - y_lo) * TILE), np.uint64(y * width + x_lo)      # p: pixel y W + x
        for i in range(np.uint64(x_hi - x_lo + 1)):
            t = tri[row + i]
            if t < 0:
                if final:
                    q = np.uint64(3) * (p + i)
                    rgb[q], rgb[q + np.uint64(1)], rgb[q + np.uint64(2)] = bg[0], bg[1], bg[2]
                else:
                    faces[p + i] = -1
                    for c in range(n_terms):                 # (terms of uncovered samples are 0)
                        terms[p + i, c] = 0.0
                continue
            st[n] = t
            s[_sa(SF, n)], s[_sa(SX, n)], s[_sa(SY, n)] = sface[t], x_lo + np.int64(i), y
            n += np.uint64(1)
    if shading == FLAT:                              # (flat needs no barycentrics)
        return n
    j0 = np.uint64(0)
    while j0 < n:                                    # a run of pixels of one triangle
        t = st[j0]
        j1 = j0 + np.uint64(1)
        while j1 < n and st[j1] == t:
            j1 += np.uint64(1)
        slot = np.uint64(t) % np.uint64(PLANE_SLOTS)           # its planes: made once a frame
        if plane_tri[slot] != t:
            plane_tri[slot] = t
            planes[slot, :] = bary_planes(sv, tv, clip_index, clip_bary, t)
        pl = (planes[slot, 0], planes[slot, 1], planes[slot, 2], planes[slot, 3], planes[slot, 4], planes[slot, 5],
              planes[slot, 6], planes[slot, 7], planes[slot, 8], planes[slot, 9], planes[slot, 10], planes[slot, 11],
              planes[slot, 12], planes[slot, 13])
        for j in range(j0, j0 + widen(j1 - j0)):
            b = plane_bary(pl, s[_sa(SX, j)] * SUBPIXEL + HALF, s[_sa(SY, j)] * SUBPIXEL + HALF)
            s[_sa(SB, j)], s[_sa(SB + 1, j)], s[_sa(SB + 2, j)] = b
            s[_sa(SEND, j)] = j1
        j0 = j1
    return n


@inlined
def _render_tile(k, frame, grid, target, buffers):
    """Tile k into target: its samples (tile_samples), then their colours (color_samples, _flush):
    BATCH at a time for Phong or the terms, else all at once.  buffers = (tile_samples' buffers,
    _flush's work)."""
    tile, work = buffers
    samples, shading = tile[3], frame[1].params[SHADING]
    n = tile_samples(k, grid, target, shading, tile)
    # BATCH at a time where the work rows need it (Phong's points, the terms' rows), else all at once
    step = np.uint64(BATCH) if shading == PHONG or target.terms.shape[1] > 0 else max(n, np.uint64(1))
    for c0 in range(np.uint64(0), n, step):
        _flush(samples, (c0, min(c0 + step, n)), work, frame, target)


@kernel
def render_tiles(frame, screen, bins, target, share):
    """Every tile: raster, then colour (frame = (geom, look, lit)), the tiles of bins.order shared
    by the workers (claim); each tile writes only its own pixels."""
    tile = (np.empty(TILE * TILE), np.empty(TILE * TILE, np.int32), np.empty(SPAN, np.int32), sample_rows(),
            np.empty((PLANE_SLOTS, 14)), np.full(PLANE_SLOTS, -1, np.int32))        # (tile_samples)
    work = (point_rows(), np.empty((BATCH, LIT_FIELDS + (target.terms.shape[1] + 3 * frame[1].lights.shape[1]
                                                         if target.terms.shape[1] > 0 else 0))))   # (_flush)
    tiles = bins.order.reshape(-1)
    i = claim(share, tiles.shape[0])
    while i >= 0:
        if tiles[i] >= 0:
            _render_tile(tiles[i], frame, (screen, bins), target, (tile, work))
        i = claim(share, tiles.shape[0])


@kernel
def raster_fragments(screen, bins, frags, share):
    """Fragments of the whole frame, frags = (face (H, W) int32 (-1 empty), bary (H, W, 3) float32
    w.r.t. the face's vertices, depth (H, W) float32 (1 where empty))."""
    face, bary, depth = frags
    height, width = face.shape
    sv, tv, sface, clip_index, clip_bary = screen.sv, screen.tv, screen.face, screen.clip_index, screen.clip_bary
    tiles = bins.order.reshape(-1)
    zb, tri = np.empty(TILE * TILE), np.empty(TILE * TILE, np.int32)
    i = claim(share, tiles.shape[0])
    while i >= 0:
        k = tiles[i]
        i = claim(share, tiles.shape[0])
        if k < 0:
            continue
        raster_tile(screen, bins, k, (width, height), (zb, tri))
        x_lo, y_lo, x_hi, y_hi = tile_rect(bins, k, width, height)
        for y in range(y_lo, y_hi + 1):
            for x in range(x_lo, x_hi + 1):
                j = (y - y_lo) * TILE + (x - x_lo)
                t = tri[j]
                face[y, x] = sface[t] if t >= 0 else -1
                b = plane_bary(bary_planes(sv, tv, clip_index, clip_bary, t), x * SUBPIXEL + HALF, y * SUBPIXEL + HALF) if t >= 0 \
                    else (0.0, 0.0, 0.0)
                bary[y, x, 0], bary[y, x, 1], bary[y, x, 2] = b
                depth[y, x] = zb[j] if t >= 0 else 1.0


@kernel
def shade_fragments(frame, frags, out, share):
    """color_samples at every covered sample of frags = (face, bary) (Fragments) into out (H, W, 3);
    an out of 3 + C columns also gets color_samples' C columns after LIT_FIELDS (the terms, and
    the probe's numbers: TERM_E..., PR_P...)."""
    face, bary = frags
    H, W = face.shape
    extra = out.shape[2] - 3
    samples, pts, col = sample_rows(), point_rows(), np.empty((BATCH, LIT_FIELDS + extra))
    s = samples
    lo, hi = claim_range(share, H, 4)
    while lo < hi:
        for y in range(lo, hi):
            n = 0
            for x in range(W):
                if face[y, x] >= 0:
                    s[_sa(SF, n)], s[_sa(SX, n)], s[_sa(SY, n)] = face[y, x], x, y
                    s[_sa(SB, n)], s[_sa(SB + 1, n)], s[_sa(SB + 2, n)] = bary[y, x, 0], bary[y, x, 1], bary[y, x, 2]
                    n += 1
                if n == BATCH or (n > 0 and x == W - 1):      # BATCH samples at a time
                    end = n
                    for j in range(n - 1, -1, -1):                # each sample's run of its face
                        if j < n - 1 and s[_sa(SF, j)] != s[_sa(SF, j + 1)]:
                            end = j + 1
                        s[_sa(SEND, j)] = end
                    color_samples(samples, (np.uint64(0), np.uint64(n)), frame, pts, col)
                    for j in range(n):
                        xx = int(s[_sa(SX, j)])
                        out[y, xx, 0], out[y, xx, 1], out[y, xx, 2] = s[_sa(SRGB, j)], s[_sa(SRGB + 1, j)], s[_sa(SRGB + 2, j)]
                        for c in range(extra):
                            out[y, xx, 3 + c] = col[j, LIT_FIELDS + c]
                    n = 0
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
