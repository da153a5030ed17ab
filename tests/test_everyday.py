"""Everyday use (issue 25) through main([...]): a mesh alone, framing, --set and the short options,
warnings, output files, messages."""
import argparse
import os

import numpy as np
import pytest
from PIL import Image

import shadelab
from helpers import SHARED
from shadelab import Material, Mesh, Object, Scene, ShadelabError
from shadelab.cli import build_parser, main
from shadelab.mesh import uv_sphere

TEAPOT = SHARED / "assets" / "teapot" / "teapot.obj"


def _obj(path, positions, faces):
    """An OBJ file without normals (so shadelab generates them), faces 0-based in, 1-based out."""
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in np.asarray(positions, float)]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in np.asarray(faces)]
    path.write_text("\n".join(lines) + "\n")
    return str(path)


@pytest.fixture
def ball(tmp_path):
    m = uv_sphere(1.0, 12, 24)
    return _obj(tmp_path / "ball.obj", m.positions, m.faces)


def _png(path):
    return np.asarray(Image.open(path).convert("RGB"))


def _run(argv, capsys):
    status = main(argv)
    out, err = capsys.readouterr()
    return status, out, err


# --- a mesh alone ------------------------------------------------------------------------------------

def test_mesh_alone_gets_a_highlight_material_and_a_little_ambient(ball):
    s = Scene.load(ball)
    assert s.framed and len(s.lights) == 1
    assert s.objects[0].material == Material(specular=(0.5,) * 3, shininess=32.0)
    assert s.render.global_ambient == (0.2, 0.2, 0.2)


def test_lighting_models_and_viewers_change_a_mesh_alone(tmp_path, ball, capsys):
    imgs = {}
    for flags in ([], ["--lighting", "phong"], ["--viewer", "infinite"]):
        out = tmp_path / f"{len(imgs)}.png"
        assert _run(["render", ball, "-o", str(out), "--size", "48x48", "-q"] + flags, capsys)[0] == 0
        imgs[" ".join(flags)] = _png(out).astype(int)
    base = imgs[""]
    assert np.abs(base - imgs["--lighting phong"]).max() > 10
    assert np.abs(base - imgs["--viewer infinite"]).max() > 10
    lit = base.sum(axis=2) > 0
    # no part pitch black: the global ambient lights the side away from the light (k_a 0.2 x 0.2 = 0.04)
    assert lit.mean() > 0.2 and base[lit].sum(axis=1).min() >= 3 * 10 - 3


def _object_pixels(img, background=0):
    return np.any(img != background, axis=2)


@pytest.mark.parametrize("size", ["30x90", "90x30", "40x40"])
def test_framing_fits_the_whole_box_for_the_aspect(tmp_path, size, capsys):
    # a long bar along X: a tall image must show both of its ends
    box = Mesh(np.array([[x, y, z] for x in (-3, 3) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], float),
               np.array([[0, 2, 3], [0, 3, 1], [4, 5, 7], [4, 7, 6], [0, 1, 5], [0, 5, 4], [2, 6, 7], [2, 7, 3],
                         [0, 4, 6], [0, 6, 2], [1, 3, 7], [1, 7, 5]]))
    path = _obj(tmp_path / "bar.obj", box.positions, box.faces)
    out = tmp_path / "bar.png"
    assert _run(["render", path, "-o", str(out), "--size", size, "-q"], capsys)[0] == 0
    covered = _object_pixels(_png(out))
    h, w = covered.shape
    assert not covered[0].any() and not covered[-1].any() and not covered[:, 0].any() and not covered[:, -1].any()
    cols = np.flatnonzero(covered.any(axis=0))
    rows = np.flatnonzero(covered.any(axis=1))
    # it fills the image along its long side (most of the width, or the height's share for a wide box)
    assert (cols[-1] - cols[0] + 1) / w > 0.5 or (rows[-1] - rows[0] + 1) / h > 0.5


@pytest.mark.skipif(not TEAPOT.exists(), reason=f"needs the shared teapot ({TEAPOT})")
def test_a_tall_image_frames_the_whole_teapot(tmp_path, capsys):
    out = tmp_path / "t.png"
    assert _run(["render", str(TEAPOT), "-o", str(out), "--size", "40x100", "-q"], capsys)[0] == 0
    covered = _object_pixels(_png(out))
    assert not covered[:, 0].any() and not covered[:, -1].any()       # spout and handle inside
    assert covered.any(axis=0).mean() > 0.6                            # and it spans most of the width


