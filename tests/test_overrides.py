"""shadelab.overrides: dotted paths over the scene tree, canonical trees and TOML round trips (no renders)."""
import dataclasses

import numpy as np
import pytest

from shadelab import Camera, ImageSettings, Light, Material, Mesh, Object, RenderSettings, Scene, ShadelabError
from shadelab import overrides as O
from shadelab.scenefile import TABLES

SCENE = """
[image]
width = 40
height = 30
[camera]
eye = [0, 0, 4]
[[lights]]
type = "point"
position = [2, 2, 2]
[[objects]]
primitive = "sphere"
radius = 0.8
[objects.material]
diffuse = [0.9, 0.4, 0.1]
[[objects]]
primitive = "cube"
translate = [1, 0, 0]
"""


@pytest.fixture
def scene(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SCENE)
    return Scene.load(str(p))


def _tri_mesh(source=None):
    return Mesh(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]]), np.array([[0, 1, 2]]), source=source)


def _every_field_scene(tmp_path) -> Scene:
    """A scene that sets every field kind away from its default: ints, floats, vectors, strings, bools,
    a matrix, primitive params, None-able fields, mistakes, maps, all three light types."""
    mesh = tmp_path / "tri.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    tex = tmp_path / "t.png"
    from PIL import Image
    Image.new("RGB", (2, 2), (10, 20, 30)).save(tex)
    return Scene(
        objects=(Object(primitive="torus", params={"major_radius": 0.9, "rings": 12}, translate=(1, 2, 3),
                        rotate=(10, 20, 30), scale=(1, 2, 3), weld=True, crease_angle=30,
                        material=Material(ambient=(0.1, 0.2, 0.3), diffuse=(0.4, 0.5, 0.6), specular=(0.7, 0.8, 0.9),
                                          shininess=12.5, emission=(0.01, 0.02, 0.03), diffuse_map=str(tex),
                                          normal_map=str(tex))),
                 Object(mesh=str(mesh), matrix=((2, 0, 0, 1), (0, 2, 0, 0), (0, 0, 2, 0), (0, 0, 0, 1)))),
        lights=(Light("directional", direction=(0, -1, 0), ambient=(0.1, 0.1, 0.1)),
                Light("point", position=(1, 2, 3), attenuation=(1, 0.5, 0.25), specular=(0.5, 0.5, 0.5)),
                Light("spot", position=(0, 3, 0), direction=(0, -1, 0), spot_cutoff=25, spot_exponent=4)),
        camera=Camera(eye=(1, 2, 5), target=(0, 1, 0), up=(0, 1, 0.1), projection="orthographic", fov_y=30,
                      height=3.5, near=0.5, far=50),
        image=ImageSettings(width=64, height=48, background=(0.1, 0.2, 0.3), samples=3, transfer="srgb"),
        render=RenderSettings(shading="gouraud", lighting="phong", viewer="infinite", space="world",
                              flat_normal="provoking", global_ambient=(0.05, 0.05, 0.05), attenuate_ambient=True,
                              blinn_exponent="matched", two_sided=True, cull="back",
                              mistakes=("no-renormalize", "reflect-sign")),
        base_dir=str(tmp_path))


def test_toml_round_trip_of_every_field_kind(tmp_path):
    s = _every_field_scene(tmp_path)
    text = O.tree_to_toml(O.scene_to_tree(s))
    p = tmp_path / "back.toml"
    p.write_text(text)
    back = Scene.load(str(p))
    assert back == s
    assert O.scene_to_tree(back) == O.scene_to_tree(s)        # the canonical tree is a fixed point


def test_framed_scene_round_trips_without_a_camera_table(tmp_path):
    s = Scene.load(str(_write(tmp_path, SCENE.replace("[camera]\neye = [0, 0, 4]\n", ""))))
    assert s.framed
    tree = O.scene_to_tree(s)
    assert "camera" not in tree
    p = tmp_path / "back.toml"
    p.write_text(O.tree_to_toml(tree))
    back = Scene.load(str(p))
    assert back == s and back.framed and back.camera == s.camera


