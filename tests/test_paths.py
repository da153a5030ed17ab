"""render() (fused per tile) == the stage-by-stage path through Fragments == with the NumPy rasterizer."""
import dataclasses

import numpy as np
import pytest

from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene, render
from shadelab.pipeline import render_via_fragments

LIGHTS = (Light(type="point", position=(1.5, 2, 2.5), attenuation=(1, 0.1, 0.02)),
          Light(type="spot", position=(-1, 1, 3), direction=(1, -1, -3), spot_cutoff=20, spot_exponent=5))


def _scene(shading, samples=1, cull="none", two_sided=False, near=0.1):
    objs = (Object(primitive="torus", params=(("rings", 10), ("segments", 20)), rotate=(70, 10, 0),
                   material=Material(specular=(0.6, 0.6, 0.6), shininess=25)),
            Object(primitive="cube", translate=(0.2, -0.2, 1.2), rotate=(20, 30, 0),
                   material=Material(diffuse=(0.2, 0.5, 0.8))),
            Object(primitive="plane", translate=(0, -0.8, 0), scale=(3, 1, 3)))
    return Scene(objects=objs, lights=LIGHTS, camera=Camera(eye=(0.3, 0.8, 2.6), near=near),
                 image=ImageSettings(width=61, height=47, samples=samples, background=(0.1, 0.2, 0.3)),
                 render=RenderSettings(shading=shading, cull=cull, two_sided=two_sided))


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("samples,cull,two_sided,near", [(1, "none", False, 0.1), (2, "back", True, 0.1),
                                                          (1, "front", True, 1.5), (3, "none", False, 1.5)])
def test_fused_equals_fragments_equals_reference(shading, samples, cull, two_sided, near):
    sc = _scene(shading, samples, cull, two_sided, near)
    fused = render(sc)
    staged = render_via_fragments(sc)
    ref = render_via_fragments(sc, reference=True)
    assert fused.shape == (47, 61, 3) and fused.max() > 0.3
    # Fragments hold float32 barycentrics; the fused path keeps them in float64
    np.testing.assert_allclose(fused, staged, atol=1e-6)
    assert np.array_equal(fused == sc.image.background[0], staged == sc.image.background[0])
    np.testing.assert_allclose(fused, ref, atol=2e-5)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("samples", [1, 2])
def test_tiles_without_triangles_get_the_background(shading, samples):
    # a small, finely divided sphere in one corner of a wide frame: most tiles meet no triangle and
    # are filled without a pixel loop (tiles._empty_tile); flat has enough faces per sample to be
    # rasterized ahead (pipeline.raster_ahead).  The background is clamped like every other pixel.
    from shadelab.prepare import prepare
    from shadelab.raster.kernels import setup_and_bin
    from shadelab.workspace import fresh
    obj = Object(primitive="sphere", params=(("rings", 40), ("segments", 80)), translate=(-1.6, 0.9, 0),
                 scale=(0.3, 0.3, 0.3), material=Material(specular=(0.5, 0.5, 0.5), shininess=20))
    sc = Scene(objects=(obj,), lights=LIGHTS, camera=Camera(eye=(0, 0, 3)),
               image=ImageSettings(width=150, height=100, samples=samples, background=(0.2, 1.5, -0.5)),
               render=RenderSettings(shading=shading))
    prep = prepare(sc)
    starts = setup_and_bin(prep.clip, prep.faces, prep.width, prep.height, fresh())[6]
    assert (starts[1:] == starts[:-1]).mean() > 0.5          # most tiles are empty
    if shading == "flat" and samples == 1:
        assert len(prep.faces) >= prep.width * prep.height / 20  # rasterized ahead (VISIBLE_ONLY_PER_SAMPLE)
    fused = render(sc)
    staged = render_via_fragments(sc)
    np.testing.assert_allclose(fused, staged, atol=1e-6)
    empty = np.all(fused == np.float32([0.2, 1.0, 0.0]), axis=-1)
    assert empty.mean() > 0.8 and (~empty).sum() > 100
    assert np.array_equal(empty, np.all(staged == np.float32([0.2, 1.0, 0.0]), axis=-1))