def test_a_scene_without_camera_is_framed(tmp_path, ball, capsys):
    scene = tmp_path / "s.toml"
    scene.write_text(f'[image]\nwidth = 40\nheight = 30\n[[lights]]\ntype = "directional"\ndirection = [0, 0, -1]\n'
                     f'[[objects]]\nmesh = "{ball}"\nscale = [0.01, 0.01, 0.01]\ntranslate = [5, 5, -20]\n')
    out = tmp_path / "s.png"
    assert _run(["render", str(scene), "-o", str(out)], capsys)[0] == 0
    covered = _object_pixels(_png(out))
    assert covered.mean() > 0.1                     # not a speck (a sphere in its fitted box)
    assert not covered[0].any() and not covered[-1].any()
    s = Scene.load(str(scene))
    assert np.allclose(s.camera.target, (5, 5, -20))
    # a [camera] table, even a short one, is used as written
    scene.write_text(scene.read_text().replace("[[lights]]", "[camera]\neye = [0, 0, 3]\n[[lights]]"))
    assert Scene.load(str(scene)).camera.eye == (0, 0, 3) and not Scene.load(str(scene)).framed


def test_view_names_the_direction(ball):
    parser = build_parser()
    from shadelab.cli import cli_scene
    for view, direction in (("front", (0, 0, 1)), ("left", (-1, 0, 0)), ("top", (0, 1, 0)), ("iso", (1, 1, 1))):
        a = parser.parse_args(["render", ball, "--view", view])
        cam = cli_scene(ball, a).camera
        d = np.subtract(cam.eye, cam.target)
        assert np.allclose(d / np.linalg.norm(d), np.array(direction) / np.linalg.norm(direction))
        assert np.allclose(cam.target, 0, atol=1e-9)


# --- --set and the short options -------------------------------------------------------------------

SCENE = """
[image]
width = 32
height = 24
[camera]
eye = [0, 0, 3]
[[lights]]
type = "point"
position = [2, 2, 2]
[[objects]]
primitive = "sphere"
radius = 0.8
"""


@pytest.fixture
def scene_file(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SCENE)
    return str(p)


def _cli(argv, scene_file):
    from shadelab.cli import cli_scene
    return cli_scene(scene_file, build_parser().parse_args(["render", scene_file] + argv))


@pytest.mark.parametrize("argv, check", [
    (["--set", "objects.0.material.shininess=64"], lambda s: s.objects[0].material.shininess == 64),
    (["--set", "lights.0.position=[2, 3, 1]"], lambda s: s.lights[0].position == (2, 3, 1)),
    (["--set", "camera.fov_y=30"], lambda s: s.camera.fov_y == 30),
    (["--set", "render.shading=flat"], lambda s: s.render.shading == "flat"),
    (["--set", 'render.shading="gouraud"'], lambda s: s.render.shading == "gouraud"),
    (["--set", "render.two_sided=true"], lambda s: s.render.two_sided),
    (["--set", "image.background=[0.1, 0.2, 0.3]"], lambda s: s.image.background == (0.1, 0.2, 0.3)),
    (["--set", 'lights+={type="point", position=[0,3,0]}'], lambda s: len(s.lights) == 2),
    (["--set", "objects.*.material.specular=[0.5, 0.5, 0.5]"], lambda s: s.objects[0].material.specular == (.5,) * 3),
    (["--set", "objects.0.radius=0.5", "--set", "objects.0.rotate=[0, 90, 0]"],
     lambda s: dict(s.objects[0].params)["radius"] == 0.5 and s.objects[0].rotate == (0, 90, 0)),
    (["--specular", "0.5", "--shininess", "20", "--diffuse", "0.9,0.4,0.1"],
     lambda s: s.objects[0].material == Material(specular=(.5,) * 3, shininess=20, diffuse=(.9, .4, .1))),
    (["--light", "1,2,3", "--light", "dir:0,-1,0"],
     lambda s: [lt.type for lt in s.lights] == ["point", "directional"] and s.lights[0].position == (1, 2, 3)),
    (["--light", '{type="spot", position=[0,3,0], direction=[0,-1,0], spot_cutoff=20}'],
     lambda s: s.lights[0].spot_cutoff == 20),
    (["--eye", "1,1,4", "--target", "0,0.5,0"], lambda s: s.camera.eye == (1, 1, 4) and s.camera.target == (0, .5, 0)),
    (["--weld", "--crease-angle", "40"], lambda s: s.objects[0].weld and s.objects[0].crease_angle == 40),
    (["--mistake", "no-renormalize", "--mistake", "reflect-sign"],
     lambda s: s.render.mistakes == ("no-renormalize", "reflect-sign")),
    (["--shininess", "8", "--set", "objects.0.material.shininess=9"], lambda s: s.objects[0].material.shininess == 9),
])
def test_options_set_fields(scene_file, argv, check):
    assert check(_cli(argv, scene_file))


