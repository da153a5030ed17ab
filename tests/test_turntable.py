"""shadelab turntable: frame k is render() with the camera turned by k * 360 / N about +Y through the
target; lights that turn with it; the same GIF/WebP bytes twice; MP4; one-line errors."""
import dataclasses
import math

import numpy as np
import pytest

import shadelab
from shadelab import Scene
from shadelab.cli import main
from shadelab.conventions import to_png_bytes
from shadelab.turntable import orbit, turntable

iio = pytest.importorskip("imageio.v3", reason="imageio is not installed (the 'lab' extra)")

SCENE = """
[image]
width = 36
height = 28
background = [0.1, 0.1, 0.15]
[camera]
eye = [0.5, 1.2, 3]
target = [0.1, 0.2, 0]
[[lights]]
type = "point"
position = [2, 2, 2]
[[lights]]
type = "spot"
position = [-1, 2, 1]
direction = [0.5, -1, -0.5]
spot_cutoff = 40
diffuse = [0.3, 0.3, 0.6]
[[objects]]
primitive = "torus"
rings = 8
segments = 12
rotate = [60, 20, 0]
[objects.material]
diffuse = [0.9, 0.4, 0.1]
specular = [0.8, 0.8, 0.8]
shininess = 20
"""


@pytest.fixture()
def scene_file(tmp_path):
    p = tmp_path / "knot.toml"
    p.write_text(SCENE)
    return p


def _ry(deg):
    a = math.radians(deg)
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def _turned(scene, deg, lights):
    """The scene turned by an independent rotation matrix (not orbit())."""
    R, t = _ry(deg), np.array(scene.camera.target)
    cam = dataclasses.replace(scene.camera, eye=tuple(R @ (np.array(scene.camera.eye) - t) + t),
                              up=tuple(R @ np.array(scene.camera.up)))
    out = dataclasses.replace(scene, camera=cam)
    if lights == "camera":
        out = dataclasses.replace(out, lights=tuple(dataclasses.replace(
            li, position=None if li.position is None else tuple(R @ (np.array(li.position) - t) + t),
            direction=None if li.direction is None else tuple(R @ np.array(li.direction))) for li in scene.lights))
    return out


@pytest.mark.parametrize("lights", ["world", "camera"])
def test_frame_k_is_the_render_with_the_camera_turned(scene_file, lights):
    sc = Scene.load(str(scene_file))
    frames = turntable(sc, 6, lights=lights, progress=False)
    assert len(frames) == 6 and all(f.shape == (28, 36, 3) and f.dtype == np.uint8 for f in frames)
    np.testing.assert_array_equal(frames[0], to_png_bytes(shadelab.render(sc), "linear"))
    for k in range(1, 6):
        want = to_png_bytes(shadelab.render(_turned(sc, k * 60.0, lights)), "linear")
        np.testing.assert_array_equal(frames[k], want)
    assert len({f.tobytes() for f in frames}) == 6


def test_orbit_keeps_elevation_and_distance(scene_file):
    sc = Scene.load(str(scene_file))
    t = np.array(sc.camera.target)
    d0 = np.array(sc.camera.eye) - t
    for deg in (10, 90, 180, 275.5):
        cam = orbit(sc, deg).camera
        d = np.array(cam.eye) - t
        assert np.linalg.norm(d) == pytest.approx(np.linalg.norm(d0), abs=1e-12)
        assert d[1] == pytest.approx(d0[1], abs=1e-12)                            # height above the target
        az = math.degrees(math.atan2(d[0], d[2]) - math.atan2(d0[0], d0[2])) % 360  # +Z turns towards +X
        assert az == pytest.approx(deg % 360, abs=1e-9)
        assert cam.target == sc.camera.target
    assert orbit(sc, 0) is sc


def test_symmetric_object_under_turning_lights_looks_the_same(tmp_path):
    # a sphere about +Y, 12 segments: turning camera and lights by 30 degrees is a symmetry of the scene
    text = SCENE.replace('primitive = "torus"\nrings = 8\nsegments = 12\nrotate = [60, 20, 0]',
                         'primitive = "sphere"\nrings = 6\nsegments = 12').replace("target = [0.1, 0.2, 0]",
                                                                                  "target = [0, 0.2, 0]")
    p = tmp_path / "ball.toml"
    p.write_text(text)
    sc = Scene.load(str(p))
    frames = turntable(sc, 12, lights="camera", progress=False)
    for f in frames[1:]:
        diff = np.abs(f.astype(int) - frames[0].astype(int))
        assert diff.max() <= 1 and (diff > 0).mean() < 0.01
    world = turntable(sc, 4, lights="world", progress=False)
    assert not np.array_equal(world[0], world[2])         # the lights stay: the far side is lit otherwise


