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


# kernels._render_tile writes the background unclamped where a frame has one sample per pixel
# (render(Scene(image=ImageSettings(width=4, height=4, background=(0.2, 1.5, -0.5)))) has 1.5 and -0.5);
# strict, so the fix shows as an XPASS to drop this mark
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("samples", [1, 2])
def test_tiles_without_triangles_get_the_background(shading, samples):
    # a small, finely divided sphere in one corner of a wide frame: most tiles meet no triangle (their
    # lists are empty) and get the background, clamped like every other pixel
    from shadelab.pipeline import set_up
    from shadelab.prepare import prepare
    from shadelab.workspace import fresh
    obj = Object(primitive="sphere", params=(("rings", 40), ("segments", 80)), translate=(-1.6, 0.9, 0),
                 scale=(0.3, 0.3, 0.3), material=Material(specular=(0.5, 0.5, 0.5), shininess=20))
    sc = Scene(objects=(obj,), lights=LIGHTS, camera=Camera(eye=(0, 0, 3)),
               image=ImageSettings(width=150, height=100, samples=samples, background=(0.2, 1.5, -0.5)),
               render=RenderSettings(shading=shading))
    prep = prepare(sc)
    starts = set_up(prep, fresh())[1].starts
    assert (starts[1:] == starts[:-1]).mean() > 0.5          # most tiles are empty
    fused = render(sc)
    staged = render_via_fragments(sc)
    np.testing.assert_allclose(fused, staged, atol=1e-6)
    empty = np.all(fused == np.float32([0.2, 1.0, 0.0]), axis=-1)
    assert empty.mean() > 0.8 and (~empty).sum() > 100
    assert np.array_equal(empty, np.all(staged == np.float32([0.2, 1.0, 0.0]), axis=-1))


@pytest.mark.parametrize("two_sided", [False, True])
def test_fused_phong_tiles_equal_the_general_path_bit_for_bit(two_sided):
    # one object, and the same torus split into two objects (odd and even faces), so that every batch
    # of pixels mixes them: the same pixels, bit for bit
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


def _textured_scene(tmp_path, samples, cull, two_sided, near, space, shading="flat"):
    """_scene's objects plus a sphere with a diffuse map and one with a normal map."""
    from PIL import Image
    rng = np.random.default_rng(7)
    tex = str(tmp_path / "tex.png")
    Image.fromarray(rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)).save(tex)
    bumps = rng.normal(0, 0.3, (8, 8, 3)) + (0, 0, 1)
    bumps /= np.linalg.norm(bumps, axis=-1, keepdims=True)
    nmap = str(tmp_path / "nmap.png")
    Image.fromarray(np.floor((bumps + 1) / 2 * 255 + 0.5).astype(np.uint8)).save(nmap)
    sc = _scene(shading, samples, cull, two_sided, near)
    extra = (Object(primitive="sphere", translate=(-0.7, 0.3, 0.6), scale=(0.4, 0.4, 0.4),
                    material=Material(diffuse_map=tex)),
             Object(primitive="sphere", translate=(0.8, 0.4, 0.3), scale=(0.35, 0.35, 0.35),
                    material=Material(normal_map=nmap, specular=(0.5, 0.5, 0.5), shininess=12)))
    return dataclasses.replace(sc, objects=sc.objects + extra,
                               render=dataclasses.replace(sc.render, space=space))


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("samples,cull,two_sided,near,space", [(1, "none", False, 0.1, "eye"),
                                                                (2, "back", True, 0.1, "tangent"),
                                                                (1, "front", True, 1.5, "world"),
                                                                (3, "none", False, 1.5, "tangent")])