def test_set_renders_what_the_python_api_renders(tmp_path, scene_file, capsys):
    out = tmp_path / "o.png"
    argv = ["--set", "objects.0.material.specular=[0.6, 0.6, 0.6]", "--set", "objects.0.material.shininess=16",
            "--set", "lights.0.position=[-2, 1, 2]"]
    assert _run(["render", scene_file, "-o", str(out), "-q"] + argv, capsys)[0] == 0
    from shadelab import overrides
    s = Scene.load(scene_file)
    for text in argv[1::2]:
        s = overrides.apply_text(s, text)
    expect = np.floor(np.clip(shadelab.render(s), 0, 1) * 255 + 0.5).astype(np.uint8)
    assert np.array_equal(_png(out), expect)


@pytest.mark.parametrize("argv, message", [
    (["--set", "objects.0.material.shininess=abc"],
     r"s\.toml: --set objects\.0\.material\.shininess: expected a number, got 'abc'$"),
    (["--set", "render.shadig=flat"], r"--set render\.shadig: unknown key; did you mean 'shading'\?$"),
    (["--set", "render.shading"], r"--set: expected PATH=VALUE"),
    (["--samples", "32"], r"s\.toml: --samples: at most 16 samples per axis, got 32$"),
    (["--light", '{type="spot", position=[0,3,0]}'], r"s\.toml: --light: lights\.0\.direction: required"),
    (["--eye", "0,0,0"], r"--eye: camera\.target: eye and target are the same point$"),
])
def test_option_errors_name_the_file_and_the_option(tmp_path, scene_file, capsys, argv, message):
    import re
    out = tmp_path / "o.png"
    status, _, err = _run(["render", scene_file, "-o", str(out)] + argv, capsys)
    assert status == 2 and not out.exists() and len(err.strip().splitlines()) == 1
    assert re.search(message, err.strip()), err


@pytest.mark.parametrize("argv, hint", [
    (["--shadig", "flat"], "did you mean --shading?"),
    (["--shading", "flot"], "did you mean 'flat'?"),
    (["--mistake", "no-renormalise"], "did you mean 'no-renormalize'?"),
    (["--specular", "a,b"], "argument --specular: expected one number or three"),
])
def test_misspelt_options_get_did_you_mean(scene_file, capsys, argv, hint):
    status, _, err = _run(["render", scene_file] + argv, capsys)
    assert status == 2 and hint in err


def test_every_render_option_has_help_with_its_default():
    import re
    render = build_parser().subcommands["render"]
    text = render.format_help()
    options = sorted(set(re.findall(r"\[(--[a-z][\w-]*|-[a-z])", render.format_usage())) - {"-h"})
    assert len(options) > 20
    # each option's entry: from its line to the next option's line
    entries = re.split(r"\n  (?=-)", text.split("options:", 1)[1])
    for option in options:
        entry = next(e for e in entries if re.match(rf"(-\w, )?{re.escape(option)}\b", e))
        assert "default" in " ".join(entry.split()), option


# --- warnings ------------------------------------------------------------------------------------

def _warnings(err):
    return [line for line in err.splitlines() if line.startswith("shadelab: warning: ")]


@pytest.mark.parametrize("change, expect", [
    (("[[lights]]\ntype = \"point\"\nposition = [2, 2, 2]\n", ""), "no lights, no emission and no global ambient"),
    (("eye = [0, 0, 3]", "eye = [0, 0, 3]\ntarget = [0, 0, 6]"), "no object is inside the camera's view"),
    (("radius = 0.8", "radius = 0.8\n[objects.material]\ndiffuse = [0, 100, 200]"),
     "objects[0].material.diffuse = [0, 100, 200] looks like 0-255 values"),
    (("position = [2, 2, 2]", "position = [2, 2, 2]\ndiffuse = [255, 255, 255]"), "lights[0].diffuse"),
])
def test_each_warning_fires_and_q_silences_it(tmp_path, capsys, change, expect):
    p = tmp_path / "w.toml"
    p.write_text(SCENE.replace(*change))
    status, out, err = _run(["render", str(p), "-o", str(tmp_path / "w.png")], capsys)
    assert status == 0 and (tmp_path / "w.png").exists()
    warnings = _warnings(err)
    assert len(warnings) == 1 and expect in warnings[0], err
    assert out.startswith("wrote ")
    status, out, err = _run(["render", str(p), "-o", str(tmp_path / "w.png"), "-q"], capsys)
    assert status == 0 and out == "" and err == ""


