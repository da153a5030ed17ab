"""Mesh files: OBJ/MTL as the contract reads them, other formats through trimesh, same images."""
import numpy as np
import pytest
import trimesh

from shadelab import Camera, ImageSettings, Light, Material, Mesh, Object, RenderSettings, Scene, render
from shadelab.io.meshes import load_mesh
from shadelab.io.obj import read_mtl
from shadelab.mesh import area_weighted_normals, torus
from helpers import SHARED

LIGHTS = (Light(type="point", position=(2, 2, 3), specular=(1, 1, 1)),)
MAT = Material(specular=(0.5, 0.5, 0.5), shininess=20)


def _scene(*objects, shading="phong"):
    return Scene(objects=objects, lights=LIGHTS, camera=Camera(eye=(0, 0.5, 3.5)),
                 image=ImageSettings(width=64, height=64), render=RenderSettings(shading=shading))


def _write_obj(path, p, faces, normals=None, extra=""):
    lines = [extra] if extra else []
    lines += [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in p]
    if normals is not None:
        lines += [f"vn {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in normals]
        lines += [f"f {a+1}//{a+1} {b+1}//{b+1} {c+1}//{c+1}" for a, b, c in faces]
    else:
        lines += [f"f {a+1} {b+1} {c+1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_obj_and_ply_of_the_same_mesh_give_the_same_image(tmp_path, shading):
    m = trimesh.creation.icosphere(2)
    _write_obj(tmp_path / "a.obj", m.vertices, m.faces)
    trimesh.Trimesh(m.vertices, m.faces, process=False).export(tmp_path / "a.ply")
    a = render(_scene(Object(mesh=str(tmp_path / "a.obj"), material=MAT), shading=shading))
    b = render(_scene(Object(mesh=str(tmp_path / "a.ply"), material=MAT), shading=shading))
    assert a.max() > 0.3
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_obj_vn_used_as_given_and_missing_normals_area_weighted(tmp_path):
    m = trimesh.creation.icosphere(1)
    weird = np.tile([0.0, 0.0, 1.0], (len(m.vertices), 1))
    _write_obj(tmp_path / "n.obj", m.vertices, m.faces, normals=weird)
    assert np.allclose(load_mesh(str(tmp_path / "n.obj")).normals, weird)   # not renormalized, not recomputed
    _write_obj(tmp_path / "nn.obj", m.vertices, m.faces)
    loaded = load_mesh(str(tmp_path / "nn.obj"))
    got = loaded.normals[np.argsort(loaded.position_id)]     # back in v order
    fn = np.cross(m.vertices[m.faces[:, 1]] - m.vertices[m.faces[:, 0]], m.vertices[m.faces[:, 2]] - m.vertices[m.faces[:, 0]])
    acc = np.zeros_like(m.vertices)
    for k in range(3):
        np.add.at(acc, m.faces[:, k], fn)
    assert np.allclose(got, acc / np.linalg.norm(acc, axis=1, keepdims=True))


def test_uv_seams_do_not_crease_generated_normals(tmp_path):
    # two triangles sharing v 2 and 3 but with different vt: still one normal per v index
    (tmp_path / "s.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 1\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt .5 .5\n"
                                    "f 1/1 2/2 3/3\nf 1/5 3/4 4/4\n")
    m = load_mesh(str(tmp_path / "s.obj"))
    assert len(m.positions) == 6                     # split by (v, vt)
    n = {tuple(np.round(p, 6)): tuple(np.round(q, 6)) for p, q in zip(m.positions, m.normals)}
    assert len(n) == 4                               # but each position keeps one normal


def test_positions_shared_by_index_not_value_unless_weld(tmp_path):
    # two faces meeting at an edge with duplicated positions (like teapot seams)
    (tmp_path / "d.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nf 1 2 3\nf 4 6 5\n")
    m = load_mesh(str(tmp_path / "d.obj"))
    assert not np.allclose(m.normals[1], m.normals[3])
    w = m.welded()
    assert np.allclose(w.normals[1], w.normals[3])


def test_polygons_split_as_a_fan_from_the_first_vertex(tmp_path):
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv -1 .5 0\nf 1 2 3 4 5\n")
    m = load_mesh(str(tmp_path / "q.obj"))
    assert m.faces.tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4]]


