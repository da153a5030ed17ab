"""Diffuse maps and tangent-space normal maps, as the contract's "Textures and normal maps" says."""
import math

import numpy as np
import pytest
from PIL import Image

from shadelab import Camera, ImageSettings, Light, Material, Mesh, Object, RenderSettings, Scene, render
from shadelab.kernels import sample_texture
from helpers import SHARED, quad_mesh


def _ortho_scene(mesh, material, lights, size=16, **render_kw):
    return Scene(objects=(Object(mesh=mesh, material=material),), lights=tuple(lights),
                 camera=Camera(eye=(0, 0, 3), projection="orthographic", height=2.0, near=0.5, far=10),
                 image=ImageSettings(width=size, height=size), render=RenderSettings(**render_kw))


def _save(path, arr):
    Image.fromarray(np.asarray(arr, np.uint8)).save(path)
    return str(path)


def test_bilinear_weights_and_repeat_wrapping():
    tex = np.array([[[1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 1, 1]]], np.float32).reshape(-1, 3)
    info = np.array([[0, 2, 2]], np.int64)
    # texel centres: (i + .5) / W, v = 1 - (j + .5) / H
    assert sample_texture(tex, info, 0, 0.25, 0.75) == pytest.approx((1, 0, 0))
    assert sample_texture(tex, info, 0, 0.75, 0.25) == pytest.approx((1, 1, 1))
    # halfway between columns 0 and 1 of the top row
    assert sample_texture(tex, info, 0, 0.5, 0.75) == pytest.approx((0.5, 0.5, 0))
    # u = 0 lies between the last and the first column (repeat)
    assert sample_texture(tex, info, 0, 0.0, 0.75) == pytest.approx((0.5, 0.5, 0))
    assert sample_texture(tex, info, 0, 1.0, 0.75) == pytest.approx((0.5, 0.5, 0))
    assert sample_texture(tex, info, 0, 2.25, -0.25) == pytest.approx((1, 0, 0))
    # the exact centre: all four equally
    assert sample_texture(tex, info, 0, 0.5, 0.5) == pytest.approx((0.5, 0.5, 0.5))


def test_texture_orientation_red_corner_lands_top_left(tmp_path):
    t = np.full((4, 4, 3), 255, np.uint8)
    t[0, 0] = (255, 0, 0)              # image row 0 = top row, column 0 = left: u small, v large
    path = _save(tmp_path / "corner.png", t)
    mat = Material(ambient=(1, 1, 1), diffuse=(0, 0, 0), diffuse_map=path)
    img = render(_ortho_scene(quad_mesh(), mat, [], size=4, global_ambient=(1, 1, 1)))   # pixel = texel centre
    assert np.allclose(img[0, 0], (1, 0, 0))
    assert np.allclose(img[3, 3], (1, 1, 1)) and np.allclose(img[0, 3], (1, 1, 1)) and np.allclose(img[3, 0], (1, 1, 1))


@pytest.mark.parametrize("transfer", ["linear", "srgb"])
def test_unlit_fully_ambient_texture_shows_its_own_colours(tmp_path, transfer):
    rng = np.random.default_rng(1)
    t = rng.integers(0, 256, (8, 8, 3)).astype(np.uint8)
    path = _save(tmp_path / "t.png", t)
    mat = Material(ambient=(1, 1, 1), diffuse=(0, 0, 0), diffuse_map=path)
    sc = _ortho_scene(quad_mesh(), mat, [], size=8, global_ambient=(1, 1, 1))
    import dataclasses
    sc = dataclasses.replace(sc, image=dataclasses.replace(sc.image, transfer=transfer))
    from shadelab.conventions import to_png_bytes
    assert np.array_equal(to_png_bytes(render(sc), transfer), t)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_diffuse_map_multiplies_ka_and_kd_not_emission(tmp_path, shading):
    path = _save(tmp_path / "half.png", np.full((2, 2, 3), 51, np.uint8))   # t = 0.2 everywhere
    mat = Material(ambient=(0.5, 0.5, 0.5), diffuse=(0.5, 0.5, 0.5), emission=(0.1, 0, 0), diffuse_map=path)
    lt = Light(type="directional", direction=(0, 0, -1), ambient=(0.2, 0.2, 0.2), specular=(0, 0, 0))
    img = render(_ortho_scene(quad_mesh(), mat, [lt], size=8, shading=shading))
    expect = np.array([0.1, 0, 0]) + 0.2 * (0.5 * 0.2 + 0.5 * 1.0)
    assert np.allclose(img, expect, atol=1e-6)