def test_maps_fused_equals_fragments_equals_reference(tmp_path, shading, samples, cull, two_sided, near, space):
    # diffuse and normal maps, tangent space, culling, two-sided lighting and clipping: render() ==
    # the stage-by-stage path == the stage-by-stage path with the NumPy rasterizer
    sc = _textured_scene(tmp_path, samples, cull, two_sided, near, space, shading)
    fused = render(sc)
    staged = render_via_fragments(sc)
    ref = render_via_fragments(sc, reference=True)
    assert (fused != np.float32(0.1)).any() and fused.max() > 0.3
    np.testing.assert_allclose(fused, staged, atol=1e-6)
    np.testing.assert_allclose(fused, ref, atol=2e-5)


def test_facing_is_worked_out_for_culling_and_two_sided_lighting():
    # prepare's facing test (kernels.prepare_faces) runs only when culling or two-sided lighting reads
    # it (every face front otherwise); culling draws exactly the faces of the facing kept
    from shadelab.prepare import prepare
    faces = len(prepare(_scene("phong")).faces)
    plain = prepare(_scene("phong"))
    assert plain.face_front.shape == (faces,) and plain.face_front.all() and len(plain.draw) == faces
    two_sided = prepare(_scene("flat", cull="none", two_sided=True))
    assert 0 < two_sided.face_front.sum() < faces and len(two_sided.draw) == faces
    for cull in ("back", "front"):
        prep = prepare(_scene("gouraud", cull=cull))
        kept = prep.face_front if cull == "back" else ~prep.face_front
        assert np.array_equal(prep.draw, np.flatnonzero(kept)) and 0 < len(prep.draw) < faces
        assert np.array_equal(prep.face_front, two_sided.face_front)


def _points(prep, rows, geo, back):
    """Surface points for _shade: geo = (p, n, tangent xyzw, uv), per row its face's or vertex's object
    and material (rows index faces or vertices), lit from behind where back."""
    p, n, t, uv = geo
    return p, n, t, uv, rows, back


def _shade(prep, points):
    """shade_points on the points, BATCH at a time: (len, LIT_FIELDS)."""
    from shadelab import kernels as K
    p, n, t, uv, rows, back = points
    out = np.empty((len(p), K.LIT_FIELDS))
    for s in range(0, len(p), K.BATCH):
        e = min(s + K.BATCH, len(p))
        pts = K.point_rows()
        w = K.point_view(pts)
        w[K.PP:K.PP + 3, :e - s], w[K.PN:K.PN + 3, :e - s] = p[s:e].T, n[s:e].T
        w[K.PT:K.PT + 4, :e - s], w[K.PUV:K.PUV + 2, :e - s] = t[s:e].T, uv[s:e].T
        w[K.POBJ, :e - s], w[K.PMAT, :e - s], w[K.PBACK, :e - s] = rows[0][s:e], rows[1][s:e], np.broadcast_to(back, len(p))[s:e]
        K.shade_points(pts, e - s, prep.look, out[s:e])
    return out


@pytest.mark.parametrize("two_sided", [False, True])
def test_gouraud_vertices_are_lit_by_shade_points_each_side(two_sided):
    # pipeline.light for Gouraud: per vertex the two parts shade_points gives at the vertex, lit from
    # behind for the back side of two-sided lighting
    from shadelab.pipeline import light
    from shadelab.prepare import prepare
    prep = prepare(_scene("gouraud", two_sided=two_sided))
    lit = light(prep)
    assert lit.shape == (len(prep.p), 2 if two_sided else 1, 6)
    geo = (prep.p, prep.n, prep.tangents, prep.uv)
    for side in range(lit.shape[1]):
        want = _shade(prep, _points(prep, (prep.vert_obj, prep.vert_mat), geo, side))
        np.testing.assert_allclose(lit[:, side], want, rtol=1e-12, atol=1e-14)
    assert lit[:, 0].max() > 0.3
    if two_sided:
        assert not np.array_equal(lit[:, 0], lit[:, 1])


