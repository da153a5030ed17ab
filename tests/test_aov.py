"""Per-term images (AOVs, ../shared/spec/teaching.md): the contract's identities on every conformance
scene in every shading mode, closed-form terms, geometry terms, and bad names."""
from __future__ import annotations

import dataclasses
import glob
import os

import numpy as np
import pytest

import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene
from shadelab.conventions import to_png_bytes
from shadelab.errors import ShadelabError

from helpers import SHARED

SCENES = sorted(glob.glob(str(SHARED / "conformance" / "scenes" / "*.toml")))
COLOR = ("emission", "global_ambient", "ambient", "diffuse", "specular", "color")


def small(sc: Scene, shading: str, size: int = 64) -> Scene:
    """The scene at about size pixels on its long side (its aspect kept), shaded `shading`."""
    w, h = sc.image.width, sc.image.height
    k = size / max(w, h)
    return dataclasses.replace(sc, image=dataclasses.replace(sc.image, width=max(1, round(w * k)),
                                                             height=max(1, round(h * k))),
                               render=dataclasses.replace(sc.render, shading=shading))


def check_identities(sc: Scene, backend: str = "cpu") -> None:
    names = COLOR + tuple(f"light{i}" for i in range(len(sc.lights))) + ("coverage",)
    a = shadelab.render(sc, backend=backend, aovs=names)
    for name in names:
        assert a[name].dtype == np.float32 and a[name].shape[:2] == (sc.image.height, sc.image.width), name
    total = a["emission"] + a["global_ambient"] + a["ambient"] + a["diffuse"] + a["specular"]
    by_light = a["emission"] + a["global_ambient"] + sum((a[f"light{i}"] for i in range(len(sc.lights))),
                                                         np.zeros_like(total))
    scale = np.maximum(np.maximum(np.abs(a["color"]), np.abs(total)), 1.0)
    assert np.all(np.abs(a["color"] - total) <= 1e-5 * scale)
    assert np.all(np.abs(a["color"] - by_light) <= 1e-5 * scale)
    if sc.image.samples == 1:
        image = shadelab.render(sc, backend=backend)
        cov = a["coverage"][..., 0] > 0
        clamped = np.clip(a["color"], 0.0, 1.0)
        got = to_png_bytes(clamped, sc.image.transfer)[cov]
        want = to_png_bytes(image, sc.image.transfer)[cov]
        assert np.array_equal(got, want)
        assert np.array_equal(clamped[cov], image[cov])
    # uncovered samples hold 0 in every colour term
    empty = a["coverage"][..., 0] == 0
    for name in names[:-1]:
        assert np.all(a[name][empty] == 0.0), name


@pytest.mark.skipif(not SCENES, reason="../shared/conformance is not here")
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_identities_on_every_conformance_scene(shading):
    for path in SCENES:
        sc = Scene.load(path)
        check_identities(small(sc, shading))


def test_identities_with_samples_and_full_size():
    sc = Scene.load(SCENES[0]) if SCENES else None
    if sc is None:
        pytest.skip("../shared/conformance is not here")
    check_identities(dataclasses.replace(small(sc, "phong", 48), image=dataclasses.replace(
        small(sc, "phong", 48).image, samples=3)))


def lit_sphere(shading="phong", **render):
    light = Light(type="directional", direction=(0.0, 0.0, -1.0), ambient=(0.1, 0.2, 0.3),
                  diffuse=(1.0, 1.0, 1.0), specular=(0.5, 0.5, 0.5))
    mat = Material(ambient=(1.0, 1.0, 1.0), diffuse=(0.5, 0.5, 0.5), specular=(1.0, 1.0, 1.0), shininess=8.0,
                   emission=(0.05, 0.0, 0.0))
    obj = Object(primitive="sphere", params=(("segments", 48), ("rings", 24)), material=mat)
    cam = Camera(eye=(0, 0, 5), projection="orthographic", height=2.5, near=1, far=10)
    return Scene(objects=(obj,), lights=(light,), camera=cam, image=ImageSettings(width=40, height=40),
                 render=RenderSettings(shading=shading, global_ambient=(0.2, 0.2, 0.2), **render))


def test_closed_form_terms_at_the_sphere_front():
    """Head-on directional light and infinite viewer at the sphere's front: n = l = v = +z, so
    ambient = k_a L_a, diffuse = k_d L_d, specular = k_s L_s, global = k_a G, emission = k_e."""
    a = shadelab.render(lit_sphere(viewer="infinite"), aovs=["emission", "global_ambient", "ambient", "diffuse",
                                                             "specular", "light0", "normal", "depth", "position"])
    c = (20, 20)
    assert a["emission"][c] == pytest.approx([0.05, 0.0, 0.0], abs=1e-6)
    assert a["global_ambient"][c] == pytest.approx([0.2, 0.2, 0.2], abs=1e-6)
    assert a["ambient"][c] == pytest.approx([0.1, 0.2, 0.3], abs=1e-6)
    assert a["diffuse"][c] == pytest.approx([0.5, 0.5, 0.5], abs=2e-3)
    assert a["specular"][c] == pytest.approx([0.5, 0.5, 0.5], abs=1e-2)
    assert a["light0"][c] == pytest.approx(a["ambient"][c] + a["diffuse"][c] + a["specular"][c], abs=1e-6)
    # pixel (20, 20)'s centre sees x = 0.5 / 40 * 2.5, y = -x on the unit sphere
    x = 0.5 / 40 * 2.5
    assert a["normal"][c] == pytest.approx([x, -x, np.sqrt(1 - 2 * x * x)], abs=3e-3)
    # the front of the unit sphere is at z = 1: world position and eye depth 5 - 1
    assert a["position"][c][2] == pytest.approx(1.0, abs=6e-3)      # a facet, just inside
    assert a["depth"][c][0] == pytest.approx(5.0 - a["position"][c][2], abs=1e-5)
    assert a["depth"][0, 0, 0] == 0.0 and np.all(a["normal"][0, 0] == 0.0)


