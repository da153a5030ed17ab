"""Closed-form checks of every lighting term (lighting.py) and of whole renders."""
import math

import numpy as np
import pytest

from shadelab import lighting as L
from shadelab.lights import pack_lights_world
from helpers import Light, Object, centre, matte, quad_mesh, render, scene


def test_power_matches_pow_and_zero_to_zero():
    for x in (0.0, 0.3, 0.999, 1.0):
        for a in (0.0, 1.0, 2.0, 7.0, 64.0, 200.0, 2.5, 4096.0, 5000.0):
            expect = 1.0 if a == 0 else x ** a
            assert L.power(x, a) == pytest.approx(expect, rel=1e-12, abs=1e-300)
    assert L.power(0.0, 0.0) == 1.0


def test_attenuation_at_known_distances():
    assert L.attenuation(1.0, 0.0, 0.0, 5.0) == 1.0
    assert L.attenuation(0.5, 0.25, 0.125, 1.0) == pytest.approx(1 / 0.875)
    assert L.attenuation(1.0, 0.5, 0.25, 2.0) == pytest.approx(1 / 3.0)


def test_spot_factor_inside_outside_and_exponent():
    c30 = math.cos(math.radians(30))
    assert L.spot_factor(math.cos(math.radians(29)), c30, 0.0) == 1.0
    assert L.spot_factor(math.cos(math.radians(31)), c30, 0.0) == 0.0
    assert L.spot_factor(0.9, c30, 3.0) == pytest.approx(0.9 ** 3)
    assert L.spot_factor(-0.5, -2.0, 0.0) == 1.0      # 180 degrees: no cone, s^0 = 1
    assert L.spot_factor(-0.5, -2.0, 2.0) == 0.0      # behind: max(s, 0)^e


def test_specular_zero_where_light_is_behind():
    assert L.phong_spec(-0.01, 1.0, 10.0) == 0.0
    assert L.blinn_phong_spec(0.0, 1.0, 0.0) == 0.0
    assert L.blinn_phong_spec(0.5, 1.0, 0.0) == 1.0   # 0^0 = 1 only where n.l > 0


@pytest.mark.parametrize("blinn,local,att_amb", [(1, 1, 0), (0, 1, 1), (1, 0, 1), (0, 0, 0)])
def test_batch_equals_shade_point_bit_for_bit(blinn, local, att_amb):
    """lighting.shade_batch (the vectorized per-pixel path) is shade_point, to the last bit."""
    rng = np.random.default_rng(7 + 2 * blinn + local)
    lights = pack_lights_world([
        Light(type="directional", direction=(0.3, -1, -0.5), ambient=(0.1, 0.2, 0.05)),
        Light(type="point", position=(1, 2, 3), attenuation=(0.5, 0.2, 0.05), diffuse=(0.9, 0.5, 0.2)),
        Light(type="point", position=(-2, 1, 1)),
        Light(type="spot", position=(0, 3, 0), direction=(0, -1, 0.2), spot_cutoff=40, spot_exponent=3),
        Light(type="spot", position=(1, 1, 2), direction=(-1, -1, -2), spot_cutoff=25, spot_exponent=2.5)])
    m = 61
    pos = rng.uniform(-1, 1, (3, m))
    nrm = rng.normal(size=(3, m))
    nrm /= np.linalg.norm(nrm, axis=0)
    params = np.array([blinn, local, att_amb, 0.05, 0.1, 0.02], np.float64)
    view = np.array([0.5, 1.0, 4.0]) if local else np.array([0.0, 0.6, 0.8])
    for alpha in (0.0, 1.0, 32.0, 7.5, 5000.0):
        mat = rng.uniform(0, 1, L.MAT_FIELDS)
        mat[L.SHININESS] = alpha
        mat[L.DIFFUSE_MAP] = mat[L.NORMAL_MAP] = -1
        out = np.empty((9, m))
        L.shade_batch(m, pos, nrm, view, lights, mat, params, 1.3, out, np.empty((L.BATCH_ROWS, m)))
        for j in range(m):
            one = L.shade_point(*pos[:, j], *nrm[:, j], view, lights, mat, params, 1.3)
            assert tuple(out[:, j]) == one, (alpha, j)


def _point(params):
    lights = pack_lights_world([Light(type="directional", direction=(0, -1, -1))])
    mat = np.zeros(L.MAT_FIELDS)
    mat[L.KD:L.KD + 3] = 1.0
    return lights, mat


def test_45_degrees_gives_one_over_sqrt2():
    lights, mat = _point(None)
    params = np.zeros(L.PARAM_FIELDS)
    res = L.shade_point(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, np.array([0.0, 0.0, 1.0]), lights, mat, params, 1.0)
    assert res[3] == pytest.approx(1 / math.sqrt(2))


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