def test_mtl_fields_map_onto_the_material(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl a\nKa 0.1 0.2 0.3\nKd 0.4 0.5 0.6\nKs 0.7 0.8 0.9\nNs 33\nKe 0.01 0.02 0.03\n"
                                    "map_Kd -s 1 1 1 tex.png\nmap_Bump -bm 0.5 nrm.png\nnewmtl b\nKd 1 0 0\nbump h.png\n"
                                    "norm n2.png\n")
    mats = read_mtl(str(tmp_path / "m.mtl"))
    a, b = mats["a"], mats["b"]
    assert a.ambient == (0.1, 0.2, 0.3) and a.diffuse == (0.4, 0.5, 0.6) and a.specular == (0.7, 0.8, 0.9)
    assert a.shininess == 33 and a.emission == (0.01, 0.02, 0.03)
    assert a.diffuse_map.endswith("tex.png") and a.normal_map.endswith("nrm.png")
    assert b.normal_map.endswith("n2.png")           # named twice: the last wins
    assert b.ambient == (0.2, 0.2, 0.2)              # missing keys keep the contract's defaults


def test_usemtl_assigns_materials_per_face(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 1 0 0\nKa 0 0 0\nnewmtl green\nKd 0 1 0\nKa 0 0 0\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
                                    "usemtl red\nf 1 2 3\nusemtl green\nf 1 3 4\n")
    sc = Scene(objects=(Object(mesh=str(tmp_path / "m.obj")),),
               lights=(Light(type="directional", direction=(0, 0, -1), specular=(0, 0, 0)),),
               camera=Camera(eye=(0, 0, 3), projection="orthographic", height=2.2),
               image=ImageSettings(width=32, height=32))
    img = render(sc)
    assert np.allclose(img[28, 26], (1, 0, 0)) and np.allclose(img[4, 4], (0, 1, 0))


def test_a_mesh_split_into_two_objects_gives_the_same_image():
    m = torus(0.7, 0.3, 12, 24)
    half = len(m.faces) // 2
    a = Mesh(m.positions, m.faces[:half], m.normals, m.uvs)
    b = Mesh(m.positions, m.faces[half:], m.normals, m.uvs)
    whole = render(_scene(Object(mesh=m, material=MAT, rotate=(50, 0, 0))))
    split = render(_scene(Object(mesh=a, material=MAT, rotate=(50, 0, 0)),
                          Object(mesh=b, material=MAT, rotate=(50, 0, 0))))
    np.testing.assert_array_equal(whole, split)


@pytest.mark.parametrize("ext", ["stl", "off", "glb"])
def test_other_formats_load_through_trimesh(tmp_path, ext):
    m = trimesh.creation.icosphere(2)
    path = tmp_path / f"a.{ext}"
    m.export(path)
    mesh = load_mesh(str(path))
    assert len(mesh.faces) == len(m.faces)
    img = render(_scene(Object(mesh=str(path), material=MAT), shading="gouraud"))
    ref = render(_scene(Object(mesh=Mesh(m.vertices, m.faces), material=MAT), shading="gouraud"))
    assert np.abs(img - ref).max() < 0.02


def test_trimesh_object_accepted_as_mesh():
    m = trimesh.creation.icosphere(2)
    img = render(_scene(Object(mesh=m, material=MAT)))
    assert img.max() > 0.3


def test_real_assets_load_when_present():
    bunny = SHARED / "assets" / "bunny" / "stanford-bunny.obj"
    if not bunny.exists():
        pytest.skip("../shared/assets is absent")
    m = load_mesh(str(bunny))
    assert len(m.faces) == 69451
    img = render(str(bunny), size=(96, 96))
    assert (img.sum(axis=2) > 0).mean() > 0.15        # the default camera frames it


@pytest.mark.parametrize("encoding", ["binary", "ascii"])
def test_ply_normals_and_fast_path_agree_with_trimesh(tmp_path, encoding):
    from shadelab.io.ply import read_binary_ply
    m = trimesh.creation.icosphere(2)
    n = np.tile([0.0, 0.6, 0.8], (len(m.vertices), 1))
    t = trimesh.Trimesh(m.vertices, m.faces, vertex_normals=n, process=False)
    path = tmp_path / f"n_{encoding}.ply"
    path.write_bytes(trimesh.exchange.ply.export_ply(t, vertex_normal=True, encoding=encoding))
    fast = read_binary_ply(path.read_bytes())
    assert (fast is not None) == (encoding == "binary")        # ASCII goes through trimesh
    mesh = load_mesh(str(path))
    assert mesh.normals_given and np.allclose(mesh.normals, n, atol=1e-6)
    assert np.allclose(mesh.positions, m.vertices, atol=1e-6) and np.array_equal(mesh.faces, m.faces)


