"""Closed-form checks of every lighting term (kernels.incident, specular_base, power_rows, spot_factor,
specular_factor, shade_points)
and of whole renders."""
import math

import numpy as np
import pytest

from shadelab import kernels as K
from shadelab.lights import pack_lights_world
from helpers import Light, Object, centre, matte, quad_mesh, render, scene

NO_CONE = (1.0, 0.0, 0.0)     # falloff (a, b, c): none at all


def _powered(xs, alpha, signed=False):
    """kernels.power_rows of the values xs (one work row), as a list."""
    xs = list(xs)
    w = K.point_rows()
    K.point_view(w)[K.WSPEC, :len(xs)] = xs
    K.power_rows(w, K.WSPEC, (np.uint64(0), np.uint64(len(xs))), float(alpha), signed)
    return list(K.point_view(w)[K.WSPEC, :len(xs)])


def test_power_matches_pow_and_zero_to_zero():
    xs = (0.0, 0.3, 0.999, 1.0, 1.0001)
    for a in (0.0, 1.0, 2.0, 7.0, 64.0, 200.0, 2.5, 4096.0, 5000.0):
        for x, got in zip(xs, _powered(xs, a)):
            expect = 1.0 if a == 0 else x ** a
            assert got == pytest.approx(expect, rel=1e-12, abs=1e-300), (x, a)
    assert _powered([0.0], 0.0) == [1.0]
    # whole exponents by repeated squaring: the same bits as the scalar loop x^1 x^2 x^4 ... in order
    x, a, r, b = 0.731, 37, 1.0, 0.731
    n = a
    while n:
        r, b, n = (r * b if n & 1 else r), b * b, n >> 1
    assert _powered([x], a) == [r]


def test_signed_power_is_the_real_power_of_a_negative_base():
    # the mistake clamp-after-pow: (-x)^alpha keeps or flips the sign for a whole alpha, else none (0)
    assert _powered([-0.5, 0.5], 3.0, signed=True) == pytest.approx([-0.125, 0.125])
    assert _powered([-0.5, 0.5], 4.0, signed=True) == pytest.approx([0.0625, 0.0625])
    assert _powered([-0.5, 0.5], 2.5, signed=True) == pytest.approx([0.0, 0.5 ** 2.5])
    assert _powered([-0.5], 0.0, signed=True) == [1.0]
    assert _powered([-0.5], 3.0, signed=False) == [0.0]       # unsigned: no power of a negative base


def _attenuation(a, b, c, d, dist_scale=1.0):
    """A of a point light at distance d (along +z) from the origin, by kernels.incident."""
    l, att, cos_axis, dw = K.incident(K.POINT, (0.0, 0.0, d), (0.0, 0.0, -1.0), (a, b, c), (0.0, 0.0, 0.0),
                                      dist_scale, 0)
    assert l == pytest.approx((0.0, 0.0, 1.0)) and cos_axis == 1.0
    assert dw == pytest.approx(d * dist_scale)               # d in world units, as the probe reports it
    return att


def test_attenuation_at_known_distances():
    assert _attenuation(1.0, 0.0, 0.0, 5.0) == 1.0
    assert _attenuation(0.5, 0.25, 0.125, 1.0) == pytest.approx(1 / 0.875)
    assert _attenuation(1.0, 0.5, 0.25, 2.0) == pytest.approx(1 / 3.0)
    assert _attenuation(1.0, 0.5, 0.25, 1.0, dist_scale=2.0) == pytest.approx(1 / 3.0)   # d in world units
    # directional lights ignore attenuation: l = -direction
    l, att, cos_axis, dw = K.incident(K.DIRECTIONAL, (0.0, 0.0, 0.0), (0.0, -0.6, -0.8), (0.5, 1.0, 1.0),
                                      (3.0, 1.0, 2.0), 1.0, 0)
    assert l == pytest.approx((0.0, 0.6, 0.8)) and att == 1.0 and cos_axis == 1.0 and dw == 0.0


