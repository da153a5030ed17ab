"""The OpenGL backend's side of ../shared/spec/teaching.md: the classic mistakes that the shading
kernels make (params[MISTAKES]) on --backend gl, against the CPU kernels and against the image without
the mistake, and the per-term images (render_gl_aovs) with the contract's identities and closed
forms.  GL tests skip with a reason when no OpenGL context can be made."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import shadelab
from helpers import SHARED, quad_mesh
from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene
from shadelab import kernels as K
from shadelab.conventions import to_png_bytes

# the conformance tolerance (check.py): at most 0.2 % of pixels with a channel more than 2/255 off
MAX_FRAC_GT2 = 0.002
CONFORMANCE = SHARED / "conformance" / "scenes"

#: the mistakes the kernels make, by their bits in params[MISTAKES] (prepare sets them from
#: render.mistakes; the others it makes on the data, and no-srgb is made at the output)
KERNEL_MISTAKES = {"no-renormalize": K.NO_RENORMALIZE, "no-specular-guard": K.NO_SPECULAR_GUARD,
                   "unclamped-diffuse": K.UNCLAMPED_DIFFUSE, "reflect-sign": K.REFLECT_SIGN,
                   "unnormalized-half": K.UNNORMALIZED_HALF, "clamp-after-pow": K.CLAMP_AFTER_POW,
                   "no-attenuation": K.NO_ATTENUATION, "viewer-at-origin": K.VIEWER_AT_ORIGIN,
                   "gl-vertex-clamp": K.GL_VERTEX_CLAMP}


def with_mistakes(scene: Scene, *names: str) -> Scene:
    return dataclasses.replace(scene, render=dataclasses.replace(scene.render, mistakes=tuple(names)))


def render(scene: Scene, backend: str = "gl") -> np.ndarray:
    return shadelab.render(scene, backend=backend)


def to_bytes(img: np.ndarray) -> np.ndarray:
    return np.floor(np.clip(np.asarray(img, np.float64), 0, 1) * 255 + 0.5).astype(np.int16)


def frac_off(a: np.ndarray, b: np.ndarray) -> float:
    """The fraction of pixels with a channel more than 2/255 apart (check.py's measure)."""
    return float(np.mean(np.abs(to_bytes(a) - to_bytes(b)).max(axis=2) > 2))


def changed(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels whose bytes differ at all."""
    return np.any(to_bytes(a) != to_bytes(b), axis=2)


# --------------------------------------------------------------------------- scenes where each mistake shows

def _scene(obj: Object, lights, size=96, **render) -> Scene:
    cam = Camera(eye=(0.0, 0.0, 3.2), target=(0.0, 0.0, 0.0), fov_y=45.0, near=0.5, far=10.0)
    return Scene(objects=(obj,), lights=tuple(lights), camera=cam, image=ImageSettings(width=size, height=size),
                 render=RenderSettings(**render))


def _sphere(rings=8, segments=16, **material) -> Object:
    m = dict(ambient=(0.1, 0.1, 0.1), diffuse=(0.7, 0.6, 0.5), specular=(0.8, 0.8, 0.8), shininess=4.0)
    m.update(material)
    return Object(primitive="sphere", params=(("rings", rings), ("segments", segments)), material=Material(**m))


KEY = Light(type="point", position=(2.0, 2.0, 3.0))
BACKLIGHT = Light(type="directional", direction=(0.2, 0.3, 1.0))        # travels towards the camera
MISTAKE_SCENES = {
    # Phong's interpolated normals of a coarse sphere are shorter than 1 between the vertices
    "no-renormalize": _scene(_sphere(rings=5, segments=8), [KEY], shading="phong"),
    # a light behind the sphere: r.v > 0 on its dark side near the silhouette
    "no-specular-guard": _scene(_sphere(), [BACKLIGHT], shading="phong", lighting="phong"),
    # negative n.l darkens what the global ambient lights
    "unclamped-diffuse": _scene(_sphere(), [KEY], shading="phong", global_ambient=(0.6, 0.6, 0.6)),
    "reflect-sign": _scene(_sphere(), [KEY], shading="phong", lighting="phong"),
    "unnormalized-half": _scene(_sphere(), [KEY], shading="phong", lighting="blinn-phong"),
    # an even exponent: (r.v)^2 of a negative r.v is positive (Phong and Blinn)
    "clamp-after-pow": _scene(_sphere(shininess=2.0), [KEY], shading="phong", lighting="phong"),
    "no-attenuation": _scene(_sphere(), [dataclasses.replace(KEY, attenuation=(1.0, 0.5, 0.25))],
                             shading="gouraud"),
    # the viewer taken at the world origin (the sphere's centre) in world space
    "viewer-at-origin": _scene(_sphere(), [KEY], shading="phong", space="world"),
    # bright vertices (> 1) next to dark ones: the clamp changes the interpolated colour between them
    "gl-vertex-clamp": _scene(_sphere(rings=6, segments=10), [dataclasses.replace(KEY, diffuse=(3.0, 3.0, 3.0))],
                              shading="gouraud"),
}


@pytest.mark.parametrize("name", sorted(KERNEL_MISTAKES))
def test_mistake_matches_cpu_and_shows(gl, name):
    """GL with the mistake is the CPU kernels' image with it (conformance tolerance), and differs from
    GL without it on a fair part of the object."""
    sc = MISTAKE_SCENES[name]
    wrong = with_mistakes(sc, name)
    gl_wrong, cpu_wrong, gl_right = render(wrong), render(wrong, "cpu"), render(sc)
    assert frac_off(gl_wrong, cpu_wrong) <= MAX_FRAC_GT2, name
    covered = gl.render_gl_aovs(sc, ["coverage"])["coverage"][..., 0] == 1
    assert np.mean(changed(gl_wrong, gl_right)[covered]) > 0.02, name


def test_mistake_changes_only_where_it_should(gl):
    """The AOVs of the right image tell where a mistake may act: no-specular-guard and
    unclamped-diffuse only where n.l <= 0 (diffuse = 0), gl-vertex-clamp nothing in flat or Phong
    shading, viewer-at-origin nothing in eye space (the eye is the origin there)."""
    for name in ("no-specular-guard", "unclamped-diffuse"):
        sc = MISTAKE_SCENES[name]
        dark = gl.render_gl_aovs(sc, ["diffuse"])["diffuse"].max(axis=2) == 0
        diff = changed(render(with_mistakes(sc, name)), render(sc))
        assert diff.any() and not diff[~dark].any(), name
    for sc, name in ((dataclasses.replace(MISTAKE_SCENES["gl-vertex-clamp"],
                                          render=RenderSettings(shading=s)), "gl-vertex-clamp")
                     for s in ("flat", "phong")):
        assert np.array_equal(render(with_mistakes(sc, name)), render(sc)), sc.render.shading
    eye = dataclasses.replace(MISTAKE_SCENES["viewer-at-origin"], render=RenderSettings(shading="phong", space="eye"))
    assert np.abs(to_bytes(render(with_mistakes(eye, "viewer-at-origin"))) - to_bytes(render(eye))).max() <= 1


def test_mistakes_need_no_new_program_per_mistake(gl):
    """Which mistakes are made is a uniform: scenes that differ only in their mistakes share one
    program (one for none, one for any)."""
    sc = MISTAKE_SCENES["reflect-sign"]
    from shadelab.prepare import prepare
    keys = set()
    for names in ((), ("reflect-sign",), ("clamp-after-pow",), ("reflect-sign", "no-attenuation")):
        prep = prepare(with_mistakes(sc, *names))
        assert int(prep.params[K.MISTAKES]) == sum(KERNEL_MISTAKES[m] for m in names)
        keys.add(gl.shading_key(prep))
    assert len(keys) == 2


def test_clamp_after_pow_odd_exponent_is_the_guarded_image(gl):
    """clamp-after-pow with a whole odd exponent: a negative base keeps its sign and is clamped to
    0, so the image is the right one (up to float32 rounding)."""
    sc = dataclasses.replace(MISTAKE_SCENES["clamp-after-pow"], objects=(_sphere(shininess=3.0),))
    assert frac_off(render(with_mistakes(sc, "clamp-after-pow")), render(sc)) == 0.0


@pytest.mark.parametrize("name", ["normals-by-model-matrix", "light-in-world"])
def test_data_side_mistakes_reach_gl(gl, name):
    """The mistakes prepare makes on the data reach GL through the prepared arrays: GL = CPU with
    them, and they change a (1, 3, 1)-scaled sphere / an object-space lit scene."""
    obj = dataclasses.replace(_sphere(rings=16, segments=32), scale=(1.0, 1.5, 1.0), rotate=(0.0, 0.0, 30.0))
    sc = _scene(obj, [KEY], shading="phong", space="world" if name == "normals-by-model-matrix" else "object")
    wrong = with_mistakes(sc, name)
    gl_wrong = render(wrong)
    assert frac_off(gl_wrong, render(wrong, "cpu")) <= MAX_FRAC_GT2
    assert changed(gl_wrong, render(sc)).mean() > 0.01


# --------------------------------------------------------------------------- AOVs: the identities

COLOR_PARTS = ("emission", "global_ambient", "ambient", "diffuse", "specular")
#: conformance scenes covering every shading mode and the features the terms meet (flat face and
#: provoking, Gouraud with a diffuse map, spot lights, attenuate_ambient, two-sided, normal maps,
#: tangent space, several objects); each is also rendered in the other two shading modes
IDENTITY_SCENES = ("c05_icosph1_provoking", "c13_wavy_gouraud_attamb", "c15_bowl_gouraud_twosided",
                   "c27_torus8_prov_emission_ga", "c29_multi_phong_depth", "c41_pillow_phong_alltypes",
                   "t03_sphere_checker_gouraud", "t08_plane_domes_space_tangent")


def conformance_scene(name: str, size: int = 64, **overrides) -> Scene:
    path = CONFORMANCE / f"{name}.toml"
    if not path.exists():
        pytest.skip(f"no conformance scenes at {CONFORMANCE}")
    sc = Scene.load(str(path))
    w, h = sc.image.width, sc.image.height
    scale = size / max(w, h)
    return sc.with_overrides(size=(max(1, round(w * scale)), max(1, round(h * scale))), **overrides)


def close(a: np.ndarray, b: np.ndarray, rel: float = 1e-5) -> bool:
    """Within rel of the larger magnitude, element by element."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return bool(np.all(np.abs(a - b) <= rel * np.maximum(np.abs(a), np.abs(b))))


@pytest.mark.parametrize("name", IDENTITY_SCENES)
def test_color_is_the_sum_of_its_terms(gl, name):
    """color = emission + global_ambient + ambient + diffuse + specular = emission + global_ambient +
    sum of light<i>, within 1e-5 of the larger magnitude, in every shading mode; uncovered samples
    hold 0 in every term."""
    for shading in ("flat", "gouraud", "phong"):
        sc = conformance_scene(name, shading=shading)
        lights = [f"light{i}" for i in range(len(sc.lights))]
        a = gl.render_gl_aovs(sc, ("color",) + COLOR_PARTS + tuple(lights) + ("coverage",))
        assert all(a[k].shape == (sc.image.height, sc.image.width, 3) and a[k].dtype == np.float32
                   for k in ("color",) + COLOR_PARTS)
        assert a["color"].max() > 0, (name, shading)
        assert close(a["color"], sum(a[k].astype(np.float64) for k in COLOR_PARTS)), (name, shading)
        by_light = a["emission"].astype(np.float64) + a["global_ambient"] + sum(a[k].astype(np.float64) for k in lights)
        assert close(a["color"], by_light), (name, shading)
        empty = a["coverage"][..., 0] == 0
        assert all(not a[k][empty].any() for k in ("color",) + COLOR_PARTS)


@pytest.mark.parametrize("name", IDENTITY_SCENES)
def test_clamped_color_is_the_image(gl, name):
    """With samples = 1, clamping `color` to [0, 1] gives the rendered image's PNG bytes exactly
    wherever the pixel is covered (every shading mode)."""
    for shading in ("flat", "gouraud", "phong"):
        sc = conformance_scene(name, shading=shading, samples=1)
        a = gl.render_gl_aovs(sc, ["color", "coverage"])
        img = shadelab.render(sc, backend="gl")
        covered = a["coverage"][..., 0] == 1
        assert covered.mean() > 0.05
        want = to_png_bytes(img, sc.image.transfer)[covered]
        got = to_png_bytes(np.clip(a["color"], 0, 1), sc.image.transfer)[covered]
        assert np.array_equal(got, want), (name, shading, int(np.sum(got != want)))


def test_terms_are_held_as_the_colour_is(gl):
    """Each term is evaluated where the shading mode lights and held or interpolated as the colour
    is: flat terms are constant over a face; a Gouraud specular image misses the highlight between
    the vertices of a coarse sphere that Phong's shows."""
    sc = _scene(_sphere(rings=4, segments=6, shininess=60.0), [Light(type="directional", direction=(0, 0, -1))],
                size=128)
    flat = gl.render_gl_aovs(dataclasses.replace(sc, render=RenderSettings(shading="flat")), ["specular", "diffuse", "face"])
    for f in np.unique(flat["face"]):
        if f >= 0:
            px = flat["diffuse"][flat["face"][..., 0] == f]
            assert np.all(px == px[0])
    peak = {s: gl.render_gl_aovs(dataclasses.replace(sc, render=RenderSettings(shading=s)), ["specular"])["specular"].max()
            for s in ("gouraud", "phong")}
    assert peak["phong"] > 0.5 and peak["gouraud"] < 0.1 * peak["phong"], peak


def test_supersampled_aovs_are_means_of_their_samples(gl):
    """With samples = N every AOV is the plain mean of its N x N samples (the samples are the
    pixels of the N-times-larger image with one sample each), unclamped; face and object the first
    covered sample in row order; coverage the covered fraction."""
    sc = conformance_scene("c29_multi_phong_depth", size=40)
    big = sc.with_overrides(size=(sc.image.width * 3, sc.image.height * 3), samples=1)
    names = ["color", "specular", "light0", "normal", "position", "depth", "uv", "face", "object", "coverage"]
    a = gl.render_gl_aovs(sc.with_overrides(samples=3), names)
    b = gl.render_gl_aovs(big, names)
    H, W = sc.image.height, sc.image.width
    for k in ("color", "specular", "light0", "normal", "position", "depth", "uv", "coverage"):
        mean = b[k].astype(np.float64).reshape(H, 3, W, 3, -1).mean(axis=(1, 3))
        assert np.allclose(a[k], mean, rtol=1e-6, atol=1e-6), k
    cov = a["coverage"][..., 0]
    assert set(np.unique(cov * 9).round(4)) <= set(range(10)) and 0 < cov.mean() < 1
    for k in ("face", "object"):
        blocks = b[k][..., 0].reshape(H, 3, W, 3).transpose(0, 2, 1, 3).reshape(H, W, 9)
        first = np.array([[next((v for v in blk if v >= 0), -1.0) for blk in row] for row in blocks])
        assert np.array_equal(a[k][..., 0], first), k


# --------------------------------------------------------------------------- AOVs: geometry, closed forms

def _plane_scene(projection="perspective", rotate=(0.0, 0.0, 0.0), space="eye", two_sided=False, eye=(0.0, 0.0, 3.0)):
    cam = Camera(eye=eye, target=(0.0, 0.0, 0.0), projection=projection, fov_y=40.0, height=2.5, near=0.5, far=10.0)
    obj = Object(mesh=quad_mesh(2.0, 4), rotate=rotate, material=Material(diffuse=(0.5, 0.5, 0.5)))
    return Scene(objects=(obj,), lights=(Light(type="directional", direction=(0, 0, -1)),), camera=cam,
                 image=ImageSettings(width=48, height=40), render=RenderSettings(space=space, two_sided=two_sided))


def _pixel_rays(sc):
    """World-space points where the rays through the pixel centres meet z = 0 (camera on the z axis,
    looking down -z at the origin), (H, W, 3), and the distance to that plane."""
    im, cam = sc.image, sc.camera
    x = (np.arange(im.width) + 0.5) / im.width * 2 - 1
    y = 1 - (np.arange(im.height) + 0.5) / im.height * 2
    X, Y = np.meshgrid(x, y)
    aspect = im.width / im.height
    half = math.tan(math.radians(cam.fov_y) / 2) * cam.eye[2] if cam.projection == "perspective" else cam.height / 2
    return np.stack([X * half * aspect, Y * half, np.zeros_like(X)], -1)


@pytest.mark.parametrize("projection", ["perspective", "orthographic"])
def test_position_depth_uv_on_a_plane(gl, projection):
    """A 2 x 2 quad at z = 0 seen from (0, 0, 3): position = where the pixel's ray meets the plane,
    depth = 3, uv = (x + 1) / 2, (y + 1) / 2 (perspective-correct), normal +z, object 0, face in
    [0, 32); uncovered pixels 0 and -1."""
    sc = _plane_scene(projection)
    a = gl.render_gl_aovs(sc, ["position", "depth", "uv", "normal", "face", "object", "coverage"])
    cov = a["coverage"][..., 0] == 1
    assert 0.2 < cov.mean() < 1.0 and set(np.unique(a["coverage"])) == {0.0, 1.0}
    want = _pixel_rays(sc)
    # (vertices snap to 1/256 pixel: a pixel is ~0.05 world units wide here)
    assert np.allclose(a["position"][cov], want[cov], atol=2e-4)
    assert np.allclose(a["depth"][cov], 3.0, atol=2e-5)
    assert np.allclose(a["uv"][cov], (want[cov][:, :2] + 1) / 2, atol=1e-4)
    assert np.allclose(a["normal"][cov], (0, 0, 1), atol=1e-6)
    assert np.all(a["object"][cov] == 0) and np.all((a["face"][cov] >= 0) & (a["face"][cov] < 32))
    for k in ("position", "depth", "uv", "normal"):
        assert not a[k][~cov].any(), k
    assert np.all(a["face"][~cov] == -1) and np.all(a["object"][~cov] == -1)


def test_normal_is_world_space_in_every_lighting_space(gl):
    """A rotated quad: the normal AOV is its world normal whatever render.space is; seen from behind
    with two_sided it is flipped (towards the viewer), without it not."""
    r = 35.0
    want = (math.sin(math.radians(r)), 0.0, math.cos(math.radians(r)))
    for space in ("eye", "world", "object", "tangent"):
        a = gl.render_gl_aovs(_plane_scene(rotate=(0.0, r, 0.0), space=space), ["normal", "coverage"])
        cov = a["coverage"][..., 0] == 1
        assert cov.mean() > 0.1 and np.allclose(a["normal"][cov], want, atol=1e-5), space
    for two_sided, sign in ((True, -1.0), (False, 1.0)):
        a = gl.render_gl_aovs(_plane_scene(rotate=(0.0, r, 0.0), two_sided=two_sided, eye=(0.0, 0.0, -3.0)),
                              ["normal", "depth", "coverage"])
        cov = a["coverage"][..., 0] == 1
        assert cov.mean() > 0.1 and np.allclose(a["normal"][cov], sign * np.array(want), atol=1e-5), two_sided
        assert np.allclose(a["depth"][cov], 3.0, atol=0.6)     # eye-space distance, camera on the other side


def test_normal_map_normal_lights_the_diffuse_term(gl):
    """With a normal map (Phong) and one directional light, diffuse = k_d L_d max(n . l, 0) with n the
    normal AOV (world space, after the normal map) and l the light's world direction."""
    path = CONFORMANCE / "t01_plane_domes_phong.toml"
    if not path.exists():
        pytest.skip(f"no conformance scenes at {CONFORMANCE}")
    sc = Scene.load(str(path)).with_overrides(size=(96, 96))
    light = dataclasses.replace(sc.lights[1], specular=(0.0, 0.0, 0.0))
    sc = dataclasses.replace(sc, lights=(light,))
    a = gl.render_gl_aovs(sc, ["diffuse", "normal", "coverage"])
    cov = a["coverage"][..., 0] == 1
    n = a["normal"][cov].astype(np.float64)
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-5)
    assert np.std(n, axis=0).max() > 0.05                                 # the map perturbs it
    l = -np.asarray(light.direction) / np.linalg.norm(light.direction)
    kd = np.asarray(sc.objects[0].material.diffuse)
    want = kd * np.asarray(light.diffuse) * np.maximum(n @ l, 0)[:, None]
    assert np.allclose(a["diffuse"][cov], want, atol=1e-5)


def test_face_and_object_match_the_cpu_rasterizer(gl):
    """face (the triangle's index in its object) and object agree with the CPU rasterizer's face ids
    (the conformance coverage tolerance: at most 0.1 % of the pixels apart)."""
    from shadelab.pipeline import rasterize
    from shadelab.prepare import prepare
    sc = conformance_scene("c29_multi_phong_depth", size=80)
    a = gl.render_gl_aovs(sc, ["face", "object"])
    prep = prepare(sc)
    fid = rasterize(prep).face
    first = np.searchsorted(prep.face_obj, np.arange(len(sc.objects)))
    obj = np.where(fid >= 0, prep.face_obj[np.maximum(fid, 0)], -1)
    local = np.where(fid >= 0, fid - first[np.maximum(obj, 0)], -1)
    assert len(np.unique(obj)) == len(sc.objects) + 1
    assert np.mean(a["object"][..., 0] != obj) <= 0.001
    assert np.mean(a["face"][..., 0] != local) <= 0.001


def test_aov_names_through_render(gl):
    """shadelab.render(scene, backend="gl", aovs=...) gives the dict, shapes by the contract."""
    sc = _plane_scene()
    a = shadelab.render(sc, backend="gl", aovs="light0,depth,uv,normal")
    assert list(a) == ["light0", "depth", "uv", "normal"]
    assert [v.shape[2] for v in a.values()] == [3, 1, 2, 3]
    assert all(v.dtype == np.float32 and v.shape[:2] == (40, 48) for v in a.values())


# --------------------------------------------------------------------------- AOVs: GL against the CPU

ALL_NAMES = COLOR_PARTS + ("color", "normal", "position", "depth", "uv", "face", "object", "coverage")
CROSS_SCENES = ("c02_box_dirs_ortho", "c07_bumpy_prov_obj_matched", "c10_pillow_gouraud_4lights",
                "c16_torus128_gouraud_ss_srgb", "c20_torus64_phong_tangent_spot", "c22_cube_phong_cullfront_inside",
                "c29_multi_phong_depth", "c35_grid_underside_twosided", "t01_plane_domes_phong",
                "t07_cube_mtl_maps", "t10_spot_texture_gouraud")


@pytest.mark.parametrize("name", CROSS_SCENES)
def test_gl_aovs_match_the_cpu_aovs(gl, name):
    """Every AOV of GL against the CPU's (aov.py, an independent implementation on the kernels):
    colour terms within the conformance tolerance (at most 0.2 % of the pixels more than 2/255 off),
    geometry within 1e-3 on at least 99.8 % of the pixels, face, object and coverage equal on at
    least 99.8 %."""
    sc = conformance_scene(name, size=64)
    lights = tuple(f"light{i}" for i in range(len(sc.lights)))
    names = ALL_NAMES + lights
    g = gl.render_gl_aovs(sc, names)
    c = shadelab.render(sc, backend="cpu", aovs=names)
    for k in names:
        assert g[k].shape == c[k].shape and g[k].dtype == np.float32, k
        d = np.abs(g[k].astype(np.float64) - c[k]).max(axis=2)
        if k in COLOR_PARTS + ("color",) + lights:
            assert np.mean(d > 2 / 255) <= MAX_FRAC_GT2, (k, float(np.mean(d > 2 / 255)))
        elif k in ("face", "object", "coverage"):
            assert np.mean(d > 0) <= 0.002, (k, float(np.mean(d > 0)))
        else:
            assert np.mean(d > 1e-3) <= 0.002, (k, float(np.mean(d > 1e-3)))


def test_normal_map_normal_in_object_space_under_non_uniform_scale(gl):
    """Object-space lighting of a normal-mapped, non-uniformly scaled plane: the normal AOV is the
    lighting's own shading normal (perturbed in the object's frame) carried to world space, as the
    CPU's is: GL and CPU agree within 1e-3 on at least 99.8 % of the pixels."""
    path = CONFORMANCE / "t01_plane_domes_phong.toml"
    if not path.exists():
        pytest.skip(f"no conformance scenes at {CONFORMANCE}")
    sc = Scene.load(str(path)).with_overrides(size=(64, 64))
    obj = dataclasses.replace(sc.objects[0], scale=(1.0, 1.0, 2.5), rotate=(0.0, 25.0, 0.0))
    sc = dataclasses.replace(sc, objects=(obj,), render=dataclasses.replace(sc.render, space="object"))
    g = gl.render_gl_aovs(sc, ["normal", "diffuse"])
    c = shadelab.render(sc, backend="cpu", aovs=["normal", "diffuse"])
    for k in ("normal", "diffuse"):
        assert np.mean(np.abs(g[k] - c[k]).max(axis=2) > 1e-3) <= 0.002, k


def test_aovs_of_nothing_drawn(gl):
    """A frame where culling leaves no face: every colour and geometry term is 0, face and object -1."""
    sc = dataclasses.replace(_plane_scene(), render=RenderSettings(cull="front"))
    a = gl.render_gl_aovs(sc, ["color", "diffuse", "light0", "normal", "depth", "face", "object", "coverage"])
    for k in ("color", "diffuse", "light0", "normal", "depth", "coverage"):
        assert not a[k].any(), k
    assert np.all(a["face"] == -1) and np.all(a["object"] == -1)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_every_mistake_matches_cpu_in_every_mode(gl, shading):
    """Each mistake, in each shading mode and both lighting models, on its scene (64 x 64): GL = CPU
    within the conformance tolerance."""
    for name in sorted(KERNEL_MISTAKES):
        for lighting in ("phong", "blinn-phong"):
            sc = MISTAKE_SCENES[name].with_overrides(size=(64, 64), shading=shading, lighting=lighting)
            wrong = with_mistakes(sc, name)
            assert frac_off(render(wrong), render(wrong, "cpu")) <= MAX_FRAC_GT2, (name, lighting)


@pytest.mark.parametrize("space", ["object", "world", "eye", "tangent"])
def test_frame_dependent_mistakes_match_cpu_in_every_space(gl, space):
    """viewer-at-origin (the frame's origin), no-renormalize (not with tangent space) and the rest
    of the kernel-side mistakes in each lighting space, Phong and Gouraud, on a normal-mapped plane
    and a rotated, offset sphere: GL = CPU within the conformance tolerance."""
    path = CONFORMANCE / "t01_plane_domes_phong.toml"
    if not path.exists():
        pytest.skip(f"no conformance scenes at {CONFORMANCE}")
    plane = Scene.load(str(path)).with_overrides(size=(64, 64))
    sphere = MISTAKE_SCENES["viewer-at-origin"]
    sphere = dataclasses.replace(sphere, objects=(dataclasses.replace(sphere.objects[0], translate=(0.3, -0.2, 0.1),
                                                                      rotate=(20.0, 30.0, 0.0)),))
    for sc in (plane, sphere.with_overrides(size=(64, 64))):
        for shading in ("gouraud", "phong"):
            for names in (("viewer-at-origin",), ("no-renormalize",), ("no-specular-guard", "unclamped-diffuse",
                                                                       "no-attenuation", "unnormalized-half")):
                wrong = with_mistakes(sc.with_overrides(space=space, shading=shading), *names)
                assert frac_off(render(wrong), render(wrong, "cpu")) <= MAX_FRAC_GT2, (names, shading)