def test_ply_fast_path_declines_polygons(tmp_path):
    from shadelab.io.ply import read_binary_ply
    import struct
    header = (b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
              b"property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n")
    body = struct.pack("<12f", 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0) + struct.pack("<B4i", 4, 0, 1, 2, 3)
    (tmp_path / "q.ply").write_bytes(header + body)
    assert read_binary_ply(header + body) is None
    assert len(load_mesh(str(tmp_path / "q.ply")).faces) == 2    # trimesh splits the quad


def test_fetch_order_numbers_vertices_by_first_use_and_unused_last():
    from shadelab.mesh import fetch_order
    faces = np.array([[4, 1, 0], [1, 2, 4], [5, 0, 2]])
    assert fetch_order(faces, 7).tolist() == [4, 1, 0, 2, 5, 3, 6]


def _scrambled_torus(seed=3):
    """A torus with uvs whose vertices are numbered at random (so fetch order renumbers them)."""
    t = torus(0.7, 0.3, 12, 20)
    perm = np.random.default_rng(seed).permutation(len(t.positions))
    new_id = np.empty_like(perm)
    new_id[perm] = np.arange(len(perm))
    return t.positions[perm], new_id[t.faces], t.normals[perm], t.uvs[perm]


@pytest.fixture(scope="module")
def bump_map(tmp_path_factory):
    from PIL import Image
    d = tmp_path_factory.mktemp("bump")
    h = np.random.default_rng(5).normal(size=(8, 8))
    gy, gx = np.gradient(np.kron(h, np.ones((4, 4))))
    n = np.stack([-gx, -gy, np.full_like(gx, 1.2)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    Image.fromarray(np.round((n + 1) / 2 * 255).astype(np.uint8), "RGB").save(d / "n.png")
    Image.fromarray((np.indices((32, 32)).sum(0) % 2 * 200 + 30).astype(np.uint8), "L").convert("RGB").save(d / "d.png")
    return str(d / "d.png"), str(d / "n.png")


@pytest.mark.parametrize("settings", [dict(shading="flat"), dict(shading="flat", flat_normal="provoking"),
                                      dict(shading="gouraud", two_sided=True), dict(shading="gouraud", cull="back"),
                                      dict(shading="phong", space="tangent"), dict(shading="phong", space="object"),
                                      dict(shading="phong", lighting="phong", viewer="infinite")])
@pytest.mark.parametrize("textured", [False, True])
def test_fetch_order_gives_the_same_image(monkeypatch, bump_map, settings, textured):
    """A mesh renumbered in fetch order (Mesh.in_fetch_order, forced on by the threshold) gives the same
    bits as the mesh as given: the same faces in the same order, every vertex with its own attributes."""
    import shadelab.mesh as mesh_module
    p, f, n, uv = _scrambled_torus()
    mat = Material(ambient=(0.2, 0.2, 0.2), diffuse=(0.8, 0.7, 0.6), specular=(0.6, 0.6, 0.6), shininess=30,
                   **(dict(diffuse_map=bump_map[0], normal_map=bump_map[1]) if textured else {}))

    def image(mesh):
        sc = Scene(objects=(Object(mesh=mesh, rotate=(50, 20, 0), material=mat),), lights=LIGHTS,
                   camera=Camera(eye=(0, 0.5, 2.5)), image=ImageSettings(width=48, height=48),
                   render=RenderSettings(**settings))
        return render(sc)

    given = Mesh(p, f, n, uv)
    monkeypatch.setattr(mesh_module, "FETCH_ORDER_VERTICES", 10**9)
    as_given = image(given)
    assert given.in_fetch_order() is given
    renumbered = Mesh(p, f, n, uv)
    monkeypatch.setattr(mesh_module, "FETCH_ORDER_VERTICES", 0)
    fetched = renumbered.in_fetch_order()
    assert fetched is not renumbered and not np.array_equal(fetched.faces, f)
    assert np.array_equal(fetched.positions[fetched.faces], p[f])      # the same faces, corner for corner
    assert np.array_equal(image(renumbered), as_given)
    assert fetched.in_fetch_order() is fetched                          # in fetch order already