def _spot(angle, cos_cutoff, exponent):
    """The spot factor at a point `angle` degrees off the axis of a spot at the origin shining along -z
    (kernels.incident's cosine, raised by power_rows, then spot_factor)."""
    a = math.radians(angle)
    p = (math.sin(a), 0.0, -math.cos(a))
    cos_axis = K.incident(K.SPOT, (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), (1.0, 0.0, 0.0), p, 1.0, 0)[2]
    return K.spot_factor(cos_axis, _powered([max(cos_axis, 0.0)], exponent)[0], cos_cutoff)


def test_spot_factor_inside_outside_and_exponent():
    c30 = math.cos(math.radians(30))
    assert _spot(29, c30, 0.0) == 1.0
    assert _spot(31, c30, 0.0) == 0.0
    assert _spot(math.degrees(math.acos(0.9)), c30, 3.0) == pytest.approx(0.9 ** 3)
    assert _spot(120, -2.0, 0.0) == 1.0      # 180 degrees: no cone, s^0 = 1
    assert _spot(120, -2.0, 2.0) == 0.0      # behind: max(s, 0)^e


def _specular(n, l, v, dot_nl, alpha, blinn):
    """S as shade_points makes it: specular_base, raised by power_rows, then specular_factor."""
    base = K.specular_base(n, l, v, dot_nl, blinn, 0)
    return K.specular_factor(_powered([base], alpha)[0], dot_nl, 0)


def test_specular_zero_where_light_is_behind():
    n, v = (0.0, 0.0, 1.0), (0.0, 0.0, 1.0)
    behind = (0.0, math.sqrt(1 - 0.01 ** 2), -0.01)
    for blinn in (False, True):
        assert _specular(n, behind, v, -0.01, 10.0, blinn) == 0.0
        assert _specular(n, (1.0, 0.0, 0.0), v, 0.0, 0.0, blinn) == 0.0     # n.l = 0: none
        l = (0.6, 0.0, 0.8)
        assert _specular(n, l, v, 0.8, 0.0, blinn) == 1.0          # 0^0 = 1 only where n.l > 0
    # Phong: r = 2 (n.l) n - l = (-0.6, 0, 0.8); Blinn-Phong: h = normalize(l + v)
    assert _specular(n, (0.6, 0.0, 0.8), v, 0.8, 3.0, False) == pytest.approx(0.8 ** 3)
    assert _specular(n, (0.6, 0.0, 0.8), v, 0.8, 3.0, True) == pytest.approx((1.8 / math.hypot(0.6, 1.8)) ** 3)


def _reference(p, n, back, eye, local, lights, mat, params, dist_scale):
    """The contract's lighting ("Lighting, exactly") in NumPy, per point: (untextured, textured) rgb."""
    nn = n / np.linalg.norm(n, axis=1, keepdims=True) * np.where(back, -1.0, 1.0)[:, None]
    v = eye - p if local else np.broadcast_to(eye, p.shape)
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    amb, dif, spe = (np.zeros_like(p) for _ in range(3))
    for row in lights:
        kind, pos, dirn = row[K.TYPE], row[K.POS:K.POS + 3], row[K.DIR:K.DIR + 3]
        if kind == K.DIRECTIONAL:
            l, att, s = np.broadcast_to(-dirn, p.shape), np.ones(len(p)), np.ones(len(p))
        else:
            d = np.linalg.norm(pos - p, axis=1)
            l = (pos - p) / d[:, None]
            a, b, c = row[K.ATT:K.ATT + 3]
            att = 1.0 / (a + b * d * dist_scale + c * (d * dist_scale) ** 2)
            s = np.ones(len(p))
            if kind == K.SPOT:
                cos_sl = -(l @ dirn)
                s = np.where(cos_sl < row[K.COS_CUTOFF], 0.0, np.maximum(cos_sl, 0.0) ** row[K.SPOT_EXP])
        nl = np.sum(nn * l, axis=1)
        if params[K.BLINN]:
            h = (l + v) / np.linalg.norm(l + v, axis=1, keepdims=True)
            base = np.sum(nn * h, axis=1)
        else:
            base = np.sum((2 * nl[:, None] * nn - l) * v, axis=1)
        alpha = mat[K.SHININESS]
        S = np.where(nl > 0, np.maximum(base, 0.0) ** alpha if alpha else 1.0, 0.0)
        fa = att * s if params[K.ATT_AMBIENT] else 1.0
        amb += np.outer(fa * np.ones(len(p)), row[K.AMB:K.AMB + 3])
        dif += np.outer(att * s * np.maximum(nl, 0.0), row[K.DIF:K.DIF + 3])
        spe += np.outer(att * s * S, row[K.SPE:K.SPE + 3])
    ka, kd, ks, ke = (mat[c:c + 3] for c in (K.KA, K.KD, K.KS, K.KE))
    g = params[K.GLOBAL_AMBIENT:K.GLOBAL_AMBIENT + 3]
    return ke + ks * spe, ka * g + ka * amb + kd * dif


