"""The command line through main([...]): renders, overrides, and one test per kind of bad input."""
import json
import os

import numpy as np
import pytest
from PIL import Image

import shadelab
from shadelab.cli import main

SCENE = """
[image]
width = 40
height = 30
background = [0.1, 0.2, 0.3]
[render]
shading = "gouraud"
[camera]
eye = [0, 0, 3]
[[lights]]
type = "point"
position = [2, 2, 2]
[[objects]]
primitive = "sphere"
radius = 0.8
[objects.material]
diffuse = [0.9, 0.4, 0.1]
"""


def _write(tmp_path, text=SCENE, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_render_writes_png_with_default_name(tmp_path, monkeypatch):
    p = _write(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["render", str(p)]) == 0
    img = np.asarray(Image.open(tmp_path / "s.png"))
    assert img.shape == (30, 40, 3)
    assert tuple(img[0, 0]) == (26, 51, 77)          # background, round half up: 0.1*255 = 25.5 -> 26


def test_png_matches_python_api(tmp_path):
    p = _write(tmp_path)
    out = tmp_path / "o.png"
    assert main(["render", str(p), "-o", str(out), "--shading", "phong", "--samples", "2"]) == 0
    img = shadelab.render(str(p), shading="phong", samples=2)
    expect = np.floor(np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
    assert np.array_equal(np.asarray(Image.open(out)), expect)


def test_every_override(tmp_path):
    p = _write(tmp_path)
    out = tmp_path / "o.png"
    args = ["render", str(p), "-o", str(out), "--shading", "flat", "--lighting", "phong", "--viewer", "infinite",
            "--space", "world", "--flat-normal", "provoking", "--size", "20x10", "--samples", "3"]
    assert main(args) == 0
    assert Image.open(out).size == (20, 10)
    s = shadelab.Scene.load(str(p)).with_overrides(shading="flat", lighting="phong", viewer="infinite",
                                                    space="world", flat_normal="provoking", size=(20, 10), samples=3)
    assert (s.render.shading, s.render.lighting, s.render.viewer, s.render.space, s.render.flat_normal) == \
        ("flat", "phong", "infinite", "world", "provoking")


def test_json_scene_is_the_same_schema(tmp_path):
    try:
        import tomllib
    except ImportError:
        import tomli as tomllib
    tree = tomllib.loads(SCENE)
    j = tmp_path / "s.json"
    j.write_text(json.dumps(tree))
    t = _write(tmp_path)
    np.testing.assert_array_equal(shadelab.render(str(j)), shadelab.render(str(t)))


def test_mesh_file_alone_gets_camera_material_and_light(tmp_path, monkeypatch):
    import trimesh
    m = trimesh.creation.icosphere(2)
    m.apply_translation([10, 20, -5])
    m.apply_scale(0.01)
    m.export(tmp_path / "ball.ply")
    monkeypatch.chdir(tmp_path)
    assert main(["render", "ball.ply", "--size", "48x48"]) == 0
    img = np.asarray(Image.open(tmp_path / "ball.png"))
    assert (img.sum(axis=2) > 0).mean() > 0.2


def test_demo(tmp_path):
    out = tmp_path / "demo.png"
    assert main(["demo", "-o", str(out)]) == 0
    assert Image.open(out).size[0] == 3 * Image.open(out).size[1] - 3 * 28 or Image.open(out).size[0] > 600


def test_version_and_help(capsys):
    assert main(["--version"]) == 0
    assert shadelab.__version__ in capsys.readouterr().out
    assert main(["render", "--help"]) == 0
    assert "--flat-normal" in capsys.readouterr().out


BAD = {
    "missing_mesh": (SCENE.replace('primitive = "sphere"\nradius = 0.8', 'mesh = "nope.obj"'), "nope.obj"),
    "wrong_type": (SCENE.replace("width = 40", 'width = "wide"'), "image.width"),
    "unknown_value": (SCENE.replace('shading = "gouraud"', 'shading = "toon"'), "render.shading"),
    "unknown_key": (SCENE.replace("[camera]", "[camera]\nfovy = 30"), "fov_y"),
    "nan": (SCENE.replace("eye = [0, 0, 3]", "eye = [0, nan, 3]"), "camera.eye"),
    "infinity": (SCENE.replace("radius = 0.8", "radius = inf"), "radius"),
    "degenerate_camera": (SCENE.replace("eye = [0, 0, 3]", "eye = [0, 0, 0]"), "camera"),
    "up_parallel": (SCENE.replace("eye = [0, 0, 3]", "eye = [0, 3, 0]"), "camera.up"),
    "impossible_size": (SCENE.replace("width = 40", "width = 0"), "image.width"),
    "missing_light_field": (SCENE.replace('type = "point"\nposition = [2, 2, 2]', 'type = "spot"\nposition = [2, 2, 2]'),
                            "lights[0].direction"),
    "bad_syntax": ("[image\nwidth = 3", "invalid TOML"),
    "broken_mesh": (SCENE.replace('primitive = "sphere"\nradius = 0.8', 'mesh = "broken.obj"'), "broken.obj"),
    "missing_texture": (SCENE.replace("[objects.material]", '[objects.material]\ndiffuse_map = "none.png"'),
                        "diffuse_map"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_exit_2_no_output(tmp_path, capsys, case):
    text, must_name = BAD[case]
    (tmp_path / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    p = _write(tmp_path, text)
    out = tmp_path / "out.png"
    assert main(["render", str(p), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("shadelab: error:") and must_name in err, err
    assert "Traceback" not in err
    assert not out.exists()


def test_bad_command_line_values_exit_2(tmp_path, capsys):
    p = _write(tmp_path)
    assert main(["render", str(p), "--size", "big"]) == 2
    assert main(["render", str(p), "--samples", "0"]) == 2
    assert main(["render", str(p), "--shading", "toon"]) == 2
    assert main(["render", str(tmp_path / "missing.toml")]) == 2
    assert main(["render", str(tmp_path / "scene.txt")]) == 2


def test_the_console_script_in_a_fresh_process_writes_the_python_apis_pixels(tmp_path):
    # the real entry point (cli.entry, which ends in os._exit) in a new interpreter: exit status 0 and
    # the very bytes of shadelab.render, its kernels loaded from the cache this process filled
    import subprocess
    import sys
    p = _write(tmp_path)
    want = shadelab.render(str(p))
    src = os.path.dirname(os.path.dirname(os.path.abspath(shadelab.__file__)))
    env = dict(os.environ, PYTHONPATH=src + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-c", "import sys; sys.argv[0] = 'shadelab'; from shadelab.cli import entry; "
                        "entry()", "render", str(p), "-o", str(tmp_path / "out.png")],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    expect = np.floor(np.clip(want, 0, 1) * 255 + 0.5).astype(np.uint8)
    assert np.array_equal(np.asarray(Image.open(tmp_path / "out.png")), expect)
