"""shadelab check (../shared/spec/teaching.md, "The checker"), graded on images from an independent
renderer (tests/independent_renderer.py: float64 NumPy ray casting of the contract, mistakes made on
purpose): correct images pass, each classic mistake is ranked first where the scene shows it, two
mistakes are named by the best pair, bad images exit 2 with one line, a folder gets a CSV."""
from __future__ import annotations

import csv
import dataclasses
import json
import struct
import zlib

import numpy as np
import pytest

import independent_renderer as ir
from shadelab import Camera, ImageSettings, Light, Material, Mesh, Object, RenderSettings, Scene
from shadelab.check import MAX_FRAC_OFF, Grader, candidates
from shadelab.cli import main
from shadelab.scene import MISTAKES

SPHERE = ir.uv_sphere(1.0, 24, 48)
PLANE = ir.plane(3.0, 8)
CAM = Camera(eye=(0.3, 0.2, 3.2), target=(0.0, 0.0, 0.0), fov_y=45.0, near=0.5, far=20.0)
SIZE = 128


def make(mesh, material=None, scale=(1, 1, 1), translate=(0, 0, 0), lights=None, transfer="linear",
         background=(0.05, 0.05, 0.1), **render) -> tuple[Scene, list]:
    """A one-object scene (the mesh given to shadelab as arrays, normals as given) and its meshes."""
    rs = dict(lighting="phong", shading="phong", space="eye")
    rs.update(render)
    material = material or Material(ambient=(0.2, 0.2, 0.2), diffuse=(0.7, 0.6, 0.5), specular=(0.8, 0.8, 0.8),
                                    shininess=2.0)
    lights = lights or (Light(type="point", position=(2, 2, 2), attenuation=(1, 0.1, 0.02), ambient=(0.1, 0.1, 0.1)),)
    obj = Object(mesh=Mesh(*mesh), material=material, scale=scale, translate=translate)
    sc = Scene(objects=(obj,), lights=tuple(lights), camera=CAM,
               image=ImageSettings(width=SIZE, height=SIZE, background=background, transfer=transfer),
               render=RenderSettings(**rs))
    return sc, [mesh]


def shiny(shininess):
    return Material(ambient=(0.2, 0.2, 0.2), diffuse=(0.7, 0.6, 0.5), specular=(0.8, 0.8, 0.8), shininess=shininess)


PLANE_LIGHTS = (Light(type="point", position=(0.5, 0.6, 0.8), attenuation=(1, 0.2, 0.4), diffuse=(3, 3, 3)),
                Light(type="directional", direction=(1, 0.05, -0.2)))      # grazing from below: n.l < 0

#: name -> (scene, meshes, the mistakes it shows)
SCENES = {
    # a sphere under a point light with attenuation, Phong lighting and shading, eye space
    "sphere": (*make(SPHERE), ("no-renormalize", "unclamped-diffuse", "reflect-sign", "clamp-after-pow",
                                "light-in-world", "no-attenuation")),
    # a non-uniformly scaled sphere, Gouraud, Blinn-Phong, world space, sRGB output
    "stretched": (*make(SPHERE, shiny(10.0), scale=(1, 1.6, 0.8), translate=(0, 0, -1.5), transfer="srgb",
                        lighting="blinn-phong", space="world", shading="gouraud"),
                  ("normals-by-model-matrix", "unclamped-diffuse", "unnormalized-half", "no-attenuation",
                   "viewer-at-origin", "no-srgb")),
    # a plane under a bright close point light and a directional light grazing it from below
    "plane": (*make(PLANE, translate=(0, -0.6, 0), lights=PLANE_LIGHTS, lighting="blinn-phong"),
              ("no-specular-guard", "unclamped-diffuse", "unnormalized-half", "light-in-world", "no-attenuation")),
    "plane-gouraud": (*make(PLANE, translate=(0, -0.6, 0), lights=PLANE_LIGHTS, lighting="blinn-phong",
                            shading="gouraud"),
                      ("no-specular-guard", "unnormalized-half", "gl-vertex-clamp", "no-attenuation")),
    # a sphere, Gouraud, lit brighter than 1 at its highlight's vertices
    "sphere-gouraud": (*make(SPHERE, shiny(8.0), shading="gouraud",
                             lights=(Light(type="point", position=(2, 2, 2), diffuse=(2.5, 2.5, 2.5),
                                           specular=(2, 2, 2)),)),
                       ("reflect-sign", "clamp-after-pow", "light-in-world", "gl-vertex-clamp")),
}