@pytest.mark.parametrize("two_sided", [False, True])
def test_fused_phong_tiles_equal_the_general_path_bit_for_bit(two_sided):
    # one object: every tile takes the fused plain-Phong path (tiles._plain_phong_pixels); the same
    # torus split into two objects (odd and even faces): every tile mixes them, so leaves it and takes
    # _phong_tile (entry list, regrouped by object).  Same pixels, bit for bit.
    from shadelab import Mesh
    from shadelab.mesh import torus
    t = torus(0.7, 0.3, 12, 24)
    mat = Material(specular=(0.6, 0.6, 0.6), shininess=25)
    common = dict(rotate=(70, 10, 0), material=mat)
    whole = (Object(mesh=t, **common),)
    halves = tuple(Object(mesh=Mesh(t.positions, t.faces[k::2], t.normals, t.uvs), **common) for k in (0, 1))
    shots = []
    for objs in (whole, halves):
        sc = Scene(objects=objs, lights=LIGHTS, camera=Camera(eye=(0.3, 0.8, 2.6)),
                   image=ImageSettings(width=80, height=72, background=(0.1, 0.2, 0.3)),
                   render=RenderSettings(shading="phong", two_sided=two_sided))
        shots.append(render(sc))
    assert (shots[0] != np.float32(0.1)).any() and shots[0].max() > 0.3
    assert np.array_equal(shots[0].view(np.uint32), shots[1].view(np.uint32))


def _textured_scene(tmp_path, samples, cull, two_sided, near, space):
    """_scene's objects plus a sphere with a diffuse map and one with a normal map (lit per face by
    shade_surface in tangent space: the non-plain path of shading.light_faces)."""
    from PIL import Image
    rng = np.random.default_rng(7)
    tex = str(tmp_path / "tex.png")
    Image.fromarray(rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)).save(tex)
    bumps = rng.normal(0, 0.3, (8, 8, 3)) + (0, 0, 1)
    bumps /= np.linalg.norm(bumps, axis=-1, keepdims=True)
    nmap = str(tmp_path / "nmap.png")
    Image.fromarray(np.floor((bumps + 1) / 2 * 255 + 0.5).astype(np.uint8)).save(nmap)
    sc = _scene("flat", samples, cull, two_sided, near)
    extra = (Object(primitive="sphere", translate=(-0.7, 0.3, 0.6), scale=(0.4, 0.4, 0.4),
                    material=Material(diffuse_map=tex)),
             Object(primitive="sphere", translate=(0.8, 0.4, 0.3), scale=(0.35, 0.35, 0.35),
                    material=Material(normal_map=nmap, specular=(0.5, 0.5, 0.5), shininess=12)))
    return dataclasses.replace(sc, objects=sc.objects + extra,
                               render=dataclasses.replace(sc.render, space=space))


@pytest.mark.parametrize("samples,cull,two_sided,near,space", [(1, "none", False, 0.1, "eye"),
                                                                (2, "back", True, 0.1, "tangent"),
                                                                (1, "front", True, 1.5, "world"),
                                                                (3, "none", False, 1.5, "tangent")])
def test_flat_lit_only_where_seen_equals_every_face_lit_bit_for_bit(tmp_path, monkeypatch, samples, cull, two_sided,
                                                                     near, space):
    # pipeline.raster_ahead: rasterize first, light only the faces that win a sample, shade from the
    # stored winners; against lighting every face and rasterizing each tile as it is shaded
    from shadelab import pipeline
    sc = _textured_scene(tmp_path, samples, cull, two_sided, near, space)
    shots = []
    for per_sample in (0.0, 1e9):              # always, never
        monkeypatch.setattr(pipeline, "VISIBLE_ONLY_PER_SAMPLE", per_sample)
        shots.append(render(sc))
    assert (shots[0] != np.float32(0.1)).any() and shots[0].max() > 0.3
    assert np.array_equal(shots[0].view(np.uint32), shots[1].view(np.uint32))


