"""The lighting equations of the contract, written once as small Numba functions.

All vectors are unit length, in one common frame, pointing away from the surface
point p: n (normal), l (to the light), v (to the viewer), r = 2 (n.l) n - l,
h = normalize(l + v).  The per-face, per-vertex and per-pixel paths and the slow
reference all call these same functions (they are callable from Python too).

Material rows (MAT_FIELDS floats): KA rgb, KD rgb, KS rgb, SHININESS (the exponent
actually used: alpha, or 4 alpha for blinn_exponent = "matched"), KE rgb,
DIFFUSE_MAP, NORMAL_MAP (texture ids, -1 = none).
Params (PARAM_FIELDS floats): BLINN (1 = blinn-phong), LOCAL_VIEWER, ATT_AMBIENT,
GLOBAL_AMBIENT rgb.
"""
from __future__ import annotations

import math

from numba import njit

from .lights import ATT, AMB, COS_CUTOFF, DIF, DIR, DIRECTIONAL, POS, SPE, SPOT, SPOT_EXP, TYPE

KA, KD, KS, SHININESS, KE, DIFFUSE_MAP, NORMAL_MAP = 0, 3, 6, 9, 10, 13, 14
MAT_FIELDS = 15
BLINN, LOCAL_VIEWER, ATT_AMBIENT, GLOBAL_AMBIENT = 0, 1, 2, 3
PARAM_FIELDS = 6

# exponents that are whole numbers up to this are raised by repeated squaring (exact to ~1 ulp per step)
_MAX_INT_EXPONENT = 4096


@njit(cache=True, inline="always")
def power(x, alpha):
    """x ** alpha for x >= 0, with 0 ** 0 = 1; by squaring when alpha is a small whole number."""
    if alpha == 0.0:
        return 1.0
    if x <= 0.0:
        return 0.0
    if alpha <= _MAX_INT_EXPONENT and alpha == math.floor(alpha):
        n = int(alpha)
        result = 1.0
        base = x
        while n > 0:
            if n & 1:
                result *= base
            base *= base
            n >>= 1
        return result
    return x ** alpha


@njit(cache=True, inline="always")
def attenuation(a, b, c, d):
    """1 / (a + b d + c d^2)."""
    return 1.0 / (a + b * d + c * d * d)


@njit(cache=True, inline="always")
def spot_factor(dot_sl, cos_cutoff, exponent):
    """dot_sl = -l . spot direction.  0 outside the cone, else max(dot_sl, 0) ** exponent."""
    if dot_sl < cos_cutoff:
        return 0.0
    return power(max(dot_sl, 0.0), exponent)


@njit(cache=True, inline="always")
def lambert(dot_nl):
    return max(dot_nl, 0.0)


@njit(cache=True, inline="always")
def normalize3(x, y, z):
    """(x, y, z) / |(x, y, z)|; the zero vector stays zero."""
    n = math.sqrt(x * x + y * y + z * z)
    if n > 0.0:
        inv = 1.0 / n
        return x * inv, y * inv, z * inv
    return 0.0, 0.0, 0.0


@njit(cache=True, inline="always")
def toward_light(light, px, py, pz, dist_scale):
    """Geometry of a point or spot light at p: (l unit towards the light, A attenuation, -l . spot dir).

    d is measured in world units: dist_scale converts the frame's lengths to world
    lengths (the cube root of the frame's volume scale; 1 for world, eye, tangent).
    """
    dx, dy, dz = light[POS] - px, light[POS + 1] - py, light[POS + 2] - pz
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    inv = 1.0 / d if d > 0.0 else 0.0
    lx, ly, lz = dx * inv, dy * inv, dz * inv
    a = 1.0 if (light[ATT] == 1.0 and light[ATT + 1] == 0.0 and light[ATT + 2] == 0.0) else \
        attenuation(light[ATT], light[ATT + 1], light[ATT + 2], d * dist_scale)
    dot_sl = -(lx * light[DIR] + ly * light[DIR + 1] + lz * light[DIR + 2])
    return lx, ly, lz, a, dot_sl