@pytest.fixture(scope="module")
def graders():
    return {name: Grader(sc) for name, (sc, _, _) in SCENES.items()}


@pytest.mark.parametrize("name", SCENES)
def test_correct_independent_images_pass(graders, name):
    """The independent renderer agrees with shadelab within the tolerance: each checks the other."""
    sc, meshes, _ = SCENES[name]
    r = graders[name].grade(ir.png(sc, meshes))
    assert r.passed, (r.frac_off, r.coverage_mismatch)
    assert r.frac_off <= MAX_FRAC_OFF and r.diagnosis == []


def test_every_mistake_is_shown_by_some_scene():
    assert set(MISTAKES) == {m for _, _, shown in SCENES.values() for m in shown}


@pytest.mark.parametrize("name", SCENES)
def test_each_mistake_is_ranked_first(graders, name):
    sc, meshes, shown = SCENES[name]
    for mistake in shown:
        r = graders[name].grade(ir.png(sc, meshes, (mistake,)))
        assert not r.passed, mistake
        assert r.diagnosis[0].name == f"mistake:{mistake}", (mistake, [(s.name, s.frac_off) for s in r.diagnosis[:3]])
        assert r.explained and r.diagnosis[0].frac_off <= MAX_FRAC_OFF


@pytest.mark.parametrize("name", SCENES)
def test_mistakes_the_scene_cannot_show_pass(graders, name):
    """Where a mistake cannot change the image (it does not apply), the image made with it passes."""
    sc, meshes, shown = SCENES[name]
    for mistake in set(MISTAKES) - set(shown):
        if f"mistake:{mistake}" in {v.name for v in candidates(sc)}:
            continue            # applies by the table, shows too little here to fail
        assert graders[name].grade(ir.png(sc, meshes, (mistake,))).passed, mistake


@pytest.mark.parametrize("change, expected", [
    ({"shading": "gouraud"}, "shading=gouraud"),
    ({"shading": "flat"}, "shading=flat"),
    ({"shading": "flat", "flat_normal": "provoking"}, "shading=flat+flat_normal=provoking"),
    ({"lighting": "blinn-phong"}, "lighting=blinn-phong"),
    ({"viewer": "infinite"}, "viewer=infinite"),
])
def test_setting_variants_are_named(graders, change, expected):
    sc, meshes, _ = SCENES["sphere"]
    other = dataclasses.replace(sc, render=dataclasses.replace(sc.render, **change))
    r = graders["sphere"].grade(ir.png(other, meshes))
    assert not r.passed and r.explained and r.diagnosis[0].name == expected


def test_blinn_exponent_and_srgb_where_linear_are_named(graders):
    sc, meshes, _ = SCENES["plane"]
    other = dataclasses.replace(sc, render=dataclasses.replace(sc.render, blinn_exponent="matched"))
    r = graders["plane"].grade(ir.png(other, meshes))
    assert r.explained and r.diagnosis[0].name == "blinn_exponent=matched"
    # an image written with the sRGB curve where the scene is linear
    srgb = dataclasses.replace(sc, image=dataclasses.replace(sc.image, transfer="srgb"))
    r = graders["plane"].grade(ir.png(srgb, meshes))
    assert r.explained and r.diagnosis[0].name == "transfer=srgb"