@pytest.mark.parametrize("samples,cull", [(1, "none"), (2, "back"), (1, "front")])
def test_raster_ahead_marks_exactly_the_faces_that_win_a_sample(samples, cull):
    from shadelab.pipeline import _drawn_faces, _face_ids, raster_ahead, rasterize
    from shadelab.prepare import prepare
    from shadelab.raster.kernels import setup_and_bin
    from shadelab.workspace import fresh
    prep = prepare(_scene("flat", samples, cull, near=1.5))
    setup = list(setup_and_bin(prep.clip, _drawn_faces(prep), prep.width, prep.height, fresh()))
    setup[2] = _face_ids(prep, setup[2])
    mark, winners = raster_ahead(prep, setup, fresh(), per_sample=0.0)
    frags = rasterize(prep)
    seen = np.unique(frags.face[frags.face >= 0])
    assert len(seen) > 50 and mark.shape == (len(prep.faces),)
    assert np.array_equal(np.flatnonzero(mark), seen)
    # winners holds raster triangles per tile entry; their faces cover what the frame shows
    assert np.array_equal(np.unique(setup[2][winners[winners >= 0]]), seen)
    # the decision: not for Gouraud or Phong, nor when the faces are few for the samples; then flat
    # with culling lights the faces that are drawn (a culled face's colour is never read), else all
    never = raster_ahead(prep, setup, fresh(), per_sample=1e9)[0]
    if cull == "none":
        assert never.shape == (0,)
    else:
        assert never.shape == (len(prep.faces),) and 0 < len(prep.draw) < len(prep.faces)
        assert np.array_equal(np.flatnonzero(never), prep.draw)
    prep_g = prepare(_scene("gouraud", samples, cull, near=1.5))
    assert raster_ahead(prep_g, setup, fresh(), per_sample=0.0)[1].shape[0] == 0


def test_facing_is_worked_out_only_for_culling_and_two_sided_lighting():
    # prepare skips the facing test (face_front has no rows) when nothing reads it; the images of
    # every combination are pinned by the tests above (fused == Fragments == reference)
    from shadelab.prepare import prepare
    faces = len(prepare(_scene("phong")).faces)
    assert prepare(_scene("phong")).face_front.shape == (0,)
    assert prepare(_scene("flat", cull="none", two_sided=True)).face_front.shape == (faces,)
    for cull in ("back", "front"):
        prep = prepare(_scene("gouraud", cull=cull))
        assert prep.face_front.shape == (faces,)
        assert len(prep.draw) == (prep.face_front if cull == "back" else ~prep.face_front).sum() < faces


@pytest.mark.parametrize("two_sided,textured", [(False, False), (True, False), (False, True)])
def test_plain_gouraud_vertex_colours_come_summed_bit_for_bit(tmp_path, two_sided, textured):
    # render() asks the light stage for one summed colour per vertex and side where nothing needs the
    # three parts apart (no diffuse map): the very sums the nine columns give, in the same order
    from PIL import Image
    from shadelab.pipeline import light_stage
    from shadelab.prepare import prepare
    path = str(tmp_path / "t.png")
    Image.fromarray(np.arange(48, dtype=np.uint8).reshape(4, 4, 3) * 5).save(path)
    sc = _scene("gouraud", two_sided=two_sided)
    if textured:
        sc = dataclasses.replace(sc, objects=(dataclasses.replace(
            sc.objects[0], material=dataclasses.replace(sc.objects[0].material, diffuse_map=path)),) + sc.objects[1:])
    prep = prepare(sc)
    _, front_parts, back_parts = light_stage(prep)
    _, front, back = light_stage(prep, summed=True)
    assert (back is front) != two_sided and (back_parts is front_parts) != two_sided
    if textured:
        assert front.shape == front_parts.shape == (len(prep.p), 9)
        assert np.array_equal(front, front_parts)
        return
    for summed, parts in ((front, front_parts), (back, back_parts)):
        assert summed.shape == (len(prep.p), 3)
        expected = (parts[:, 0:3] + parts[:, 3:6]) + parts[:, 6:9]
        assert np.array_equal(summed.view(np.uint64), expected.view(np.uint64))
    assert front.min() >= 0 and front.max() > 0.3
    if two_sided:
        assert not np.array_equal(front, back)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("samples,two_sided", [(1, False), (2, True)])