def _flat_normal_png(tmp_path):
    return _save(tmp_path / "flat_nrm.png", np.tile(np.array([128, 128, 255], np.uint8), (4, 4, 1)))


def test_flat_normal_map_equals_no_normal_map(tmp_path):
    # (128, 128, 255) is 1/255 off the pole (0.0055 rad): the images agree within the map's quantization
    lights = [Light(type="point", position=(0.7, 0.5, 1.5), specular=(1, 1, 1))]
    base = Material(specular=(0.2, 0.2, 0.2), shininess=8)
    from dataclasses import replace
    a = render(_ortho_scene(quad_mesh(n=2), base, lights, size=32))
    b = render(_ortho_scene(quad_mesh(n=2), replace(base, normal_map=_flat_normal_png(tmp_path)), lights, size=32))
    from shadelab.conventions import quantize
    d = np.abs(quantize(a).astype(int) - quantize(b))
    assert d.max() <= 2 and d.mean() < 0.75


def _height_field_normal_map(tmp_path, n=16):
    """h(x, y) = 0.05 sin(2 pi u) cos(2 pi v) sampled at texel centres; normals (-h_u, -h_v, 1) in uv units."""
    j, i = np.mgrid[0:n, 0:n]
    u, v = (i + 0.5) / n, 1 - (j + 0.5) / n
    hu = 0.05 * 2 * math.pi * np.cos(2 * math.pi * u) * np.cos(2 * math.pi * v)
    hv = -0.05 * 2 * math.pi * np.sin(2 * math.pi * u) * np.sin(2 * math.pi * v)
    nrm = np.stack([-hu, -hv, np.ones_like(hu)], -1)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    path = _save(tmp_path / "h.png", np.floor((nrm + 1) / 2 * 255 + 0.5))
    return path, nrm


@pytest.mark.parametrize("space", ["eye", "tangent", "world"])
def test_analytic_height_field_normals_at_texel_centres(tmp_path, space):
    path, nrm = _height_field_normal_map(tmp_path)
    mat = Material(ambient=(0, 0, 0), diffuse=(1, 1, 1), normal_map=path)
    for direction in ((0, 0, -1), (-1, 0, -1), (0, -1, -1)):
        lt = Light(type="directional", direction=direction, specular=(0, 0, 0))
        # the quad spans the view: pixel centres = texel centres; T = +X (u), B = +Y (v), N = +Z
        img = render(_ortho_scene(quad_mesh(), mat, [lt], size=16, space=space))[:, :, 0]
        l = -np.array(direction, float) / np.linalg.norm(direction)
        expect = np.maximum(nrm @ l, 0)
        assert np.abs(img - expect).max() < 0.012, direction