def test_no_supersampling_is_named():
    """A renderer without supersampling, graded against a scene with samples = 2: samples=1 (its
    coverage is its own: pixel centres, not any of 2 x 2 samples)."""
    sc, meshes, _ = SCENES["sphere"]
    aa = dataclasses.replace(sc, image=dataclasses.replace(sc.image, samples=2))
    r = Grader(aa).grade(ir.png(sc, meshes))
    assert not r.passed and r.explained and r.diagnosis[0].name == "samples=1"


@pytest.mark.parametrize("name, made", [
    ("sphere", ({}, ("reflect-sign", "no-attenuation"))),
    ("sphere", ({}, ("no-renormalize", "light-in-world"))),
    ("sphere", ({"shading": "gouraud"}, ("reflect-sign",))),
    ("plane", ({}, ("no-specular-guard", "unnormalized-half"))),
])
def test_two_mistakes_are_named_by_the_best_pair(graders, name, made):
    sc, meshes, _ = SCENES[name]
    change, mistakes = made
    other = dataclasses.replace(sc, render=dataclasses.replace(sc.render, **change))
    r = graders[name].grade(ir.png(other, meshes, mistakes))
    expected = {f"mistake:{m}" for m in mistakes} | {f"{k}={v}" for k, v in change.items()}
    assert not r.passed and r.explained
    assert set(r.diagnosis[0].name.split("+")) == expected, [(s.name, s.frac_off) for s in r.diagnosis[:3]]
    # and no single variant came within the tolerance
    assert all(s.frac_off > MAX_FRAC_OFF for s in r.diagnosis if "+" not in s.name)


def test_an_unknown_difference_is_none_of_the_known_mistakes(graders):
    sc, meshes, _ = SCENES["sphere"]
    green = dataclasses.replace(sc, objects=(dataclasses.replace(sc.objects[0], material=Material(
        ambient=(0.2, 0.2, 0.2), diffuse=(0.2, 0.8, 0.2), specular=(0.8, 0.8, 0.8), shininess=2.0)),))
    r = graders["sphere"].grade(ir.png(green, meshes))
    assert not r.passed and not r.explained and r.diagnosis
    from shadelab.check import report
    assert "none of the known mistakes" in report("x.png", r)


@pytest.mark.parametrize("samples", [1, 3])
def test_reference_coverage_is_shadelabs(samples):
    """The checker's coverage (from two renders on different backgrounds) is the coverage AOV's
    "some sample covered"."""
    import shadelab
    sc, _, _ = SCENES["sphere"]
    sc = dataclasses.replace(sc, image=dataclasses.replace(sc.image, samples=samples))
    try:
        cov = shadelab.render(sc, aovs=["coverage"])["coverage"][..., 0]
    except ImportError as e:               # the CPU AOVs (aov.py) are not in this tree
        pytest.skip(f"no CPU coverage AOV: {e}")
    assert np.array_equal(Grader(sc).covered, cov > 0)