def test_a_normal_map_under_gouraud_warns(tmp_path, capsys):
    Image.new("RGB", (2, 2), (128, 128, 255)).save(tmp_path / "n.png")
    p = tmp_path / "w.toml"
    p.write_text(SCENE.replace("radius = 0.8", 'radius = 0.8\n[objects.material]\nnormal_map = "n.png"'))
    _, _, err = _run(["render", str(p), "-o", str(tmp_path / "w.png"), "--shading", "gouraud"], capsys)
    assert len(_warnings(err)) == 1 and "normal map" in err and "--shading phong" in err
    _, _, err = _run(["render", str(p), "-o", str(tmp_path / "w.png")], capsys)
    assert _warnings(err) == []


def test_unwelded_seams_suggest_weld(tmp_path, capsys):
    # a gently curved strip made of two patches with their own copies of the middle column of vertices
    xs = np.linspace(-1, 1, 5)
    pos, faces = [], []
    for patch in ((0, 1, 2), (2, 3, 4)):
        base = len(pos)
        for i in patch:
            for y in (-0.5, 0.5):
                pos.append((xs[i], y, -0.3 * xs[i] ** 2))
        for k in range(2):
            a = base + 2 * k
            faces += [(a, a + 2, a + 3), (a, a + 3, a + 1)]
    path = _obj(tmp_path / "seam.obj", pos, faces)
    _, _, err = _run(["render", path, "-o", str(tmp_path / "seam.png"), "--size", "16x16"], capsys)
    assert len(_warnings(err)) == 1 and "--weld" in err and "4 vertices" in err
    _, _, err = _run(["render", path, "-o", str(tmp_path / "seam.png"), "--size", "16x16", "--weld"], capsys)
    assert _warnings(err) == []


# --- crease_angle --------------------------------------------------------------------------------

def _fold():
    """Two triangles sharing the edge (0,0,0)-(0,1,0): one in the z = 0 plane, one folded by 90 degrees."""
    p = np.array([[0, 0, 0], [0, 1, 0], [-1, 0, 0], [0, 0, 1.0]])
    return Mesh(p, np.array([[0, 1, 2], [1, 0, 3]]))


def test_crease_angle_keeps_sharp_edges_apart():
    m = _fold()
    n0, n1 = np.array([0, 0, 1.0]), np.array([-1.0, 0, 0])      # the two faces' normals (equal areas)
    smooth = m.shaded(crease_angle=180)
    assert np.allclose(smooth.normals[0], (n0 + n1) / np.linalg.norm(n0 + n1))
    sharp = m.shaded(crease_angle=30)
    assert len(sharp.positions) == 6                               # the shared edge's two vertices split
    for f, n in zip(sharp.faces, (n0, n1)):
        assert np.allclose(sharp.normals[f], n)
    assert np.allclose(m.shaded(crease_angle=91).normals, smooth.normals)     # 90 < 91: still averaged
    given = Mesh(m.positions, m.faces, normals=np.tile([0, 1.0, 0], (4, 1)))
    assert given.shaded(crease_angle=10) is given                 # a file's own normals, as given


def test_crease_angle_in_a_scene_and_on_the_command_line(tmp_path, capsys):
    m = _fold()
    path = _obj(tmp_path / "fold.obj", m.positions, m.faces)
    scene = tmp_path / "f.toml"
    scene.write_text(f'[image]\nwidth = 24\nheight = 24\n[[lights]]\ntype = "directional"\ndirection = [-1, -1, -1]\n'
                     f'[[objects]]\nmesh = "{path}"\ncrease_angle = 30\n')
    assert Scene.load(str(scene)).objects[0].crease_angle == 30
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    assert _run(["render", str(scene), "-o", str(a), "-q"], capsys)[0] == 0
    assert _run(["render", str(scene), "-o", str(b), "-q", "--crease-angle", "180"], capsys)[0] == 0
    assert not np.array_equal(_png(a), _png(b))
    assert _run(["render", str(scene), "-o", str(b), "-q", "--crease-angle", "200"], capsys)[0] == 2


# --- output ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_permissions_follow_the_umask(tmp_path, scene_file, capsys, umask):
    old = os.umask(umask)
    try:
        out = tmp_path / f"u{umask:o}.png"
        assert _run(["render", scene_file, "-o", str(out), "-q"], capsys)[0] == 0
    finally:
        os.umask(old)
    assert os.stat(out).st_mode & 0o777 == 0o666 & ~umask


