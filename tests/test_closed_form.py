"""Closed-form checks of the lighting model on both backends ("Lighting, exactly" in the contract):
Phong (r.v) and Blinn-Phong (n.h) specular at known angles, blinn_exponent = "matched", 0^0 = 1 and the
n.l <= 0 cut-off, a point and a spot light with attenuation per pixel, and the normal matrix under
non-uniform scale (a tilted plane, exactly, and a sphere scaled (1, 3, 1), whose normals are the
ellipsoid's).  Expected values are computed here in NumPy from the contract's formulas; images are
compared as the float32 linear values render() returns.  GL cases skip where no context can be made.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Mesh, Object, RenderSettings, Scene

from contract_numpy import BACKENDS, normalize, plane_mesh, require_backend, unit_camera, unit_pixel_centres

SHADINGS = (("flat", "face"), ("flat", "provoking"), ("gouraud", "face"), ("phong", "face"))
MODELS = (("phong", "same"), ("blinn-phong", "same"), ("blinn-phong", "matched"))
KS = np.array([1.0, 0.6, 0.3])
LS = np.array([1.0, 1.0, 0.5])


def specular_closed_form(theta: float, phi: float, alpha: float, lighting: str, exponent: str) -> np.ndarray:
    """k_s L_s S for n = +z, a directional light from angle theta (degrees from n, towards +x) and an
    infinite viewer at angle phi (towards +x; a negative phi is on the other side of n)."""
    t, p = math.radians(theta), math.radians(phi)
    n, l, v = np.array([0, 0, 1.0]), np.array([math.sin(t), 0, math.cos(t)]), np.array([math.sin(p), 0, math.cos(p)])
    if n @ l <= 0:
        s = 0.0
    elif lighting == "phong":
        r = 2 * (n @ l) * n - l
        s = max(r @ v, 0.0) ** alpha                    # Python: 0.0 ** 0 == 1.0, as the contract says
    else:
        h = normalize(l + v)
        s = max(n @ h, 0.0) ** (alpha * (4 if exponent == "matched" else 1))
    return KS * LS * s


# (theta, phi, alpha): the light's and the viewer's angles from the normal, the exponent
SPECULAR_CASES = [(0, 0, 7), (30, 0, 2), (60, 0, 2.5), (45, 20, 1), (60, 60, 0), (60, 60, 2), (80, -30, 3),
                  (100, 0, 0), (100, 0, 4), (30, -50, 12)]


def _specular_scene(theta, phi, alpha, lighting, exponent, shading, flat_normal) -> Scene:
    t, p = math.radians(theta), math.radians(phi)
    eye = (3 * math.sin(p), 0.0, 3 * math.cos(p))
    cam = Camera(eye=eye, target=(0, 0, 0), projection="orthographic", height=1.0, near=0.5, far=10.0)
    mat = Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), specular=tuple(KS), shininess=alpha)
    light = Light(type="directional", direction=(-math.sin(t), 0.0, -math.cos(t)), diffuse=(1, 1, 1),
                  specular=tuple(LS), attenuation=(1, 2, 3))          # directional lights ignore attenuation
    return Scene(objects=(Object(mesh=plane_mesh(2, 8.0), material=mat),), lights=(light,), camera=cam,
                 image=ImageSettings(width=8, height=8, background=(0.5, 0.5, 0.5)),
                 render=RenderSettings(shading=shading, flat_normal=flat_normal, lighting=lighting,
                                       blinn_exponent=exponent, viewer="infinite"))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("lighting,exponent", MODELS)
@pytest.mark.parametrize("shading,flat_normal", SHADINGS)
def test_specular_at_known_angles(backend, lighting, exponent, shading, flat_normal):
    require_backend(backend)
    for theta, phi, alpha in SPECULAR_CASES:
        img = shadelab.render(_specular_scene(theta, phi, alpha, lighting, exponent, shading, flat_normal),
                              backend=backend)
        expected = specular_closed_form(theta, phi, alpha, lighting, exponent)
        assert np.abs(img - expected).max() < 2e-5, ((theta, phi, alpha), img[4, 4], expected)


def test_specular_cases_tell_the_models_apart():
    """The cases above separate Phong from Blinn-Phong, Blinn-Phong "same" from "matched" (which is
    meant to come close to Phong), and 0^0 = 1 from 0."""
    for theta, phi, alpha in [(30, 0, 2), (60, 0, 2.5)]:
        phong, same, matched = (specular_closed_form(theta, phi, alpha, *m)[0] for m in MODELS)
        assert abs(phong - same) > 0.05 and abs(same - matched) > 0.05
    assert specular_closed_form(60, 60, 0, "phong", "same")[0] == 1.0      # r.v = -0.5 < 0, alpha = 0
    assert specular_closed_form(60, 60, 2, "phong", "same")[0] == 0.0
    assert specular_closed_form(100, 0, 0, "blinn-phong", "same")[0] == 0.0  # n.l < 0 although n.h > 0


# ----------------------------------------------------------------------------- per pixel: point, spot

POINT = np.array([0.45, 0.3, 0.8])
SPOT = np.array([-0.4, -0.2, 1.1])
SPOT_DIR = np.array([0.3, 0.15, -1.0])
SPOT_CUTOFF, SPOT_EXP = 38.0, 3.0
EYE = np.array([0.0, 0.0, 3.0])
MAT = dict(ka=np.array([0.2, 0.1, 0.3]), kd=np.array([0.6, 0.7, 0.4]), ks=np.array([0.8, 0.7, 0.9]), alpha=9.0,
           ke=np.array([0.02, 0.01, 0.0]))
GLOBAL = np.array([0.05, 0.04, 0.03])


def _lit_plane_expected(lighting: str, exponent: str, attenuate_ambient: bool, W: int, H: int):
    """Per pixel of a plane z = 0 seen through unit_camera, lit per pixel (phong shading), local viewer:
    (expected (H, W, 3), mask of pixels away from the spot cone's edge)."""
    X, Y = unit_pixel_centres(W, H)
    p = np.stack([X, Y, np.zeros_like(X)], -1)
    n = np.array([0.0, 0.0, 1.0])
    v = normalize(EYE - p)
    colour = MAT["ke"] + MAT["ka"] * GLOBAL + np.zeros_like(p)
    keep = np.ones(X.shape, bool)
    lights = [(POINT, None, (1.0, 0.4, 0.3), np.array([0.05, 0.05, 0.05]), np.array([0.9, 0.8, 0.7]),
               np.array([1.0, 0.9, 0.8])),
              (SPOT, SPOT_DIR, (1.0, 0.1, 0.6), np.array([0.1, 0.08, 0.02]), np.array([0.6, 0.6, 0.9]),
               np.array([0.7, 0.7, 1.0]))]
    for pos, direction, (a, b, c), La, Ld, Ls in lights:
        to = pos - p
        d = np.linalg.norm(to, axis=-1)
        l_dir = to / d[..., None]
        A = 1.0 / (a + b * d + c * d * d)
        spot = np.ones(X.shape)
        if direction is not None:
            cos_angle = -(l_dir @ normalize(direction))
            angle = np.degrees(np.arccos(np.clip(cos_angle, -1, 1)))
            spot = np.where(angle > SPOT_CUTOFF, 0.0, np.maximum(cos_angle, 0.0) ** SPOT_EXP)
            keep &= np.abs(angle - SPOT_CUTOFF) > 0.3
        ndl = l_dir @ n
        if lighting == "phong":
            r = 2 * ndl[..., None] * n - l_dir
            s = np.maximum(np.sum(r * v, -1), 0.0) ** MAT["alpha"]
        else:
            h = normalize(l_dir + v)
            s = np.maximum(h @ n, 0.0) ** (MAT["alpha"] * (4 if exponent == "matched" else 1))
        s = np.where(ndl > 0, s, 0.0)
        amb = MAT["ka"] * La * ((A * spot)[..., None] if attenuate_ambient else 1.0)
        colour = colour + amb + (A * spot)[..., None] * (MAT["kd"] * Ld * np.maximum(ndl, 0.0)[..., None]
                                                         + MAT["ks"] * Ls * s[..., None])
    return colour, keep


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("lighting,exponent", MODELS)
@pytest.mark.parametrize("attenuate_ambient", [False, True])
def test_point_and_spot_light_per_pixel(backend, lighting, exponent, attenuate_ambient):
    require_backend(backend)
    W = H = 48
    mat = Material(ambient=tuple(MAT["ka"]), diffuse=tuple(MAT["kd"]), specular=tuple(MAT["ks"]),
                   shininess=MAT["alpha"], emission=tuple(MAT["ke"]))
    lights = (Light(type="point", position=tuple(POINT), attenuation=(1.0, 0.4, 0.3), ambient=(0.05, 0.05, 0.05),
                    diffuse=(0.9, 0.8, 0.7), specular=(1.0, 0.9, 0.8)),
              Light(type="spot", position=tuple(SPOT), direction=tuple(SPOT_DIR), spot_cutoff=SPOT_CUTOFF,
                    spot_exponent=SPOT_EXP, attenuation=(1.0, 0.1, 0.6), ambient=(0.1, 0.08, 0.02),
                    diffuse=(0.6, 0.6, 0.9), specular=(0.7, 0.7, 1.0)))
    # vertices at whole pixels (-12, 12, 36, 60): on the sub-pixel grid, so snapping moves nothing
    sc = Scene(objects=(Object(mesh=plane_mesh(3, 3.0), material=mat),), lights=lights, camera=unit_camera(),
               image=ImageSettings(width=W, height=H),
               render=RenderSettings(shading="phong", lighting=lighting, blinn_exponent=exponent, viewer="local",
                                     attenuate_ambient=attenuate_ambient, global_ambient=tuple(GLOBAL)))
    img = shadelab.render(sc, backend=backend)
    expected, keep = _lit_plane_expected(lighting, exponent, attenuate_ambient, W, H)
    expected = np.clip(expected, 0.0, 1.0)
    assert keep.mean() > 0.9 and (expected[keep] > 0.02).mean() > 0.9
    assert np.abs(img - expected)[keep].max() < 1e-5


# ----------------------------------------------------------------------------- the normal matrix

S = (1.0, 3.0, 1.0)
L_DIR = normalize(np.array([0.3, 0.8, 0.5]))           # towards the light, world space


def _tilted_quad() -> Mesh:
    """A quad through the origin with normal n_o = (1, 1, 1) / sqrt(3) given at every vertex, CCW seen along n_o."""
    n_o = normalize(np.array([1.0, 1.0, 1.0]))
    a = normalize(np.array([1.0, -1.0, 0.0]))
    b = np.cross(n_o, a)
    pos = np.array([-a - b, a - b, a + b, -a + b]) * 0.6
    return Mesh(pos, np.array([[0, 1, 2], [0, 2, 3]]), np.tile(n_o, (4, 1)))


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("space", ["world", "eye"])
@pytest.mark.parametrize("shading,flat_normal", SHADINGS)
def test_normal_matrix_non_uniform_scale_exact(backend, space, shading, flat_normal):
    """A plane with normal n_o scaled by S has the normal S^-1 n_o (normalized), not S n_o."""
    require_backend(backend)
    n_w = normalize(np.array([1.0, 1.0, 1.0]) / np.array(S))
    kd = np.array([0.9, 0.6, 0.3])
    sc = Scene(objects=(Object(mesh=_tilted_quad(), scale=S, rotate=(0, 0, 0),
                               material=Material(ambient=(0, 0, 0), diffuse=tuple(kd))),),
               lights=(Light(type="directional", direction=tuple(-L_DIR), specular=(0, 0, 0)),),
               camera=Camera(eye=(0, 0, 4), target=(0, 0, 0), projection="orthographic", height=3.0),
               image=ImageSettings(width=32, height=32, background=(0, 0, 1)),
               render=RenderSettings(shading=shading, flat_normal=flat_normal, space=space))
    img = shadelab.render(sc, backend=backend)
    covered = img[..., 2] < 0.999
    assert covered.mean() > 0.15
    expected = kd * max(n_w @ L_DIR, 0.0)
    wrong = kd * max(normalize(np.array([1.0, 1.0, 1.0]) * np.array(S)) @ L_DIR, 0.0)
    assert np.abs(expected - wrong).max() > 0.1
    assert np.abs(img[covered] - expected).max() < 2e-5


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("space", ["world", "eye"])
def test_normal_matrix_ellipsoid(backend, space):
    """A unit sphere scaled (1, 3, 1) is the ellipsoid x^2 + (y/3)^2 + z^2 = 1, whose normal at (x, y, z)
    is (x, y / 9, z) normalized; Phong shading, diffuse only, seen along -z (orthographic)."""
    require_backend(backend)
    W, H, view_h = 40, 96, 6.4
    kd = 0.8
    sc = Scene(objects=(Object(primitive="sphere", params={"rings": 48, "segments": 96}, scale=S,
                               material=Material(ambient=(0, 0, 0), diffuse=(kd, kd, kd))),),
               lights=(Light(type="directional", direction=tuple(-L_DIR), specular=(0, 0, 0)),),
               camera=Camera(eye=(0, 0, 5), target=(0, 0, 0), projection="orthographic", height=view_h),
               image=ImageSettings(width=W, height=H), render=RenderSettings(shading="phong", space=space))
    img = shadelab.render(sc, backend=backend)[..., 0]
    half_w = view_h * W / H / 2
    x = ((np.arange(W) + 0.5) / W * 2 - 1) * half_w
    y = (1 - (np.arange(H) + 0.5) / H * 2) * view_h / 2
    X, Y = np.meshgrid(x, y)
    inside = X ** 2 + (Y / 3) ** 2 < 0.85
    Z = np.sqrt(np.maximum(1 - X ** 2 - (Y / 3) ** 2, 0))
    expected = kd * np.maximum(normalize(np.stack([X, Y / 9, Z], -1)) @ L_DIR, 0)
    as_object = kd * np.maximum(normalize(np.stack([X, Y / 3, Z], -1)) @ L_DIR, 0)    # no normal matrix
    as_model = kd * np.maximum(normalize(np.stack([X, Y, Z], -1)) @ L_DIR, 0)         # M instead of M^-T
    err = np.abs(img - expected)[inside]
    assert err.max() < 0.006 and err.mean() < 0.001, (err.max(), err.mean())
    for wrong in (as_object, as_model):
        assert np.abs(wrong - expected)[inside].mean() > 0.03