@pytest.mark.parametrize("provoking,two_sided", [(False, False), (True, False), (False, True)])
def test_flat_faces_are_lit_once_at_the_centroid_or_the_provoking_vertex(tmp_path, provoking, two_sided):
    # pipeline.light for flat: per face shade_points at its centroid with the unit geometric normal
    # (flat_normal = "face") or at its last vertex ("provoking"), a back face of two-sided lighting lit
    # from behind, and the texel of a diffuse map at the centroid's uv multiplying the textured part
    from PIL import Image
    from shadelab.pipeline import light
    from shadelab.prepare import prepare
    path = str(tmp_path / "t.png")
    Image.fromarray(np.arange(48, dtype=np.uint8).reshape(4, 4, 3) * 5 + 10).save(path)
    sc = _scene("flat", two_sided=two_sided)
    sc = dataclasses.replace(sc, objects=(dataclasses.replace(
        sc.objects[0], material=dataclasses.replace(sc.objects[0].material, diffuse_map=path)),) + sc.objects[1:],
        render=dataclasses.replace(sc.render, flat_normal="provoking" if provoking else "face"))
    prep = prepare(sc)
    lit = light(prep)
    assert lit.shape == (len(prep.faces), 1, 6)
    f = prep.faces
    if provoking:
        geo = (prep.p[f[:, 2]], prep.n[f[:, 2]], prep.tangents[f[:, 2]], prep.uv[f[:, 2]])
    else:
        a, b, c = (prep.p[f[:, k]] for k in range(3))
        n = np.cross(b - a, c - a)
        t = prep.tangents[f].sum(1)
        t[:, 3] = prep.tangents[f[:, 0], 3]
        geo = ((a + b + c) / 3, n / np.linalg.norm(n, axis=1, keepdims=True), t, prep.uv[f].mean(1))
    back = two_sided & ~prep.face_front
    parts = _shade(prep, _points(prep, (prep.face_obj, prep.face_mat), geo, back))
    from shadelab.kernels import DIFFUSE_MAP, sample_texture
    texel = np.ones((len(f), 3))
    tid = prep.materials[prep.face_mat, DIFFUSE_MAP].astype(int)
    assert 0 < (tid >= 0).sum() < len(f)
    for i in np.flatnonzero(tid >= 0):
        texel[i] = sample_texture(prep.tex_data, prep.tex_info, tid[i], *geo[3][i])
    np.testing.assert_allclose(lit[:, 0, :3], parts[:, :3] + texel * parts[:, 3:], rtol=1e-12, atol=1e-14)
    assert (lit[:, 0, 3:] == 0).all() and lit[:, 0, :3].max() > 0.3


def test_the_rows_prepare_writes_do_not_depend_on_what_the_workspace_held():
    # prepare writes every vertex row (tangent (0, 0, 0, 1) where none is needed, uv 0 where a mesh has
    # none: the next test) and every face row, over buffers a previous frame left: NaN there changes nothing, bit for bit
    from shadelab.prepare import prepare
    from shadelab.workspace import default
    for shading, two_sided, space in (("flat", False, "eye"), ("gouraud", True, "world"), ("phong", True, "tangent")):
        sc = _scene(shading, samples=2, two_sided=two_sided)
        sc = dataclasses.replace(sc, render=dataclasses.replace(sc.render, space=space))
        shots = []
        for fill in (0.0, np.nan):
            prep = prepare(sc, default())
            prep.geometry.vtx[:] = fill
            prep.clip[:] = fill
            shots.append(render(sc))
        assert np.isfinite(shots[1]).all() and shots[1].max() > 0.3
        assert np.array_equal(shots[0].view(np.uint32), shots[1].view(np.uint32))
        prep = prepare(sc, default())
        if space != "tangent":
            assert (prep.tangents == (0, 0, 0, 1)).all() and np.isfinite(prep.uv).all()
        else:
            assert np.isfinite(prep.tangents).all() and (np.abs(prep.tangents[:, 3]) == 1).all()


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
