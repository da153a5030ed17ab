"""The OpenGL per-term images' slots (gl/backend.py _slot_frames, chunks/term_slots.glsl): which draws
write which slots, the rectangle a frame is limited to, and the contract's identities where one draw
cannot hold every term (more lights than fit 8 targets) or one term is asked alone.  GL tests skip with
a reason when no OpenGL context can be made."""
from __future__ import annotations

import numpy as np
import pytest

import shadelab
from helpers import quad_mesh
from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene
from shadelab.conventions import to_png_bytes
from shadelab.gl import backend as B
from shadelab.gl.program import slot_targets
from shadelab.terms import COLOR_TERMS


def test_slot_draws_cover_the_asked_slots_in_fewest_draws():
    assert slot_draws_all(16, 10) == [(0, 10), (10, 6)]
    assert B.slot_draws([4], 10) == [(4, 1)]
    assert B.slot_draws([12, 0, 0], 10) == [(0, 1), (12, 1)]
    assert B.slot_draws([1, 2, 3, 4, 5, 6, 9], 10) == [(1, 9)]
    assert B.slot_draws([], 10) == []
    # 4 floats a target: 10 slots (30 floats) fill 8 targets, 7 slots 6
    assert [slot_targets(k) for k in (1, 2, 3, 4, 7, 10)] == [1, 2, 3, 3, 6, 8]
    assert [B.slot_of(n) for n in ("color", "emission", "specular", "light0", "light3")] == [0, 1, 5, 6, 9]


def slot_draws_all(n: int, per: int):
    return B.slot_draws(range(n), per)


def _scene(lights, shading="phong", size=48, eye=(0.0, 0.0, 3.2), obj=None) -> Scene:
    obj = obj or Object(primitive="sphere", params=(("rings", 8), ("segments", 16)),
                        material=Material(ambient=(0.1, 0.1, 0.1), diffuse=(0.7, 0.6, 0.5), specular=(0.8, 0.8, 0.8),
                                          shininess=8.0, emission=(0.05, 0.0, 0.02)))
    cam = Camera(eye=eye, target=(0.0, 0.0, 0.0), fov_y=45.0, near=0.5, far=20.0)
    return Scene(objects=(obj,), lights=tuple(lights), camera=cam, image=ImageSettings(width=size, height=size),
                 render=RenderSettings(shading=shading))


SEVEN = tuple(Light(type="point", position=(2.0 * np.cos(k), 2.0 * np.sin(k), 2.5), diffuse=(0.3, 0.25, 0.2),
                    specular=(0.3, 0.3, 0.3), ambient=(0.02, 0.02, 0.02)) for k in range(7))


@pytest.mark.parametrize("shading", ["flat", "phong"])
def test_many_lights_in_several_draws_keep_the_identities(gl, shading):
    """7 lights: 13 slots, more than one draw holds (10 with 8 targets); color = the sum of the terms =
    emission + global_ambient + the lights within 1e-5, clamped color is the image exactly where
    covered, and a term asked alone (another draw, other slots) is the term asked with all."""
    sc = _scene(SEVEN, shading)
    lights = [f"light{i}" for i in range(7)]
    a = gl.render_gl_aovs(sc, list(COLOR_TERMS) + lights + ["coverage"])
    c = a["color"].astype(np.float64)
    total = sum(a[k].astype(np.float64) for k in COLOR_TERMS[:5])
    by_light = a["emission"] + a["global_ambient"] + sum(a[k].astype(np.float64) for k in lights)
    assert c.max() > 0.3
    assert np.all(np.abs(c - total) <= 1e-5 * np.maximum(np.abs(c), 1.0))
    assert np.all(np.abs(c - by_light) <= 1e-5 * np.maximum(np.abs(c), 1.0))
    assert all(a[k].max() > 0 for k in lights)
    cov = a["coverage"][..., 0] > 0
    image = shadelab.render(sc, backend="gl")
    assert np.array_equal(np.clip(a["color"], 0, 1)[cov], image[cov])
    assert np.array_equal(to_png_bytes(np.clip(a["color"], 0, 1), "srgb")[cov], to_png_bytes(image, "srgb")[cov])
    for name in ("light6", "diffuse", "color"):
        alone = gl.render_gl_aovs(sc, [name])[name]
        assert alone.shape == a[name].shape and alone.dtype == np.float32
        assert np.allclose(alone, a[name], rtol=1e-6, atol=1e-7), name
    assert not any(a[k][~cov].any() for k in list(COLOR_TERMS) + lights)


def test_one_light_added_up_is_the_light_drawn(gl):
    """light0 of a one-light scene asked with ambient, diffuse and specular (added up from them) is
    light0 asked alone (its own slot), within float32 rounding."""
    sc = _scene(SEVEN[:1])
    both = gl.render_gl_aovs(sc, ["light0", "ambient", "diffuse", "specular"])["light0"]
    alone = gl.render_gl_aovs(sc, ["light0"])["light0"]
    assert alone.max() > 0.3
    assert np.allclose(both, alone, rtol=1e-6, atol=1e-7)


def test_the_frame_rectangle_holds_every_covered_pixel(gl):
    """raster_box: every covered pixel lies in it; off-centre geometry gives a smaller one; a face
    crossing the camera's plane (w <= 0) gives the whole raster, and its terms are still 0 where
    uncovered and clamp to the image."""
    small = _scene(SEVEN[:1], obj=Object(primitive="sphere", translate=(0.6, -0.5, 0.0), scale=(0.3, 0.3, 0.3),
                                         material=Material(diffuse=(0.8, 0.8, 0.8))))
    floor = Object(mesh=quad_mesh(40.0, 8), rotate=(-90.0, 0.0, 0.0), translate=(0.0, -1.0, 0.0),
                   material=Material(diffuse=(0.8, 0.8, 0.8)))
    through = _scene(SEVEN[:1], obj=floor, eye=(0.0, 0.0, 3.2))
    for sc in (small, through):
        a = gl.render_gl_aovs(sc, ["coverage", "color", "diffuse"])
        prep, res = gl._resident_for(sc)
        x, y, w, h = res.raster_box()
        cov = a["coverage"][..., 0] > 0
        assert cov.any()
        inside = np.zeros_like(cov)
        inside[y:y + h, x:x + w] = True
        assert not (cov & ~inside).any()
        assert not a["color"][~cov].any() and not a["diffuse"][~cov].any()
        image = shadelab.render(sc, backend="gl")
        assert np.array_equal(np.clip(a["color"], 0, 1)[cov], image[cov])
    assert gl._resident_for(small)[1].raster_box()[2] < 48
    assert gl._resident_for(through)[1].raster_box() == (0, 0, 48, 48)