def test_gouraud_specular_misses_the_highlight_that_phong_shows():
    """A coarse sphere with a sharp highlight between vertices: Gouraud's specular image is the
    interpolated vertex values (dimmer peak), Phong's the per-pixel one."""
    sc = lit_sphere()
    coarse = dataclasses.replace(sc, objects=(dataclasses.replace(
        sc.objects[0], params=(("segments", 8), ("rings", 4)), rotate=(22.5, 22.5, 0.0),
        material=dataclasses.replace(sc.objects[0].material, shininess=200.0)),))
    phong = shadelab.render(coarse, aovs=["specular"])["specular"]
    gouraud = shadelab.render(dataclasses.replace(coarse, render=dataclasses.replace(
        coarse.render, shading="gouraud")), aovs=["specular"])["specular"]
    assert phong.max() > 0.3 and gouraud.max() < 0.5 * phong.max()


def test_geometry_terms_face_object_uv_coverage():
    sc = lit_sphere(shading="flat")
    two = dataclasses.replace(sc, objects=(dataclasses.replace(sc.objects[0], translate=(-0.6, 0, 0), scale=(0.5,) * 3),
                                           dataclasses.replace(sc.objects[0], translate=(0.6, 0, 0), scale=(0.5,) * 3)))
    a = shadelab.render(two, aovs=["face", "object", "coverage", "uv"])
    obj = a["object"][..., 0]
    assert set(np.unique(obj)) == {-1.0, 0.0, 1.0}
    assert np.all((obj >= 0) == (a["coverage"][..., 0] > 0))
    # face ids count within their own object: both objects' ids span the same range
    f0, f1 = a["face"][obj == 0], a["face"][obj == 1]
    assert f0.min() >= 0 and f1.min() >= 0 and f0.max() < 48 * 24 * 2 and f1.max() < 48 * 24 * 2
    assert np.all(a["face"][obj == -1] == -1)
    assert a["uv"].shape[-1] == 2 and np.all(a["uv"][obj == -1] == 0)


def test_normal_is_the_same_in_every_space():
    base = lit_sphere(shading="phong")
    normals = [shadelab.render(dataclasses.replace(base, render=dataclasses.replace(base.render, space=s)),
                               aovs=["normal"])["normal"] for s in ("object", "world", "eye", "tangent")]
    for n in normals[1:]:
        assert np.allclose(n, normals[0], atol=1e-5)


def test_bad_names_are_one_line_errors():
    sc = lit_sphere()
    with pytest.raises(ShadelabError, match="did you mean 'diffuse'"):
        shadelab.render(sc, aovs=["difuse"])
    with pytest.raises(ShadelabError, match="1 light"):
        shadelab.render(sc, aovs=["light3"])


def test_cli_writes_each_aov_and_previews(tmp_path):
    from shadelab.cli import main
    from shadelab.io.aovs import read_exr
    sc_path = tmp_path / "s.toml"
    sc_path.write_text('''
[image]
width = 24
height = 20
[[lights]]
type = "point"
position = [1, 2, 3]
[[objects]]
primitive = "sphere"
[objects.material]
specular = [0.5, 0.5, 0.5]
shininess = 16
''')
    out = tmp_path / "o.png"
    assert main(["render", str(sc_path), "-o", str(out), "--aov", "diffuse,specular", "--aov", "depth,light0"]) == 0
    want = shadelab.render(Scene.load(str(sc_path)), aovs=["diffuse", "specular", "depth", "light0"])
    for name in ("diffuse", "specular", "depth", "light0"):
        assert np.array_equal(read_exr(str(tmp_path / f"o.{name}.exr")), want[name])
    assert (tmp_path / "o.diffuse.png").exists() and not (tmp_path / "o.depth.png").exists()
    assert main(["render", str(sc_path), "-o", str(out), "--aov", "uv", "--aov-format", "npy"]) == 0
    assert np.load(tmp_path / "o.uv.npy").shape == (20, 24, 2)
    # a bad name: one line, status 2, nothing new written
    before = set(tmp_path.iterdir())
    assert main(["render", str(sc_path), "-o", str(tmp_path / "p.png"), "--aov", "difuse"]) == 2
    assert set(tmp_path.iterdir()) == before


@pytest.mark.skipif(not SCENES, reason="../shared/conformance is not here")
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_identities_on_every_conformance_scene_gl(shading):
    """The same identities through the OpenGL backend (skips without an EGL context)."""
    from contract_numpy import require_backend
    require_backend("gl")
    for path in SCENES:
        check_identities(small(Scene.load(path), shading), backend="gl")


@pytest.mark.parametrize("samples", [1, 2])
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_image_rendered_with_the_aovs_is_the_image(samples, shading):
    """pipeline.render_image_and_aovs takes the image from the per-term frame: the same array as
    render() (so --aov leaves the PNG as it is), and the same AOVs as render(aovs=...)."""
    from shadelab.pipeline import render_image_and_aovs
    sc = lit_sphere(shading=shading)
    sc = dataclasses.replace(sc, image=dataclasses.replace(sc.image, samples=samples, background=(0.1, 0.2, 0.3)))
    for names in (("diffuse", "light0", "depth"), ("depth", "face")):
        image, aovs = render_image_and_aovs(sc, names)
        assert np.array_equal(image, shadelab.render(sc))
        want = shadelab.render(sc, aovs=list(names))
        assert all(np.array_equal(aovs[k], want[k]) for k in names)