@pytest.mark.parametrize("blinn,local,att_amb", [(1, 1, 0), (0, 1, 1), (1, 0, 1), (0, 0, 0)])
def test_shade_points_is_the_contract_for_every_light_type(blinn, local, att_amb):
    """kernels.shade_points (the one lighting function of every path) against the contract's equations
    in NumPy, on random points, normals (any length, some lit from behind) and materials."""
    rng = np.random.default_rng(7 + 2 * blinn + local)
    lights = pack_lights_world([
        Light(type="directional", direction=(0.3, -1, -0.5), ambient=(0.1, 0.2, 0.05)),
        Light(type="point", position=(1, 2, 3), attenuation=(0.5, 0.2, 0.05), diffuse=(0.9, 0.5, 0.2)),
        Light(type="point", position=(-2, 1, 1), ambient=(0.05, 0.0, 0.1)),
        Light(type="spot", position=(0, 3, 0), direction=(0, -1, 0.2), spot_cutoff=40, spot_exponent=3),
        Light(type="spot", position=(1, 1, 2), direction=(-1, -1, -2), spot_cutoff=25, spot_exponent=2.5)])
    m = 61
    p = rng.uniform(-1, 1, (m, 3))
    n = rng.normal(size=(m, 3)) * rng.uniform(0.2, 3.0, (m, 1))
    back = rng.random(m) < 0.3
    eye = np.array([0.5, 1.0, 4.0]) if local else np.array([0.0, 0.6, 0.8])
    params = np.zeros(K.PARAM_FIELDS)
    params[K.BLINN], params[K.LOCAL_VIEWER], params[K.ATT_AMBIENT] = blinn, local, att_amb
    params[K.GLOBAL_AMBIENT:K.GLOBAL_AMBIENT + 3] = (0.05, 0.1, 0.02)
    params[K.TERMS:K.TERMS + 5] = 1.0
    params[K.ONLY_LIGHT] = -1
    objs = np.zeros((1, K.OBJ_FIELDS))
    objs[0, K.OV:K.OV + 3], objs[0, K.OSCALE] = eye, 1.3
    pts = K.point_rows()
    rows = K.point_view(pts)
    rows[K.PP:K.PP + 3, :m], rows[K.PN:K.PN + 3, :m], rows[K.PBACK, :m] = p.T, n.T, back
    rows[K.PW, :m] = 1.0
    for alpha in (0.0, 1.0, 32.0, 7.5, 5000.0):
        mat = rng.uniform(0, 1, K.MAT_FIELDS)
        mat[K.SHININESS] = alpha
        mat[K.DIFFUSE_MAP] = mat[K.NORMAL_MAP] = -1
        look = K.Look(mat[None].copy(), lights[None].copy(), objs, params, np.zeros((1, 3), np.float32),
                      np.zeros((0, 3), np.int64))
        out = np.full((m, K.LIT_FIELDS), np.nan)
        K.shade_points(pts, m, look, out)
        untextured, textured = _reference(p, n, back, eye, local, lights, mat, params, 1.3)
        np.testing.assert_allclose(out[:, :3], untextured, rtol=1e-9, atol=1e-12, err_msg=f"alpha {alpha}")
        np.testing.assert_allclose(out[:, 3:], textured, rtol=1e-9, atol=1e-12, err_msg=f"alpha {alpha}")
        if alpha == 32.0:            # the uncompiled Python is the same function
            slow = np.full((m, K.LIT_FIELDS), np.nan)
            K.shade_points.py_func(pts, m, look, slow)
            np.testing.assert_allclose(slow, out, rtol=1e-12, atol=1e-15)
    assert (untextured > 0.01).any() and (textured > 0.01).any()