@njit(cache=True, inline="always")
def incident(light, px, py, pz, dist_scale):
    """Light arriving at p: (l unit towards the light, A attenuation, spot factor)."""
    if light[TYPE] == DIRECTIONAL:
        lx, ly, lz = -light[DIR], -light[DIR + 1], -light[DIR + 2]
        return lx, ly, lz, 1.0, 1.0
    lx, ly, lz, a, dot_sl = toward_light(light, px, py, pz, dist_scale)
    s = 1.0
    if light[TYPE] == SPOT:
        s = spot_factor(dot_sl, light[COS_CUTOFF], light[SPOT_EXP])
    return lx, ly, lz, a, s


@njit(cache=True, inline="always")
def phong_spec(dot_nl, dot_rv, alpha):
    """Phong's specular factor S: 0 where n.l <= 0, else max(r.v, 0) ** alpha."""
    if dot_nl <= 0.0:
        return 0.0
    return power(max(dot_rv, 0.0), alpha)


@njit(cache=True, inline="always")
def blinn_phong_spec(dot_nl, dot_nh, alpha):
    """Blinn-Phong's specular factor S: 0 where n.l <= 0, else max(n.h, 0) ** alpha."""
    if dot_nl <= 0.0:
        return 0.0
    return power(max(dot_nh, 0.0), alpha)


@njit(cache=True, inline="always")
def half_vector_dot(nx, ny, nz, lx, ly, lz, vx, vy, vz):
    """n . h with h = normalize(l + v)."""
    hx, hy, hz = normalize3(lx + vx, ly + vy, lz + vz)
    return nx * hx + ny * hy + nz * hz


@njit(cache=True, inline="always")
def reflect_dot(dot_nl, nx, ny, nz, lx, ly, lz, vx, vy, vz):
    """r . v with r = 2 (n.l) n - l."""
    rx, ry, rz = 2.0 * dot_nl * nx - lx, 2.0 * dot_nl * ny - ly, 2.0 * dot_nl * nz - lz
    return rx * vx + ry * vy + rz * vz


@njit(cache=True, inline="always")
def light_terms(light, px, py, pz, nx, ny, nz, vx, vy, vz, alpha, blinn, att_ambient, dist_scale):
    """One light's (ambient, diffuse, specular) factors at p, before the material colours.

    Returns (fa, fd_r, fd_g, fd_b, fs_r, fs_g, fs_b) such that ambient_i = k_a * L_a * fa,
    diffuse_i = k_d * (fd), specular_i = k_s * (fs).
    """
    lx, ly, lz, a, s = incident(light, px, py, pz, dist_scale)
    fa = a * s if att_ambient else 1.0
    dot_nl = nx * lx + ny * ly + nz * lz
    if blinn:
        spec = blinn_phong_spec(dot_nl, half_vector_dot(nx, ny, nz, lx, ly, lz, vx, vy, vz), alpha)
    else:
        spec = phong_spec(dot_nl, reflect_dot(dot_nl, nx, ny, nz, lx, ly, lz, vx, vy, vz), alpha)
    kd = a * s * lambert(dot_nl)
    ks = a * s * spec
    return (fa, kd * light[DIF], kd * light[DIF + 1], kd * light[DIF + 2],
            ks * light[SPE], ks * light[SPE + 1], ks * light[SPE + 2])


@njit(cache=True, inline="always")
def view_vector(px, py, pz, view, local):
    """v: towards the eye at position ``view`` (local viewer) or the constant unit ``view`` (infinite)."""
    if local:
        return normalize3(view[0] - px, view[1] - py, view[2] - pz)
    return view[0], view[1], view[2]