@pytest.mark.parametrize("ext, fmt", [(".png", "PNG"), (".jpg", "JPEG"), (".jpeg", "JPEG"), (".webp", "WEBP"),
                                      (".tif", "TIFF"), (".tiff", "TIFF")])
def test_format_follows_the_extension(tmp_path, scene_file, capsys, ext, fmt):
    out = tmp_path / f"o{ext}"
    assert _run(["render", scene_file, "-o", str(out), "-q"], capsys)[0] == 0
    with Image.open(out) as im:
        assert im.format == fmt and im.size == (32, 24)
    if fmt != "JPEG":                     # the lossless ones hold the PNG's pixels
        png = tmp_path / "ref.png"
        main(["render", scene_file, "-o", str(png), "-q"])
        assert np.array_equal(_png(out), _png(png))


def test_unknown_format_is_a_clear_error(tmp_path, scene_file, capsys):
    status, _, err = _run(["render", scene_file, "-o", str(tmp_path / "o.bmp")], capsys)
    assert status == 2 and "'.bmp'" in err and ".png" in err and os.listdir(tmp_path) == ["s.toml"]


def test_output_may_be_a_folder_and_the_command_says_what_it_wrote(tmp_path, scene_file, capsys):
    (tmp_path / "out").mkdir()
    for target in (str(tmp_path / "out"), str(tmp_path / "out") + "/"):
        status, out, _ = _run(["render", scene_file, "-o", target], capsys)
        assert status == 0 and (tmp_path / "out" / "s.png").exists()
        assert out.strip().startswith(f"wrote {tmp_path / 'out' / 's.png'} (32x24")


def test_save_png_applies_the_scene_transfer(tmp_path):
    img = np.full((2, 2, 3), 0.5, np.float32)
    s = Scene(image=shadelab.ImageSettings(transfer="srgb"))
    shadelab.save_png(img, str(tmp_path / "a.png"), scene=s)
    assert _png(tmp_path / "a.png")[0, 0, 0] == 188                   # sRGB(0.5) = 0.7354 -> 188
    shadelab.save_png(img, str(tmp_path / "b.png"))
    assert _png(tmp_path / "b.png")[0, 0, 0] == 128
    for bad in ("sRGB", "gamma"):
        with pytest.raises(ShadelabError, match="unknown transfer"):
            shadelab.save_png(img, str(tmp_path / "c.png"), transfer=bad)
    assert not (tmp_path / "c.png").exists()


# --- messages -------------------------------------------------------------------------------------

def test_python_construction_errors_name_the_field():
    with pytest.raises(ShadelabError, match=r"objects\.rings: .*params=\{'rings': 8\}"):
        Object(primitive="sphere", rings=8)
    with pytest.raises(ShadelabError, match=r"^render: expected a RenderSettings, got dict"):
        Scene(render={"shading": "flat"})
    with pytest.raises(ShadelabError, match=r"^shading: not a field of Scene; it belongs to RenderSettings"):
        Scene(shading="flat")
    with pytest.raises(ShadelabError, match=r"material\.shinines: .*did you mean 'shininess'"):
        Material(shinines=3)
    with pytest.raises(ShadelabError, match=r"did you mean 'shading'\?"):
        shadelab.render(Scene(), shadig="flat")


def test_a_field_in_the_wrong_table_names_the_right_one(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('[image]\nshading = "flat"\n')
    with pytest.raises(ShadelabError, match=r"image\.shading: unknown key; it belongs in \[render\]"):
        Scene.load(str(p))
    p.write_text('[[objects]]\nprimitive = "sphere"\nshininess = 3\n')
    with pytest.raises(ShadelabError, match=r"it belongs in \[objects\.material\]"):
        Scene.load(str(p))


def test_docstrings_list_every_override_and_field():
    import dataclasses
    doc = shadelab.render.__doc__
    for f in dataclasses.fields(shadelab.RenderSettings) + dataclasses.fields(shadelab.ImageSettings):
        assert f.name in doc
    for cls in (shadelab.RenderSettings, shadelab.ImageSettings, shadelab.Camera, shadelab.Light, Material, Object):
        for f in dataclasses.fields(cls):
            if f.name != "source":
                assert f.name in cls.__doc__, (cls.__name__, f.name)


def test_eye_on_a_framed_scene_keeps_the_objects_between_near_and_far(ball):
    s = _cli(["--eye", "0,0,100"], ball)
    assert s.camera.eye == (0, 0, 100) and np.allclose(s.camera.target, 0, atol=1e-9)
    assert s.camera.near < 99 and s.camera.far > 101
    from shadelab.diagnostics import check
    assert check(s) == []