def _mirrored_plane():
    """Two quads side by side; the right one has u mirrored (T = -X, w = -1)."""
    p = np.array([[-1, -1, 0], [0, -1, 0], [0, 1, 0], [-1, 1, 0], [0, -1, 0], [1, -1, 0], [1, 1, 0], [0, 1, 0]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [1, 0], [0, 0], [0, 1], [1, 1]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    return Mesh(p, faces, np.tile([0.0, 0, 1], (8, 1)), uv)


def test_handedness_on_a_mirrored_plane(tmp_path):
    m = _mirrored_plane()
    t = m.vertex_tangents()
    assert np.allclose(t[:4], [1, 0, 0, 1]) and np.allclose(t[4:], [-1, 0, 0, -1])
    tilt = np.array([0.6, 0.0, 0.8])                  # leans towards +T in tangent space
    path = _save(tmp_path / "tilt.png", np.tile(np.floor((tilt + 1) / 2 * 255 + 0.5), (4, 4, 1)))
    mat = Material(ambient=(0, 0, 0), diffuse=(1, 1, 1), normal_map=path)
    lt = Light(type="directional", direction=(-1, 0, 0), specular=(0, 0, 0))   # light from +X
    img = render(_ortho_scene(m, mat, [lt], size=16))[:, :, 0]
    # left half: normal (0.6, 0, 0.8) faces the light; right half: mirrored to (-0.6, 0, 0.8), n.l < 0
    assert np.allclose(img[:, :8], 0.6, atol=0.01)
    assert np.allclose(img[:, 8:], 0.0, atol=1e-6)
    # and with the bitangent: a tilt towards +B leans up (+Y) on both halves (v is not mirrored)
    path2 = _save(tmp_path / "tiltb.png", np.tile(np.floor((np.array([0, 0.6, 0.8]) + 1) / 2 * 255 + 0.5), (4, 4, 1)))
    from dataclasses import replace
    up = Light(type="directional", direction=(0, -1, 0), specular=(0, 0, 0))
    img = render(_ortho_scene(m, replace(mat, normal_map=path2), [up], size=16))[:, :, 0]
    assert np.allclose(img, 0.6, atol=0.01)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("with_map", [False, True])
def test_tangent_space_equals_eye_space(tmp_path, shading, with_map):
    path, _ = _height_field_normal_map(tmp_path)
    mat = Material(ambient=(0.1, 0.1, 0.1), diffuse=(0.8, 0.7, 0.6), specular=(0.6, 0.6, 0.6), shininess=16,
                   normal_map=path if with_map else None)
    lights = [Light(type="point", position=(1, 1.5, 2), attenuation=(1, 0.1, 0.02)),
              Light(type="spot", position=(-1, 0.5, 2), direction=(1, -0.2, -2), spot_cutoff=30, spot_exponent=3)]
    sc = Scene(objects=(Object(primitive="sphere", params=(("rings", 12), ("segments", 24)), material=mat,
                               rotate=(20, 30, 0)),),
               lights=tuple(lights), camera=Camera(eye=(0, 0, 3.2)), image=ImageSettings(width=48, height=48),
               render=RenderSettings(shading=shading))
    import dataclasses
    a = render(sc)
    b = render(dataclasses.replace(sc, render=dataclasses.replace(sc.render, space="tangent")))
    assert a.max() > 0.3
    np.testing.assert_allclose(a, b, atol=2e-5)


def test_missing_map_names_the_map_and_the_referencing_file(tmp_path):
    from shadelab.errors import ShadelabError
    (tmp_path / "m.mtl").write_text("newmtl a\nmap_Kd gone.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nusemtl a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n")
    with pytest.raises(ShadelabError) as e:
        render(str(tmp_path / "m.obj"), size=(8, 8))
    msg = str(e.value)
    assert "m.mtl" in msg and "gone.png" in msg and "diffuse_map" in msg


def test_grey_bump_map_is_refused_as_height_map(tmp_path):
    from shadelab.errors import ShadelabError
    Image.fromarray(np.full((4, 4), 128, np.uint8), "L").save(tmp_path / "h.png")
    (tmp_path / "m.mtl").write_text("newmtl a\nbump h.png\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nusemtl a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n")
    with pytest.raises(ShadelabError, match="height map"):
        render(str(tmp_path / "m.obj"), size=(8, 8))


def test_16_bit_and_grey_images(tmp_path):
    from shadelab.io.images import read_texture
    a16 = (np.arange(16, dtype=np.uint16).reshape(4, 4) * 4369)
    Image.fromarray(a16).save(tmp_path / "g16.png")
    t = read_texture(str(tmp_path / "g16.png"), None, "diffuse_map")
    assert t.shape == (4, 4, 3) and np.allclose(t[..., 0], a16 / 65535, atol=1e-6) and np.all(t[..., 0] == t[..., 2])
    Image.fromarray(np.zeros((2, 2, 4), np.uint8)).save(tmp_path / "rgba.png")
    assert read_texture(str(tmp_path / "rgba.png"), None, "diffuse_map").shape == (2, 2, 3)


def test_spot_with_its_texture_when_present():
    spot = SHARED / "assets" / "spot"
    if not (spot / "spot.obj").exists():
        pytest.skip("../shared/assets is absent")
    sc = Scene.load(str(spot / "spot.obj"))
    import dataclasses
    obj = dataclasses.replace(sc.objects[0], material=Material(diffuse_map=str(spot / "spot_texture.png")))
    img = render(dataclasses.replace(sc, objects=(obj,)), size=(64, 64))
    assert img.max() > 0.3