def test_cli_gif_and_webp_same_bytes_twice(scene_file, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["turntable", str(scene_file), "--frames", "5"]) == 0
    gif = (tmp_path / "knot.turntable.gif").read_bytes()                 # named after the scene
    assert capsys.readouterr().err == ""                                 # no progress bar off a terminal
    assert main(["turntable", str(scene_file), "--frames", "5", "-o", "again.gif"]) == 0
    assert (tmp_path / "again.gif").read_bytes() == gif
    frames = iio.imread(tmp_path / "again.gif", index=None)
    assert frames.shape[:3] == (5, 28, 36)
    want = turntable(Scene.load(str(scene_file)), 5, progress=False)
    for got, w in zip(frames, want):                                     # one 256-colour palette of all frames
        assert np.abs(got[..., :3].astype(int) - w).mean() < 1.0
    for name in ("a.webp", "b.webp"):
        assert main(["turntable", str(scene_file), "--frames", "5", "--fps", "10", "-o", name]) == 0
    assert (tmp_path / "a.webp").read_bytes() == (tmp_path / "b.webp").read_bytes()
    from PIL import Image
    with Image.open(tmp_path / "a.webp") as im:
        assert (im.format, im.n_frames, im.size, im.info.get("loop")) == ("WEBP", 5, (36, 28), 0)
        im.seek(1)
        im.load()
        assert im.info.get("duration") == 100


def test_cli_mp4(scene_file, tmp_path):
    ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="imageio-ffmpeg is not installed (the 'lab' extra)")
    out = tmp_path / "spin.mp4"
    assert main(["turntable", str(scene_file), "--frames", "4", "--size", "33x27", "-o", str(out)]) == 0
    reader = ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert tuple(meta["size"]) == (34, 28)                              # odd sizes padded to even
    assert sum(1 for _ in reader) == 4


@pytest.mark.parametrize("args, needle", [
    (["--frames", "0"], "--frames"),
    (["--frames", "many"], "whole number"),
    (["--frames", "-3"], "between 1"),
    (["--fps", "0"], "--fps"),
    (["-o", "spin.avi"], ".avi"),
    (["-o", "spin"], "(none)"),
])
def test_bad_input(scene_file, tmp_path, monkeypatch, capsys, args, needle):
    monkeypatch.chdir(tmp_path)
    before = set(tmp_path.iterdir())
    assert main(["turntable", str(scene_file), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("shadelab: error: ") and err.count("\n") == 1 and needle in err, err
    assert set(tmp_path.iterdir()) == before


def test_progress_bar_only_on_a_terminal(scene_file, monkeypatch):
    pytest.importorskip("tqdm", reason="tqdm is not installed (the 'lab' extra)")
    import io
    import sys

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    sc = Scene.load(str(scene_file))
    for stream, shown in ((Terminal(), True), (io.StringIO(), False)):
        monkeypatch.setattr(sys, "stderr", stream)
        turntable(sc, 3, progress=None)
        assert ("/3 [" in stream.getvalue()) is shown, stream.getvalue()


def test_a_framed_scene_orbits_its_framed_camera(tmp_path):
    # no [camera]: the camera frames the objects; the orbit turns that camera (it is not re-framed)
    p = tmp_path / "framed.toml"
    p.write_text(SCENE.replace("[camera]\neye = [0.5, 1.2, 3]\ntarget = [0.1, 0.2, 0]\n", ""))
    sc = Scene.load(str(p))
    assert sc.framed
    frames = turntable(sc, 4, lights="world", progress=False)
    np.testing.assert_array_equal(frames[0], to_png_bytes(shadelab.render(sc), "linear"))
    fixed = dataclasses.replace(sc, camera=sc.camera, framed=False)
    for k in (1, 2, 3):
        np.testing.assert_array_equal(frames[k], to_png_bytes(shadelab.render(_turned(fixed, 90.0 * k, "world")),
                                                              "linear"))
    assert not np.array_equal(frames[0], frames[2])


def test_output_gets_the_usual_permissions(scene_file, tmp_path):
    import os
    mask = os.umask(0o022)
    os.umask(mask)
    out = tmp_path / "spin.gif"
    assert main(["turntable", str(scene_file), "--frames", "2", "-o", str(out)]) == 0
    assert out.stat().st_mode & 0o777 == 0o666 & ~mask
    out.chmod(0o640)
    assert main(["turntable", str(scene_file), "--frames", "2", "-o", str(out)]) == 0
    assert out.stat().st_mode & 0o777 == 0o640                          # a replaced file keeps its mode