def test_coverage_rule(graders):
    """Object pixels that have the background's colour in the reference never count as coverage
    mismatches; pixels the image leaves empty (or draws outside the object) do."""
    sc, meshes = make(SPHERE, Material(ambient=(0, 0, 0), diffuse=(0.8, 0.8, 0.8)), background=(0, 0, 0),
                         lights=(Light(type="directional", direction=(-1, 0, 0)),))
    g = Grader(sc)
    good = ir.png(sc, meshes)
    black = g.covered & np.all(g.reference == 0, axis=2)
    assert black.mean() > 0.05                      # the unlit half: covered, and background-coloured
    r = g.grade(good)
    assert r.passed and r.coverage_mismatch == 0.0
    holes = good.copy()
    lit = np.argwhere(g.covered & ~black)
    drop = lit[:: max(1, len(lit) // 40)][:40]     # 40 lit pixels to background: 0.24 % of 128 x 128
    holes[drop[:, 0], drop[:, 1]] = 0
    r = g.grade(holes)
    assert r.coverage_mismatch == pytest.approx(len(drop) / SIZE ** 2) and not r.passed
    assert not r.explained


# --- command line ------------------------------------------------------------------------------

def write_obj(path, mesh):
    p, f, n = mesh
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in p.tolist()] + [f"vn {x!r} {y!r} {z!r}" for x, y, z in n.tolist()]
    lines += [f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}" for a, b, c in f.tolist()]
    path.write_text("\n".join(lines) + "\n")


SCENE_TOML = """
[image]
width = {size}
height = {size}
background = [0.05, 0.05, 0.1]
[render]
shading = "phong"
lighting = "phong"
[camera]
eye = [0.3, 0.2, 3.2]
target = [0, 0, 0]
fov_y = 45
near = 0.5
far = 20
[[lights]]
type = "point"
position = [2, 2, 2]
attenuation = [1, 0.1, 0.02]
ambient = [0.1, 0.1, 0.1]
[[objects]]
mesh = "sphere.obj"
[objects.material]
ambient = [0.2, 0.2, 0.2]
diffuse = [0.7, 0.6, 0.5]
specular = [0.8, 0.8, 0.8]
shininess = 2
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A scene file (the "sphere" scene, mesh from an OBJ) and PNGs: correct, and with reflect-sign."""
    from PIL import Image
    d = tmp_path_factory.mktemp("check")
    write_obj(d / "sphere.obj", SPHERE)
    (d / "scene.toml").write_text(SCENE_TOML.format(size=SIZE))
    sc, meshes, _ = SCENES["sphere"]
    good, bad = ir.png(sc, meshes), ir.png(sc, meshes, ("reflect-sign",))
    subs = d / "submissions"
    subs.mkdir()
    for folder in (d, subs):
        Image.fromarray(good).save(folder / "good.png")
        Image.fromarray(bad).save(folder / "bad.png")
    (subs / "broken.png").write_text("not a png")
    return d, good, bad


def run(capsys, *argv):
    code = main(["check", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_pass_and_fail(files, capsys):
    d, _, _ = files
    code, out, err = run(capsys, d / "good.png", d / "scene.toml")
    assert code == 0 and ": PASS" in out and not err
    code, out, err = run(capsys, d / "bad.png", d / "scene.toml", "--diff", d / "diff.png")
    assert code == 1 and ": FAIL" in out
    assert "1. mistake:reflect-sign  remaining 0.00 %" in out and "=> mistake:reflect-sign explains the image." in out
    from PIL import Image
    diff = Image.open(d / "diff.png")
    assert diff.mode == "RGB" and diff.width >= 3 * SIZE and diff.height > SIZE


def test_cli_json(files, capsys):
    d, _, _ = files
    code, out, _ = run(capsys, d / "bad.png", d / "scene.toml", "--json")
    obj = json.loads(out)
    assert code == 1 and list(obj) == ["pass", "frac_off", "coverage_mismatch", "diagnosis"]
    assert obj["pass"] is False and obj["frac_off"] > MAX_FRAC_OFF and obj["coverage_mismatch"] == 0.0
    assert obj["diagnosis"][0] == {"name": "mistake:reflect-sign", "frac_off": 0.0}
    assert all(list(e) == ["name", "frac_off"] for e in obj["diagnosis"])
    assert [e["frac_off"] for e in obj["diagnosis"]] == sorted(e["frac_off"] for e in obj["diagnosis"])
    code, out, _ = run(capsys, d / "good.png", d / "scene.toml", "--json")
    assert code == 0 and json.loads(out) == {"pass": True, "frac_off": 0.0, "coverage_mismatch": 0.0, "diagnosis": []}


def png16(path, a):
    """A 16-bit PNG of a (H, W, C) uint16 array (C = 1, 3 or 4), written by hand."""
    h, w, c = a.shape
    raw = b"".join(b"\x00" + a[y].astype(">u2").tobytes() for y in range(h))

    def chunk(t, data):
        return struct.pack(">I", len(data)) + t + data + struct.pack(">I", zlib.crc32(t + data) & 0xFFFFFFFF)
    ihdr = struct.pack(">IIBBBBB", w, h, 16, {1: 0, 3: 2, 4: 6}[c], 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw))
                     + chunk(b"IEND", b""))


def test_cli_images_handled(files, capsys, tmp_path):
    """Alpha (composited over the background), 16-bit RGB, grey and palette images are read."""
    from PIL import Image
    d, good, _ = files
    covered = Grader(SCENES["sphere"][0]).covered
    rgba = np.dstack([good, np.where(covered, 255, 0).astype(np.uint8)])
    rgba[~covered, :3] = 255                      # transparent: its colour does not matter
    Image.fromarray(rgba, "RGBA").save(tmp_path / "alpha.png")
    png16(tmp_path / "deep.png", good.astype(np.uint16) * 257)
    Image.fromarray(good).convert("L").save(tmp_path / "grey.png")
    Image.fromarray(good).convert("P").save(tmp_path / "palette.png")
    png16(tmp_path / "grey16.png", (good[..., :1].astype(np.uint16) * 257))
    for name, expected in (("alpha", 0), ("deep", 0), ("grey", 1), ("palette", 1), ("grey16", 1)):
        code, out, err = run(capsys, tmp_path / f"{name}.png", d / "scene.toml")
        assert code == expected and not err, (name, out, err)


def test_cli_bad_images_exit_2_with_one_line(files, capsys, tmp_path):
    from PIL import Image
    d, good, _ = files
    Image.fromarray(good[:64]).save(tmp_path / "small.png")
    Image.fromarray(good).convert("CMYK").save(tmp_path / "cmyk.jpg")
    (tmp_path / "text.png").write_text("hello")
    cases = {"small.png": "is 128x64 but the scene renders 128x128", "cmyk.jpg": "mode CMYK",
             "text.png": "cannot read the image", "missing.png": "no such file"}
    for name, says in cases.items():
        code, out, err = run(capsys, tmp_path / name, d / "scene.toml")
        assert code == 2 and not out and err.count("\n") == 1, (name, err)
        assert err.startswith("shadelab: error: ") and says in err and "Traceback" not in err, err


def test_cli_folder_writes_csv(files, capsys, tmp_path):
    d, _, _ = files
    out_csv = tmp_path / "summary.csv"
    code, out, err = run(capsys, d / "submissions", d / "scene.toml", "--csv", out_csv, "--diff", tmp_path / "diffs")
    assert code == 2                               # one unreadable file
    lines = out.strip().splitlines()
    assert len(lines) == 4 and lines[3] == f"1 passed, 1 failed, 1 unreadable; summary: {out_csv}"
    assert lines[0].startswith("bad.png") and "FAIL" in lines[0] and "mistake:reflect-sign" in lines[0]
    assert lines[1].startswith("broken.png") and "ERROR" in lines[1]
    assert lines[2].startswith("good.png") and "PASS" in lines[2]
    rows = list(csv.DictReader(out_csv.open()))
    assert [(r["file"], r["status"]) for r in rows] == [("bad.png", "fail"), ("broken.png", "error"),
                                                       ("good.png", "pass")]
    assert rows[0]["best"] == "mistake:reflect-sign" and rows[0]["explained"] == "yes"
    assert float(rows[2]["frac_off"]) == 0.0
    assert sorted(p.name for p in (tmp_path / "diffs").iterdir()) == ["bad.diff.png", "good.diff.png"]


def test_cli_takes_the_scene_options_of_render(files, capsys, tmp_path):
    """The scene as the image was made, with render's options: an image made at another size or with
    another setting is graded against the scene with those options (cli.add_scene_args)."""
    d, good, _ = files
    from PIL import Image
    small = tmp_path / "small.png"
    main(["render", str(d / "scene.toml"), "-o", str(small), "--size", "24x20", "--shading", "gouraud", "-q"])
    capsys.readouterr()
    code, out, err = run(capsys, small, d / "scene.toml")
    assert code == 2 and "size" in err                    # the scene's own size: refused, one line
    code, out, err = run(capsys, small, d / "scene.toml", "--size", "24x20", "--shading", "gouraud")
    assert code == 0 and ": PASS" in out, out + err
    assert Image.open(small).size == (24, 20)
