"""shadelab grid: every cell is the independent render of its setting, pixel for pixel; headers;
the value syntax; one-line errors with no file written."""
import numpy as np
import pytest
from PIL import Image

import shadelab
from shadelab import Scene
from shadelab.cli import main
from shadelab.conventions import to_png_bytes
from shadelab.grid import FRAME, cell_box, grid, layout, parse_axis, split_values

SCENE = """
[image]
width = 40
height = 30
background = [0.1, 0.2, 0.3]
[camera]
eye = [0, 0, 3]
[[lights]]
type = "point"
position = [2, 2, 2]
[[lights]]
type = "directional"
direction = [0, 0, -1]
diffuse = [0.2, 0.2, 0.4]
[[objects]]
primitive = "sphere"
radius = 0.8
rings = 6
segments = 10
[objects.material]
diffuse = [0.9, 0.4, 0.1]
specular = [0.8, 0.8, 0.8]
shininess = 20
"""


@pytest.fixture()
def scene_file(tmp_path):
    p = tmp_path / "ball.toml"
    p.write_text(SCENE)
    return p


def _cells(img, shape, rows, cols):
    lay = layout([[shape] * len(cols or [None]) for _ in (rows or [None])], rows, cols)
    assert img.shape == (lay.height, lay.width, 3)
    out = []
    for i in range(len(rows or [None])):
        row = []
        for j in range(len(cols or [None])):
            y, x = cell_box(lay, i, j, shape)
            row.append(img[y:y + shape[0], x:x + shape[1]])
        out.append(row)
    return out


def test_cli_grid_cells_are_the_renders_of_their_settings(scene_file, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["grid", str(scene_file), "--rows", "shading=flat,gouraud,phong",
                 "--cols", "render.lighting=phong,blinn-phong"]) == 0
    img = np.asarray(Image.open(tmp_path / "ball.grid.png").convert("RGB"))     # named after the scene
    rows = ["shading=flat", "shading=gouraud", "shading=phong"]
    cols = ["render.lighting=phong", "render.lighting=blinn-phong"]
    cells = _cells(img, (30, 40), rows, cols)
    base = Scene.load(str(scene_file))
    seen = []
    for i, shading in enumerate(("flat", "gouraud", "phong")):
        for j, lighting in enumerate(("phong", "blinn-phong")):
            want = to_png_bytes(shadelab.render(base, shading=shading, lighting=lighting), "linear")
            np.testing.assert_array_equal(cells[i][j], want)
            seen.append(want)
    # the six settings give six different images (so the comparison above means something)
    assert len({s.tobytes() for s in seen}) == 6
    # headers: text is drawn in the header strip and beside each row, and different labels differ
    lay = layout([[(30, 40)] * 2] * 3, rows, cols)
    top = img[:lay.ys[0] - 2, lay.xs[0]:]
    left = img[lay.ys[0]:, :lay.xs[0] - 2]
    assert (top != FRAME).any() and (left != FRAME).any()
    strips = [img[lay.ys[i]:lay.ys[i] + 30, :lay.xs[0] - 2] for i in range(3)]
    assert len({s.tobytes() for s in strips}) == 3


def test_api_grid_one_axis_and_srgb(scene_file):
    sc = Scene.load(str(scene_file)).with_overrides(transfer="srgb")
    img = grid(sc, cols=("samples", [1, 2]))
    cells = _cells(img, (30, 40), None, ["samples=1", "samples=2"])
    for j, n in enumerate((1, 2)):
        np.testing.assert_array_equal(cells[0][j], to_png_bytes(shadelab.render(sc, samples=n), "srgb"))


def test_size_axis_centres_smaller_cells(scene_file):
    sc = Scene.load(str(scene_file))
    img = grid(sc, rows="size=20x16,40x30")
    lay = layout([[(16, 20)], [(30, 40)]], ["size=20x16", "size=40x30"], None)
    y, x = cell_box(lay, 0, 0, (16, 20))
    np.testing.assert_array_equal(img[y:y + 16, x:x + 20], to_png_bytes(shadelab.render(sc, size=(20, 16)), "linear"))