def _write(tmp_path, text, name="x.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_tree_is_canonical(scene):
    tree = O.scene_to_tree(scene)
    assert list(tree) == ["image", "render", "camera", "lights", "objects"]
    assert tree["image"]["width"] == 40 and isinstance(tree["image"]["width"], int)
    assert tree["camera"]["eye"] == [0.0, 0.0, 4.0] and all(isinstance(x, float) for x in tree["camera"]["eye"])
    assert tree["objects"][0]["radius"] == 0.8 and tree["objects"][1]["translate"] == [1.0, 0.0, 0.0]
    assert tree["lights"][0]["attenuation"] == [1.0, 0.0, 0.0]         # defaults filled in
    assert tree["render"]["mistakes"] == []
    assert "material" not in tree["objects"][1]                         # no material: the mesh's own/default
    # the same scene built another way gives the same tree (what batch sweeps hash)
    again = dataclasses.replace(scene, lights=tuple(Light("point", position=[2, 2, 2.0]) for _ in range(1)))
    assert O.scene_to_tree(again) == tree


def test_mesh_paths_are_absolute(tmp_path, monkeypatch):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    monkeypatch.chdir(tmp_path)
    tree = O.scene_to_tree(Scene(objects=(Object(mesh="tri.obj"),)))
    assert tree["objects"][0]["mesh"] == str(tmp_path / "tri.obj")


@pytest.mark.parametrize("path, value, check", [
    ("objects.0.material.shininess", 64, lambda s: s.objects[0].material.shininess == 64.0),
    ("lights.0.position", [2, 3, 1], lambda s: s.lights[0].position == (2.0, 3.0, 1.0)),
    ("camera.fov_y", 30, lambda s: s.camera.fov_y == 30.0),
    ("render.shading", "flat", lambda s: s.render.shading == "flat"),
    ("image.width", 20, lambda s: s.image.width == 20),
    ("image.transfer", "srgb", lambda s: s.image.transfer == "srgb"),
    ("render.two_sided", True, lambda s: s.render.two_sided is True),
    ("render.mistakes", ["no-renormalize"], lambda s: s.render.mistakes == ("no-renormalize",)),
    ("render.mistakes+", "reflect-sign", lambda s: s.render.mistakes == ("reflect-sign",)),
    ("objects.1.weld", True, lambda s: s.objects[1].weld),
    ("objects.1.crease_angle", 30, lambda s: s.objects[1].crease_angle == 30.0),
    ("objects.0.radius", 0.5, lambda s: dict(s.objects[0].params)["radius"] == 0.5),
    ("objects.1.matrix", [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
     lambda s: s.objects[1].matrix[0] == (1.0, 0.0, 0.0, 0.0)),
    ("objects.*.material.specular", [0.5, 0.5, 0.5],
     lambda s: all(o.material.specular == (0.5, 0.5, 0.5) for o in s.objects)),
    ("lights+", {"type": "point", "position": [0, 3, 0]},
     lambda s: len(s.lights) == 2 and s.lights[1].position == (0.0, 3.0, 0.0)),
    ("lights.0", {"type": "directional", "direction": [0, 0, -1]}, lambda s: s.lights[0].type == "directional"),
    ("objects.0.material", {"diffuse": [1, 0, 0]},       # a table value replaces the table (defaults for the rest)
     lambda s: s.objects[0].material == Material(diffuse=(1, 0, 0))),
    ("lights", [], lambda s: s.lights == ()),
])
def test_apply_sets_one_field(scene, path, value, check):
    out = O.apply(scene, path, value)
    assert check(out)
    assert out.source == scene.source and out.base_dir == scene.base_dir
    assert scene == Scene.load(scene.source)                     # the original is untouched


def test_material_override_starts_from_defaults_and_keeps_the_rest(scene):
    out = O.apply(scene, "objects.1.material.shininess", 8)
    assert out.objects[1].material == Material(shininess=8)
    out = O.apply(scene, "objects.0.material.shininess", 8)
    assert out.objects[0].material.diffuse == (0.9, 0.4, 0.1)


def test_material_override_starts_from_the_mesh_own_material(tmp_path):
    (tmp_path / "m.mtl").write_text("newmtl red\nKd 0.9 0.1 0.1\nKs 0.3 0.3 0.3\nNs 10\n")
    (tmp_path / "m.obj").write_text("mtllib m.mtl\nusemtl red\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    s = Scene.load(str(tmp_path / "m.obj"))
    assert s.objects[0].material is None
    out = O.apply(s, "objects.0.material.shininess", 64)
    m = out.objects[0].material
    assert m.diffuse == (0.9, 0.1, 0.1) and m.specular == (0.3, 0.3, 0.3) and m.shininess == 64


def test_framed_camera_is_the_start_of_a_camera_override(tmp_path):
    s = Scene.load(str(_write(tmp_path, SCENE.replace("[camera]\neye = [0, 0, 4]\n", ""))))
    out = O.apply(s, "camera.fov_y", 30)
    assert not out.framed and out.camera == dataclasses.replace(s.camera, fov_y=30.0)


def test_in_memory_mesh_survives(tmp_path):
    mesh = _tri_mesh()
    s = Scene(objects=(Object(mesh=mesh),), lights=(Light("point", position=(0, 0, 3)),))
    out = O.apply(s, "objects.0.material.specular", [0.5, 0.5, 0.5])
    assert out.objects[0].mesh is mesh and out.objects[0].material.specular == (0.5, 0.5, 0.5)
    with pytest.raises(ShadelabError, match=r"^objects\.0\.mesh: cannot be written.*Mesh held in memory"):
        O.tree_to_toml(O.scene_to_tree(s))
    # a Mesh read from a file is written as that file
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    text = O.tree_to_toml(O.scene_to_tree(Scene(objects=(Object(mesh=_tri_mesh(str(tmp_path / "tri.obj"))),))))
    assert f'mesh = "{tmp_path / "tri.obj"}"' in text


@pytest.mark.parametrize("path, value, message", [
    ("objects.0.material.shininess", "abc", r"^objects\.0\.material\.shininess: expected a number, got 'abc'$"),
    ("render.shadig", "flat", r"^render\.shadig: unknown key; did you mean 'shading'\?$"),
    ("render.shading", "flot", r"^render\.shading: must be one of flat, gouraud, phong; got 'flot' \(did you mean 'flat'\?\)$"),
    ("image.shading", "flat", r"^image\.shading: unknown key; it belongs in \[render\]$"),
    ("objects.0.materal.shininess", 3, r"^objects\.0\.materal\.shininess: objects\.0 has no key 'materal'; "
                                       r"did you mean 'material'\?$"),
    ("lights.3.position", [1, 2, 3], r"^lights\.3\.position: lights has 1 entry: no index 3 \(append with lights\+\)$"),
    ("lights.x", 1, r"^lights\.x: lights is an array: expected an index"),
    ("render.shading.x", 1, r"^render\.shading\.x: render\.shading is a value"),
    ("lights+", 3, r"^lights\+: expected a table"),
    ("lights.0.type", "spot", r"^lights\.0\.type: lights\.0\.direction: required for a spot light$"),
    ("camera.fov_y", 200, r"^camera\.fov_y: must be in \(0, 180\)"),
    ("objects.*.crease_angle", -1, r"^objects\.\*\.crease_angle: must be in \[0, 180\]"),
    ("render..shading", 1, r"^render\.\.shading: empty part"),
    ("render.mistakes+", "no-renormalise", r"did you mean 'no-renormalize'\?"),
])
def test_errors_name_the_path(scene, path, value, message):
    with pytest.raises(ShadelabError, match=message):
        O.apply(scene, path, value)


@pytest.mark.parametrize("text, value", [
    ("64", 64), ("2.5", 2.5), ("true", True), ("[2, 3, 1]", [2, 3, 1]), ('"flat"', "flat"), ("flat", "flat"),
    ("meshes/bunny.obj", "meshes/bunny.obj"), ('{type="point", position=[0,3,0]}', {"type": "point",
                                                                                      "position": [0, 3, 0]}),
    (" 7 ", 7), ("blinn-phong", "blinn-phong"),
])
def test_parse_value(text, value):
    assert O.parse_value(text) == value


def test_parse_value_refuses_broken_toml():
    with pytest.raises(ShadelabError, match="not a TOML value"):
        O.parse_value("[1, 2")


def test_apply_text(scene):
    assert O.apply_text(scene, "render.shading=flat").render.shading == "flat"
    assert O.apply_text(scene, 'render.shading="gouraud"').render.shading == "gouraud"
    assert O.apply_text(scene, "lights+={type='directional', direction=[0,-1,0]}").lights[1].type == "directional"
    with pytest.raises(ShadelabError, match=r"^--set: expected PATH=VALUE"):
        O.apply_text(scene, "render.shading")
    with pytest.raises(ShadelabError, match=r"^lights\.0\.position: not a TOML value"):
        O.apply_text(scene, "lights.0.position=[1, 2")


def test_paths_cover_the_schema():
    ps = O.paths()
    for table, keys in TABLES.items():
        for k in keys:
            if table in ("lights", "objects", "objects.material"):
                name = f"{table}.*.{k}" if table != "objects.material" else f"objects.*.material.{k}"
            else:
                name = f"{table}.{k}" if table else k
            if name not in ("image", "render", "camera", "lights", "objects", "objects.*.material"):
                assert name in ps
