"""The classic mistakes of ../shared/spec/teaching.md: each changes the image where, and only where,
the contract says it should (a scene where it shows, and one where it cannot)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene
from shadelab.conventions import output_transfer, to_png_bytes
from shadelab.errors import ShadelabError
from shadelab.scene import MISTAKES

CAM = Camera(eye=(0.0, 0.0, 4.0), target=(0.0, 0.0, 0.0), fov_y=40.0, near=0.5, far=20.0)
SHINY = Material(ambient=(0.1, 0.1, 0.1), diffuse=(0.6, 0.6, 0.6), specular=(0.8, 0.8, 0.8), shininess=16.0)
POINT = Light(type="point", position=(2.0, 2.0, 3.0), attenuation=(1.0, 0.1, 0.02))


def sphere_scene(scale=(1.0, 1.0, 1.0), rotate=(0.0, 0.0, 0.0), lights=(POINT,), material=SHINY, size=48,
                 segments=12, **render) -> Scene:
    obj = Object(primitive="sphere", params=(("segments", segments), ("rings", segments // 2)), scale=scale,
                 rotate=rotate, translate=(0.3, 0.1, 0.0), material=material)
    return Scene(objects=(obj,), lights=tuple(lights), camera=CAM, image=ImageSettings(width=size, height=size),
                 render=RenderSettings(**render))


def img(sc: Scene, *mistakes: str) -> np.ndarray:
    return shadelab.render(dataclasses.replace(sc, render=dataclasses.replace(sc.render, mistakes=mistakes)))


def differs(sc: Scene, mistake: str) -> bool:
    return not np.array_equal(img(sc), img(sc, mistake))


def test_names_are_checked():
    with pytest.raises(ShadelabError, match="did you mean 'reflect-sign'"):
        RenderSettings(mistakes=("reflect-sing",))
    assert RenderSettings(mistakes=("no-srgb", "reflect-sign", "no-srgb")).mistakes == ("reflect-sign", "no-srgb")
    assert set(MISTAKES) >= {"normals-by-model-matrix", "no-srgb", "gl-vertex-clamp"}


def test_normals_by_model_matrix_only_under_non_uniform_scale():
    assert not differs(sphere_scene(scale=(1.5, 1.5, 1.5), rotate=(10, 20, 30), space="world"),
                       "normals-by-model-matrix")
    assert differs(sphere_scene(scale=(1.0, 3.0, 1.0), space="world"), "normals-by-model-matrix")
    # in object space no matrix carries the normals: nothing to get wrong
    assert not differs(sphere_scene(scale=(1.0, 3.0, 1.0), space="object"), "normals-by-model-matrix")
    # flat shading with the face normal uses positions only
    assert not differs(sphere_scene(scale=(1.0, 3.0, 1.0), shading="flat"), "normals-by-model-matrix")


def test_normals_by_model_matrix_is_the_model_matrix_normal():
    """At the centre pixel of an orthographic (1, 3, 1)-scaled sphere lit head-on by a directional
    light with pure diffuse, the image is k_d max(n.l, 0) with n = normalize(M n_obj) at the point
    the pixel sees; compare to the closed form of both normals at the same surface point."""
    light = Light(type="directional", direction=(0.0, 0.0, -1.0), specular=(0, 0, 0))
    mat = Material(ambient=(0, 0, 0), diffuse=(1, 1, 1))
    sc = sphere_scene(scale=(1.0, 3.0, 1.0), lights=(light,), material=mat, segments=64, size=64, space="world")
    sc = dataclasses.replace(sc, objects=(dataclasses.replace(sc.objects[0], translate=(0, 0, 0)),),
                             camera=Camera(eye=(0, 0, 4), projection="orthographic", height=8.0, near=0.5, far=10))
    right, wrong = img(sc), img(sc, "normals-by-model-matrix")
    # the pixel row through y_world = 1.5 (half way up the ellipsoid), x = 0: object-space point
    # (0, 0.5, sqrt(0.75)), normal n_obj = the same unit vector
    row = int(round(32 - 1.5 * 64 / 8.0 - 0.5))
    y_world = (32 - (row + 0.5)) * 8.0 / 64
    oy = y_world / 3.0
    n_obj = np.array([0.0, oy, np.sqrt(1 - oy * oy)])
    good = np.array([1.0, 1 / 3.0, 1.0]) * n_obj
    bad = np.array([1.0, 3.0, 1.0]) * n_obj
    col = 32
    assert right[row, col, 0] == pytest.approx(good[2] / np.linalg.norm(good), abs=0.02)
    assert wrong[row, col, 0] == pytest.approx(bad[2] / np.linalg.norm(bad), abs=0.02)


def test_no_renormalize_only_per_pixel():
    assert differs(sphere_scene(segments=6), "no-renormalize")
    assert not differs(sphere_scene(segments=6, shading="gouraud"), "no-renormalize")
    assert not differs(sphere_scene(segments=6, shading="flat"), "no-renormalize")


def test_no_specular_guard_only_where_n_dot_l_is_not_positive():
    back = Light(type="point", position=(0.0, 0.0, -3.0), diffuse=(1, 1, 1), specular=(1, 1, 1))
    sc = sphere_scene(lights=(back,), material=Material(ambient=(0, 0, 0), diffuse=(0, 0, 0),
                                                         specular=(1, 1, 1), shininess=2.0), lighting="phong")
    right, wrong = img(sc), img(sc, "no-specular-guard")
    assert np.all(right == 0.0)                 # the light is behind: nothing lit where n.l > 0 is seen...
    assert np.any(wrong > 0.0)                  # ...but r.v > 0 there, which the guard removes
    lit_front = dataclasses.replace(sc, lights=(POINT,))
    # where n.l > 0 the guard changes nothing: diffuse-only pixels > 0 mark n.l > 0
    diffuse = dataclasses.replace(lit_front, objects=(dataclasses.replace(
        lit_front.objects[0], material=Material(ambient=(0, 0, 0), diffuse=(1, 1, 1))),))
    lit = img(diffuse)[..., 0] > 0
    a, b = img(lit_front), img(lit_front, "no-specular-guard")
    assert np.array_equal(a[lit], b[lit])


def test_unclamped_diffuse_subtracts_where_the_light_is_behind():
    side = Light(type="directional", direction=(1.0, 0.0, 0.0), specular=(0, 0, 0))
    mat = Material(ambient=(0.5, 0.5, 0.5), diffuse=(0.4, 0.4, 0.4))
    sc = sphere_scene(lights=(side,), material=mat, global_ambient=(0.5, 0.5, 0.5))
    right, wrong = img(sc), img(sc, "unclamped-diffuse")
    covered = right[..., 0] > 0
    assert np.all(right[covered] >= 0.25 - 1e-6)         # k_a global ambient everywhere
    shows_diffuse = right[..., 0] > 0.25 + 1e-6          # n.l > 0: the mistake changes nothing there
    assert np.array_equal(right[shows_diffuse], wrong[shows_diffuse])
    darker = wrong[..., 0] < right[..., 0] - 1e-6        # n.l < 0: negative light subtracts
    assert darker.any() and not np.any(darker & shows_diffuse)
    assert np.all(wrong <= right + 1e-7)


def test_reflect_sign_only_under_phong_lighting():
    assert differs(sphere_scene(lighting="phong"), "reflect-sign")
    assert not differs(sphere_scene(lighting="blinn-phong"), "reflect-sign")


def test_unnormalized_half_only_under_blinn_phong():
    assert differs(sphere_scene(lighting="blinn-phong"), "unnormalized-half")
    assert not differs(sphere_scene(lighting="phong"), "unnormalized-half")


def test_clamp_after_pow_shows_only_for_even_whole_exponents():
    mat = dataclasses.replace(SHINY, shininess=2.0)
    assert differs(sphere_scene(material=mat, lighting="phong"), "clamp-after-pow")
    for odd_or_fraction in (3.0, 2.5):
        mat = dataclasses.replace(SHINY, shininess=odd_or_fraction)
        assert not differs(sphere_scene(material=mat, lighting="phong"), "clamp-after-pow")


def test_light_in_world_only_outside_world_space():
    assert not differs(sphere_scene(space="world"), "light-in-world")
    assert differs(sphere_scene(space="eye"), "light-in-world")
    assert differs(sphere_scene(space="object", rotate=(0, 40, 0)), "light-in-world")


def test_no_attenuation_only_with_attenuation():
    assert differs(sphere_scene(), "no-attenuation")
    plain = dataclasses.replace(POINT, attenuation=(1.0, 0.0, 0.0))
    assert not differs(sphere_scene(lights=(plain,)), "no-attenuation")
    # equals the scene whose lights have no attenuation
    assert np.array_equal(img(sphere_scene(), "no-attenuation"), img(sphere_scene(lights=(plain,))))


def test_viewer_at_origin_only_outside_eye_space():
    assert not differs(sphere_scene(space="eye"), "viewer-at-origin")
    assert differs(sphere_scene(space="world"), "viewer-at-origin")
    assert not differs(sphere_scene(space="world", viewer="infinite"), "viewer-at-origin")


def test_gl_vertex_clamp_only_gouraud_and_only_above_one():
    bright = dataclasses.replace(POINT, diffuse=(4.0, 4.0, 4.0), specular=(4.0, 4.0, 4.0), attenuation=(1, 0, 0))
    assert differs(sphere_scene(lights=(bright,), shading="gouraud", segments=6), "gl-vertex-clamp")
    assert not differs(sphere_scene(lights=(bright,), shading="phong"), "gl-vertex-clamp")
    dim = dataclasses.replace(POINT, diffuse=(0.5, 0.5, 0.5), specular=(0.3, 0.3, 0.3))
    assert not differs(sphere_scene(lights=(dim,), shading="gouraud"), "gl-vertex-clamp")


def test_no_srgb_changes_only_the_written_bytes():
    sc = sphere_scene()
    srgb = dataclasses.replace(sc, image=dataclasses.replace(sc.image, transfer="srgb"))
    wrong = dataclasses.replace(srgb, render=dataclasses.replace(srgb.render, mistakes=("no-srgb",)))
    assert np.array_equal(shadelab.render(srgb), shadelab.render(wrong))     # the linear image is the same
    assert output_transfer(srgb) == "srgb" and output_transfer(wrong) == "linear"
    lin = shadelab.render(srgb)
    assert not np.array_equal(to_png_bytes(lin, output_transfer(srgb)), to_png_bytes(lin, output_transfer(wrong)))
    assert output_transfer(dataclasses.replace(sc, render=wrong.render)) == "linear"


def test_one_compile_covers_every_mistake():
    """The mistakes are data for the same kernels: each keeps a single signature."""
    from shadelab import kernels as K
    sc = sphere_scene(size=16)
    for name in MISTAKES:
        for shading in ("flat", "gouraud", "phong"):
            shadelab.render(dataclasses.replace(sc, render=RenderSettings(shading=shading, mistakes=(name,))))
    for name in ("transform_vertices", "light_points", "render_tiles"):
        assert len(getattr(K, name).signatures) == 1, name