def test_value_syntax():
    assert split_values("flat,gouraud, phong") == ["flat", "gouraud", "phong"]
    assert split_values("[2,3,1];[0,3,0]") == ["[2,3,1]", "[0,3,0]"]
    assert split_values("[2,3,1],[0,3,0]") == ["[2,3,1]", "[0,3,0]"]          # commas inside brackets
    assert split_values('"a,b",c') == ['"a,b"', "c"]
    ax = parse_axis("objects.*.material.shininess=8,16.5,[1,2]", "--rows")
    assert ax.path == "objects.*.material.shininess"
    assert [v for _, v in ax.values] == [8, 16.5, [1, 2]]
    assert parse_axis("shading=flat").path == "render.shading"
    assert parse_axis("background=[0,0,0]").path == "image.background"
    assert parse_axis("mistakes=no-renormalize").values[0][1] == "no-renormalize"
    assert parse_axis("lights.0.position=[2,3,1];[0,3,0]").labels() == ["lights.0.position=[2,3,1]",
                                                                         "lights.0.position=[0,3,0]"]


def test_dotted_paths_through_overrides(scene_file, tmp_path):
    out = tmp_path / "g.png"
    assert main(["grid", str(scene_file), "--rows", "objects.*.material.shininess=5,80",
                 "--cols", "lights.0.position=[2,2,2];[-2,2,2]", "-o", str(out)]) == 0
    img = np.asarray(Image.open(out).convert("RGB"))
    cells = _cells(img, (30, 40), ["objects.*.material.shininess=5", "objects.*.material.shininess=80"],
                   ["lights.0.position=[2,2,2]", "lights.0.position=[-2,2,2]"])
    import dataclasses
    base = Scene.load(str(scene_file))
    for i, s in enumerate((5.0, 80.0)):
        for j, pos in enumerate(((2, 2, 2), (-2, 2, 2))):
            obj = base.objects[0]
            sc = dataclasses.replace(base, objects=(dataclasses.replace(
                obj, material=dataclasses.replace(obj.material, shininess=s)),),
                lights=(dataclasses.replace(base.lights[0], position=pos),) + base.lights[1:])
            np.testing.assert_array_equal(cells[i][j], to_png_bytes(shadelab.render(sc), "linear"))


@pytest.mark.parametrize("args, needle", [
    (["--rows", "shadin=flat,phong"], "did you mean 'shading'"),
    (["--rows", "shading=flat,glossy"], "must be one of"),
    (["--rows", "shading"], "FIELD=V1,V2"),
    (["--rows", "shading=flat,,phong"], "empty value"),
    (["--cols", "samples=0"], "samples=0: must be"),
    (["--cols", "objects.0.material.shinyness=1,2"], "did you mean 'shininess'"),
    (["--rows", "shading=flat", "--set", "objects.0.material.shininess=abc"], "--set objects.0.material.shininess"),
    (["--cols", "size=10by10"], "WxH"),
    (["--cols", "lights.7.position=[1,2,3]"], "lights"),
    ([], "--rows"),
    (["--rows", "shading=flat", "-o", "x.gif"], ".gif"),
    (["--rows", "shading=flat", "--set", "render.shading"], "PATH=VALUE"),
])
def test_bad_input_one_line_status_2_no_file(scene_file, tmp_path, monkeypatch, capsys, args, needle):
    monkeypatch.chdir(tmp_path)
    before = set(tmp_path.iterdir())
    assert main(["grid", str(scene_file), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("shadelab: error: ") and err.count("\n") == 1 and needle in err, err
    assert set(tmp_path.iterdir()) == before


def test_mistakes_axis(scene_file):
    sc = Scene.load(str(scene_file)).with_overrides(transfer="srgb")
    img = grid(sc, cols="mistakes=[],unclamped-diffuse,no-srgb")
    labels = ["mistakes=[]", "mistakes=unclamped-diffuse", "mistakes=no-srgb"]
    cells = _cells(img, (30, 40), None, labels)
    for j, (mistakes, transfer) in enumerate((((), "srgb"), (("unclamped-diffuse",), "srgb"), (("no-srgb",), "linear"))):
        want = to_png_bytes(shadelab.render(sc, mistakes=mistakes), transfer)
        np.testing.assert_array_equal(cells[0][j], want)
    assert not np.array_equal(cells[0][0], cells[0][2])