@njit(cache=True, inline="always")
def shade_point(px, py, pz, nx, ny, nz, view, lights, mat, params, dist_scale):
    """The whole local illumination model at one point, split for texturing.

    Returns (emission rgb, ambient+diffuse rgb, specular rgb): the colour is
    emission + ambient_diffuse + specular, and a diffuse map's texel t gives
    emission + t * ambient_diffuse + specular (the model is linear in k_a and k_d).
    """
    vx, vy, vz = view_vector(px, py, pz, view, params[LOCAL_VIEWER] != 0.0)
    blinn = params[BLINN] != 0.0
    att_amb = params[ATT_AMBIENT] != 0.0
    alpha = mat[SHININESS]
    amb_r = params[GLOBAL_AMBIENT]
    amb_g = params[GLOBAL_AMBIENT + 1]
    amb_b = params[GLOBAL_AMBIENT + 2]
    dr = dg = db = 0.0
    sr = sg = sb = 0.0
    for i in range(lights.shape[0]):
        lt = lights[i]
        fa, fdr, fdg, fdb, fsr, fsg, fsb = light_terms(lt, px, py, pz, nx, ny, nz, vx, vy, vz,
                                                       alpha, blinn, att_amb, dist_scale)
        amb_r += lt[AMB] * fa
        amb_g += lt[AMB + 1] * fa
        amb_b += lt[AMB + 2] * fa
        dr += fdr
        dg += fdg
        db += fdb
        sr += fsr
        sg += fsg
        sb += fsb
    return (mat[KE], mat[KE + 1], mat[KE + 2],
            mat[KA] * amb_r + mat[KD] * dr, mat[KA + 1] * amb_g + mat[KD + 1] * dg,
            mat[KA + 2] * amb_b + mat[KD + 2] * db,
            mat[KS] * sr, mat[KS + 1] * sg, mat[KS + 2] * sb)


# --- the same model for a batch of points, in structure-of-arrays form ----------------------
# Each loop below runs one step of shade_point for every point of the batch, so LLVM can
# vectorize it; every point sees the very same operations in the same order as in
# shade_point (tests check the two agree bit for bit).  Rows of ``tmp``:
_VX, _LX, _A, _S, _BASE, _SPEC, _DOT = 0, 3, 6, 7, 8, 9, 10
BATCH_ROWS = 11


@njit(cache=True, inline="always")
def power_batch(m, x, alpha, out):
    """out[j] = power(x[j], alpha) for j < m and x[j] >= 0 (x is overwritten): the squarings
    of power() done one pass at a time over the batch."""
    if alpha == 0.0:
        for j in range(m):
            out[j] = 1.0
        return
    if alpha <= _MAX_INT_EXPONENT and alpha == math.floor(alpha):
        n = int(alpha)
        for j in range(m):
            out[j] = 1.0
        while n > 0:
            if n & 1:
                for j in range(m):
                    out[j] *= x[j]
            n >>= 1
            if n > 0:
                for j in range(m):
                    x[j] *= x[j]
        return
    for j in range(m):
        out[j] = power(x[j], alpha)