def test_tangent_and_uv_rows_are_neither_written_nor_read_when_nothing_needs_them(shading, samples, two_sided):
    # no map and no tangent space: prepare leaves the tangent and uv rows as they were (NaN here), and
    # the image is the same bit for bit as with those rows zero
    from shadelab.prepare import prepare
    from shadelab.workspace import default
    sc = _scene(shading, samples=samples, two_sided=two_sided)
    ws = default()
    prep = prepare(sc, ws)
    assert not prep.reads_tangents and not prep.reads_uv
    shots = []
    for fill in (0.0, np.nan):
        prep.tangents[:] = fill
        prep.uv[:] = fill
        shots.append(render(sc))
        assert ws.get("prep.t", prep.tangents.shape, np.float64) is prep.tangents      # the same rows
        assert np.isnan(prep.tangents).all() == np.isnan(fill) and np.isnan(prep.uv).all() == np.isnan(fill)
    assert np.isfinite(shots[1]).all() and shots[1].max() > 0.3
    assert np.array_equal(shots[0].view(np.uint32), shots[1].view(np.uint32))
    tangent_space = prepare(dataclasses.replace(sc, render=dataclasses.replace(sc.render, space="tangent")), ws)
    assert tangent_space.reads_tangents and not tangent_space.reads_uv
    assert np.isfinite(tangent_space.tangents).all() and (tangent_space.tangents[:, 3] != 0).all()


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_a_map_on_a_mesh_without_uvs_samples_at_zero_whatever_the_rows_held(tmp_path, shading):
    # a diffuse map makes the uv rows read: a mesh without uvs gets zeros written there, the same
    # image bit for bit as explicit zero uvs, even after a frame that left the rows NaN
    from PIL import Image
    from shadelab import Mesh
    from shadelab.workspace import default
    from helpers import matte, ortho_front, quad_mesh
    path = str(tmp_path / "t.png")
    Image.fromarray((np.arange(48, dtype=np.uint8).reshape(4, 4, 3) * 5 + 10)).save(path)
    q = quad_mesh(n=3)
    light = (Light(type="point", position=(0.5, 0.5, 2)),)
    shots = []
    for uvs in (None, np.zeros((len(q.positions), 2))):
        mesh = Mesh(q.positions, q.faces, q.normals, uvs)
        sc = Scene(objects=(Object(mesh=mesh, material=matte(kd=0.8, ka=0.2, diffuse_map=path)),), lights=light,
                   camera=ortho_front(), image=ImageSettings(width=20, height=20),
                   render=RenderSettings(shading=shading))
        plain = dataclasses.replace(sc, objects=(Object(mesh=mesh, material=matte(kd=0.8, ka=0.2)),))
        render(plain)                                 # leaves the uv rows unwritten ...
        default().get("prep.uv", (len(q.positions), 2), np.float64)[:] = np.nan      # ... and NaN
        shots.append(render(sc))
    assert np.isfinite(shots[0]).all() and shots[0].max() > 0.05
    assert np.array_equal(shots[0].view(np.uint32), shots[1].view(np.uint32))