def test_45_degrees_gives_one_over_sqrt2():
    lights = pack_lights_world([Light(type="directional", direction=(0, -1, -1))])
    mat = np.zeros((1, K.MAT_FIELDS))
    mat[0, K.KD:K.KD + 3] = 1.0
    mat[0, K.DIFFUSE_MAP] = mat[0, K.NORMAL_MAP] = -1
    params = np.zeros(K.PARAM_FIELDS)
    params[K.TERMS:K.TERMS + 5] = 1.0
    params[K.ONLY_LIGHT] = -1
    objs = np.array([[0.0, 0.0, 1.0, 1.0]])
    pts = K.point_rows()
    K.point_view(pts)[K.PN + 2, 0] = K.point_view(pts)[K.PW, 0] = 1.0
    out = np.empty((1, K.LIT_FIELDS))
    K.shade_points(pts, 1, K.Look(mat, lights[None].copy(), objs, params, np.zeros((1, 3), np.float32),
                                  np.zeros((0, 3), np.int64)), out)
    assert out[0, 3] == pytest.approx(1 / math.sqrt(2)) and out[0, 0] == 0.0


def test_plane_under_directional_light_render():
    # light travelling along (0, -1, -1): 45 degrees to the plane's normal +Z
    sc = scene([Object(mesh=quad_mesh(), material=matte(kd=0.6, ka=0.5))],
               [Light(type="directional", direction=(0, -1, -1), ambient=(0.2, 0.2, 0.2))],
               global_ambient=(0.1, 0.1, 0.1))
    img = render(sc)
    expect = 0.6 / math.sqrt(2) + 0.5 * (0.2 + 0.1)
    assert np.allclose(img[4:-4, 4:-4], expect, atol=1e-6)


def test_point_light_attenuation_on_the_plane():
    for att, d in (((1.0, 0.0, 0.0), 2.0), ((0.5, 0.3, 0.2), 2.0), ((1.0, 0.0, 1.0), 1.5)):
        sc = scene([Object(mesh=quad_mesh(n=4), material=matte(kd=1.0))],
                   [Light(type="point", position=(0, 0, d), attenuation=att)], size=(33, 33))
        got = centre(render(sc))[0]
        a, b, c = att
        assert got == pytest.approx(min(1.0, 1.0 / (a + b * d + c * d * d)), abs=2e-3)


def test_spot_cone_inside_and_outside():
    # spot straight down onto the plane from height 1: the cone of 30 degrees has radius tan(30)
    sc = scene([Object(mesh=quad_mesh(n=8), material=matte(kd=1.0))],
               [Light(type="spot", position=(0, 0, 1), direction=(0, 0, -1), spot_cutoff=30, spot_exponent=0)],
               size=(64, 64))
    img = render(sc)[:, :, 0]
    r = math.tan(math.radians(30))
    xs = (np.arange(64) + 0.5) / 32 - 1
    X, Y = np.meshgrid(xs, -xs)
    rad = np.hypot(X, Y)
    assert np.all(img[rad < r - 0.05] > 0.4)
    assert np.all(img[rad > r + 0.05] == 0.0)
    inside = rad < r - 0.05
    cos_t = 1 / np.sqrt(1 + rad ** 2)
    assert np.allclose(img[inside], cos_t[inside], atol=2e-3)   # no attenuation: n.l = cos