@njit(cache=True, inline="always")
def shade_batch(m, pos, nrm, view, lights, mat, params, dist_scale, out, tmp):
    """shade_point at m points at once.

    pos, nrm: (3, >= m) positions and unit normals, one row per component, in the lighting
    frame of ``view`` and ``lights`` (as shade_point).  out: (9, >= m) rows emission rgb,
    ambient+diffuse rgb, specular rgb.  tmp: (BATCH_ROWS, >= m) scratch.
    (Whole 2-d arrays are indexed, not row views: fewer pointers lets LLVM vectorize.)
    """
    local = params[LOCAL_VIEWER] != 0.0
    blinn = params[BLINN] != 0.0
    att_amb = params[ATT_AMBIENT] != 0.0
    alpha = mat[SHININESS]
    for j in range(m):
        tmp[_VX, j], tmp[_VX + 1, j], tmp[_VX + 2, j] = view_vector(pos[0, j], pos[1, j], pos[2, j], view, local)
    for c in range(3):          # accumulators: ambient in out[3:6], diffuse in out[6:9], specular in out[0:3]
        g = params[GLOBAL_AMBIENT + c]
        for j in range(m):
            out[3 + c, j] = g
            out[6 + c, j] = 0.0
            out[c, j] = 0.0
    for i in range(lights.shape[0]):
        lt = lights[i]
        if lt[TYPE] == DIRECTIONAL:
            for j in range(m):
                tmp[_LX, j], tmp[_LX + 1, j], tmp[_LX + 2, j] = -lt[DIR], -lt[DIR + 1], -lt[DIR + 2]
                tmp[_A, j] = 1.0
                tmp[_S, j] = 1.0
        else:
            for j in range(m):
                tmp[_LX, j], tmp[_LX + 1, j], tmp[_LX + 2, j], tmp[_A, j], tmp[_DOT, j] = toward_light(
                    lt, pos[0, j], pos[1, j], pos[2, j], dist_scale)
                tmp[_S, j] = 1.0
            if lt[TYPE] == SPOT:                       # spot_factor, a pass at a time
                cut = lt[COS_CUTOFF]
                for j in range(m):
                    tmp[_BASE, j] = max(tmp[_DOT, j], 0.0)
                power_batch(m, tmp[_BASE], lt[SPOT_EXP], tmp[_SPEC])
                for j in range(m):
                    tmp[_S, j] = 0.0 if tmp[_DOT, j] < cut else tmp[_SPEC, j]
        for j in range(m):
            tmp[_DOT, j] = nrm[0, j] * tmp[_LX, j] + nrm[1, j] * tmp[_LX + 1, j] + nrm[2, j] * tmp[_LX + 2, j]
        # phong_spec / blinn_phong_spec: max(., 0) ** alpha, and 0 where n.l <= 0 (below)
        if blinn:
            for j in range(m):
                tmp[_BASE, j] = max(half_vector_dot(nrm[0, j], nrm[1, j], nrm[2, j], tmp[_LX, j], tmp[_LX + 1, j],
                                                    tmp[_LX + 2, j], tmp[_VX, j], tmp[_VX + 1, j], tmp[_VX + 2, j]), 0.0)
        else:
            for j in range(m):
                tmp[_BASE, j] = max(reflect_dot(tmp[_DOT, j], nrm[0, j], nrm[1, j], nrm[2, j], tmp[_LX, j],
                                                tmp[_LX + 1, j], tmp[_LX + 2, j], tmp[_VX, j], tmp[_VX + 1, j],
                                                tmp[_VX + 2, j]), 0.0)
        power_batch(m, tmp[_BASE], alpha, tmp[_SPEC])
        for j in range(m):
            a_s = tmp[_A, j] * tmp[_S, j]
            dot_nl = tmp[_DOT, j]
            fa = a_s if att_amb else 1.0
            kd = a_s * lambert(dot_nl)
            ks = a_s * (0.0 if dot_nl <= 0.0 else tmp[_SPEC, j])
            out[3, j] += lt[AMB] * fa
            out[4, j] += lt[AMB + 1] * fa
            out[5, j] += lt[AMB + 2] * fa
            out[6, j] += kd * lt[DIF]
            out[7, j] += kd * lt[DIF + 1]
            out[8, j] += kd * lt[DIF + 2]
            out[0, j] += ks * lt[SPE]
            out[1, j] += ks * lt[SPE + 1]
            out[2, j] += ks * lt[SPE + 2]
    for c in range(3):
        ka, kd, ks, ke = mat[KA + c], mat[KD + c], mat[KS + c], mat[KE + c]
        for j in range(m):
            sc = out[c, j]
            out[3 + c, j] = ka * out[3 + c, j] + kd * out[6 + c, j]
            out[6 + c, j] = ks * sc
            out[c, j] = ke
