"""Hardening: hostile geometry, rasterizer properties, memory limits, atomic output, scene-key errors.

- Geometry that is legal but nasty (degenerate, huge, behind the eye, NaN normals, near float
  limits, the camera inside a mesh) renders without NaN pixels, cracks or crashes, or is refused
  with a ShadelabError naming the file and field.
- Watertightness: a mesh that shares edges claims every covered pixel exactly once.
- Determinism: triangle order (for untied geometry), repeated runs and thread counts do not
  change a single bit.
- Frames that need more memory than allowed are refused before anything is allocated.
- Output PNGs are replaced atomically: a failure never leaves a partial or a new file.

Hypothesis profiles ``ci`` (default) and ``long`` (HYPOTHESIS_PROFILE=long).
"""
from __future__ import annotations

import contextlib
import io
import math
import os
import re

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Mesh, Object, RenderSettings, Scene, ShadelabError
from shadelab import cli

# hypothesis profiles "ci" (default) and "long" (HYPOTHESIS_PROFILE=long) live in conftest.py

SHADINGS = ("flat", "gouraud", "phong")
LIGHTS = (Light(type="point", position=(1.0, 2.0, 3.0), ambient=(0.1, 0.1, 0.1)),
          Light(type="directional", direction=(-1.0, -1.0, -1.0), specular=(0.5, 0.5, 0.5)),
          Light(type="spot", position=(0.0, 0.0, 4.0), direction=(0.0, 0.0, -1.0), spot_cutoff=40.0))
SHINY = Material(specular=(0.5, 0.5, 0.5), shininess=16.0, emission=(0.01, 0.01, 0.01))


def cli_run(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        status = cli.main(argv)
    return status, err.getvalue()


def scene_of(mesh: Mesh, camera: Camera = Camera(), size: int = 32, **render) -> Scene:
    return Scene(objects=(Object(mesh=mesh, material=SHINY),), lights=LIGHTS, camera=camera,
                 image=ImageSettings(width=size, height=size, background=(0.05, 0.1, 0.15)),
                 render=RenderSettings(**render))


def render_ok_or_refused(scene: Scene):
    """An image with no NaN and every value in [0, 1], or a ShadelabError; returns the image or None."""
    try:
        img = shadelab.render(scene)
    except ShadelabError as e:
        assert str(e), "an error without a message"
        return None
    assert img.dtype == np.float32 and img.shape == (scene.image.height, scene.image.width, 3)
    assert np.all(np.isfinite(img)), "NaN or infinite pixels"
    assert img.min() >= 0.0 and img.max() <= 1.0
    return img


def faces_of(scene: Scene) -> np.ndarray:
    from shadelab.pipeline import rasterize
    from shadelab.prepare import prepare
    return rasterize(prepare(scene)).face


TRI = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


# --- hostile geometry ------------------------------------------------------------------------------

GEOMETRY = {
    "degenerate": (np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]), [[0, 1, 2]], None),
    "zero_area": (np.zeros((3, 3)), [[0, 1, 2]], None),
    "repeated_index": (TRI, [[0, 0, 1], [1, 2, 2], [0, 1, 2]], None),
    "zero_normals": (TRI, [[0, 1, 2]], np.zeros((3, 3))),
    "nan_normals": (TRI, [[0, 1, 2]], np.full((3, 3), np.nan)),
    "inf_normals": (TRI, [[0, 1, 2]], np.array([[np.inf, 0, 0], [0, -np.inf, 0], [1e300, 1e300, 0]])),
    "duplicate_vertices": (np.concatenate([TRI, TRI, TRI]), [[0, 1, 2], [3, 4, 5], [6, 7, 8], [0, 4, 8]], None),
    "crosses_near": (np.array([[-1.0, -1, 3.5], [1, -1, 2.5], [0, 1, 2.95]]), [[0, 1, 2]], None),
    "behind_eye": (np.array([[-1.0, -1, 5], [1, -1, 5], [0, 1, 4]]), [[0, 1, 2]], None),
    "spans_eye": (np.array([[-1.0, -1, 5], [1, -1, -5], [0, 1, 5]]), [[0, 1, 2]], None),
    "through_eye": (np.array([[0.0, 0, 3], [1, 0, 3], [0, 1, 3]]), [[0, 1, 2]], None),
    "million_times_viewport": (np.array([[-1e6, -1e6, 0], [1e6, -1e6, 0], [0, 1e6, 0]]), [[0, 1, 2]], None),
    "edge_on": (np.array([[-1.0, 0, 0], [1, 0, 0], [0, 0, -1]]), [[0, 1, 2]], None),
    "tiny": (TRI * 1e-300, [[0, 1, 2]], None),
    "subnormal": (TRI * 5e-324, [[0, 1, 2]], None),
    "near_float_limit": (TRI * 1e300, [[0, 1, 2]], None),
    "max_float": (np.array([[-1.7e308, -1.7e308, 0], [1.7e308, -1.7e308, 0], [0, 1.7e308, 0]]), [[0, 1, 2]], None),
    "beyond_far": (TRI + [0, 0, -200.0], [[0, 1, 2]], None),
    "empty": (np.zeros((0, 3)), np.zeros((0, 3), int), None),
}


#: what each input must give, in every shading, space and with or without two-sided lighting:
#:   "refused": Scene construction raises a ShadelabError naming objects.mesh and the 1e30 bound;
#:   "nothing": an image of the background only (degenerate, off-screen, clipped or sub-pixel);
#:   "drawn": some pixels, not all, differ from the background;  "covers": every pixel does.
HOSTILE_OUTCOME = {
    "degenerate": "nothing", "zero_area": "nothing", "edge_on": "nothing", "empty": "nothing",
    "tiny": "nothing", "subnormal": "nothing",                       # far under a pixel
    "behind_eye": "nothing", "through_eye": "nothing", "beyond_far": "nothing",   # clipped away
    "crosses_near": "nothing",            # what survives the near plane lies outside the field of view
    "repeated_index": "drawn", "zero_normals": "drawn", "nan_normals": "drawn", "inf_normals": "drawn",
    "duplicate_vertices": "drawn", "spans_eye": "drawn",
    "million_times_viewport": "covers",
    "near_float_limit": "refused", "max_float": "refused",
}


def test_every_hostile_input_has_an_outcome():
    assert set(HOSTILE_OUTCOME) == set(GEOMETRY)


@pytest.mark.parametrize("space", ["eye", "object", "tangent"])
@pytest.mark.parametrize("shading", SHADINGS)
@pytest.mark.parametrize("name", sorted(GEOMETRY))
def test_hostile_geometry(name, shading, space):
    pos, faces, normals = GEOMETRY[name]
    expected = HOSTILE_OUTCOME[name]
    mesh = Mesh(pos, np.array(faces), normals=normals, uvs=np.zeros((len(pos), 2)))
    for two_sided in (False, True):
        if expected == "refused":
            with pytest.raises(ShadelabError, match=r"^objects\.mesh: vertex coordinates reach .*at most 1e\+30"):
                scene_of(mesh, shading=shading, space=space, two_sided=two_sided)
            continue
        scene = scene_of(mesh, shading=shading, space=space, two_sided=two_sided)
        img = shadelab.render(scene)         # no ShadelabError: these inputs are legal
        assert img.dtype == np.float32 and img.shape == (scene.image.height, scene.image.width, 3)
        assert np.all(np.isfinite(img)), "NaN or infinite pixels"
        assert img.min() >= 0.0 and img.max() <= 1.0
        drawn = np.any(img != np.asarray(scene.image.background, np.float32), axis=-1)
        outcome = "nothing" if not drawn.any() else "covers" if drawn.all() else "drawn"
        assert outcome == expected, (two_sided, f"{drawn.mean():.1%} of the pixels drawn")


def test_coordinates_near_float_limits_are_refused_with_the_field():
    with pytest.raises(ShadelabError, match=r"objects.mesh: vertex coordinates reach 1e\+300; at most"):
        scene_of(Mesh(TRI * 1e300, [[0, 1, 2]]))
    import trimesh
    with pytest.raises(ShadelabError, match=r"objects.mesh"):
        Object(mesh=trimesh.Trimesh(TRI * 1e31, [[0, 1, 2]], process=False))
    # every number bounded by 1e30 keeps the products finite: a mesh at 1e20 scaled by 1e20, lit from 1e30
    for shading in SHADINGS:
        big = Scene(objects=(Object(mesh=Mesh(TRI * 1e20, [[0, 1, 2]]), scale=(1e20, 1e20, 1e20),
                                    translate=(0, 0, -1e30), material=SHINY),),
                    lights=(Light(type="point", position=(1e30, 1e30, 1e30), attenuation=(1e30, 1e30, 1e30)),
                            Light(type="spot", position=(-1e30, 0, 1e30), direction=(1e30, 1e-30, -1e30),
                                  spot_cutoff=1e-30, spot_exponent=1e30, diffuse=(1e30, 1e30, 1e30))),
                    camera=Camera(eye=(0, 0, 1e30), target=(1e-30, 0, -1e30), fov_y=1e-28, near=1e-30, far=1e30),
                    image=ImageSettings(width=8, height=8), render=RenderSettings(shading=shading))
        render_ok_or_refused(big)
    for value in (1e300, -1e31, math.inf, math.nan):
        with pytest.raises(ShadelabError, match="camera.eye"):
            Camera(eye=(0.0, 0.0, value))
        with pytest.raises(ShadelabError, match="lights.position"):
            Light(type="point", position=(value, 0.0, 0.0))


def test_a_mesh_file_near_float_limits_names_the_file(tmp_path):
    path = tmp_path / "huge.obj"
    path.write_text("v 0 0 0\nv 1e300 0 0\nv 0 1e300 0\nf 1 2 3\n")
    status, err = cli_run(["render", str(path), "-o", str(tmp_path / "o.png"), "--size", "8x8"])
    assert status == 2 and err.startswith("shadelab: error: ") and "huge.obj" in err, err
    assert not (tmp_path / "o.png").exists()


@pytest.mark.parametrize("shading", SHADINGS)
def test_camera_inside_a_closed_mesh_no_crack(shading):
    """From inside a sphere every pixel sees the sphere: no crack, no NaN, lit from inside."""
    from shadelab.mesh import uv_sphere
    sphere = uv_sphere(2.0, 12, 16)
    cam = Camera(eye=(0.1, 0.2, 0.3), target=(1.0, 0.5, -2.0), near=0.05, far=10.0)
    scene = Scene(objects=(Object(mesh=sphere),), lights=(Light(type="point", position=(0.0, 0.0, 0.0)),),
                  camera=cam, image=ImageSettings(width=48, height=40),
                  render=RenderSettings(shading=shading, two_sided=True))
    img = render_ok_or_refused(scene)
    assert np.all(faces_of(scene) >= 0), "a pixel saw through the sphere"
    assert np.all(img.sum(-1) > 0)


def test_near_plane_crossing_plane_has_no_crack():
    """A huge finely split floor crossing the near plane and running past far: every pixel below the
    horizon belongs to exactly the floor, no pixel missed between its triangles."""
    from shadelab.mesh import plane
    floor = plane(1e4, 64)
    cam = Camera(eye=(0.0, 1.0, 0.0), target=(0.0, -0.3, -1.0), near=0.5, far=50.0)
    scene = Scene(objects=(Object(mesh=floor),), camera=cam, image=ImageSettings(width=64, height=64),
                  render=RenderSettings(shading="phong"))
    render_ok_or_refused(scene)
    face = faces_of(scene)
    covered = face >= 0
    # each column: covered pixels form one run reaching the bottom row (no holes)
    for x in range(face.shape[1]):
        col = covered[:, x]
        assert col[-1]
        first = np.argmax(col)
        assert np.all(col[first:]), f"crack in column {x}"


# --- watertightness --------------------------------------------------------------------------------

def ortho_scene(mesh: Mesh, w: int, h: int) -> Scene:
    """Orthographic, looking down -Z at the z = 0 plane; world x in [-w/2, w/2] maps to pixels 0..w."""
    cam = Camera(eye=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0), projection="orthographic", height=float(h),
                 near=1.0, far=10.0)
    return Scene(objects=(Object(mesh=mesh),), camera=cam, image=ImageSettings(width=w, height=h))


def per_triangle_coverage(scene: Scene) -> np.ndarray:
    """(F, H, W) bool: each face rasterized alone by the NumPy reference rasterizer."""
    import dataclasses
    from shadelab.prepare import prepare
    from shadelab.raster.reference import rasterize_reference
    prep = prepare(scene)
    out = np.zeros((len(prep.faces),) + (prep.height, prep.width), bool)
    for f in range(len(prep.faces)):
        alone = dataclasses.replace(prep, draw=np.array([f], np.int64))
        out[f] = rasterize_reference(alone).face == f
    return out


def check_watertight(mesh: Mesh, w: int, h: int) -> np.ndarray:
    scene = ortho_scene(mesh, w, h)
    face = faces_of(scene)
    alone = per_triangle_coverage(scene)
    count = alone.sum(0)
    assert count.max() <= 1, f"{int((count > 1).sum())} pixels claimed twice"
    assert np.array_equal(count == 1, face >= 0), "the whole mesh and its triangles disagree on coverage"
    ys, xs = np.nonzero(face >= 0)
    assert np.all(alone[face[ys, xs], ys, xs]), "a pixel went to a triangle that does not cover it"
    return face


@st.composite
def jittered_grids(draw):
    """A rows x cols grid over a w x h image; inner vertices jittered (or put on pixel centres),
    each cell split along a random diagonal, faces CCW or CW at random."""
    w, h = draw(st.integers(4, 40)), draw(st.integers(4, 40))
    rows, cols = draw(st.integers(1, 6)), draw(st.integers(1, 6))
    xs = np.linspace(-w / 2, w / 2, cols + 1)
    ys = np.linspace(-h / 2, h / 2, rows + 1)
    X, Y = np.meshgrid(xs, ys)
    mode = draw(st.sampled_from(["jitter", "centres", "grid"]))
    inner = (slice(1, rows), slice(1, cols))
    if mode != "grid" and rows > 1 and cols > 1:
        n = (rows - 1) * (cols - 1)
        jx = draw(st.lists(st.floats(-0.45, 0.45), min_size=n, max_size=n))
        jy = draw(st.lists(st.floats(-0.45, 0.45), min_size=n, max_size=n))
        cw, ch = w / cols, h / rows
        X[inner] += np.array(jx).reshape(rows - 1, cols - 1) * cw
        Y[inner] += np.array(jy).reshape(rows - 1, cols - 1) * ch
        if mode == "centres":   # snap inner vertices onto pixel centres (world = pixel centre - w/2)
            X[inner] = np.floor(X[inner] + w / 2) + 0.5 - w / 2
            Y[inner] = np.floor(Y[inner] + h / 2) + 0.5 - h / 2
    pos = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    faces = []
    flips = draw(st.lists(st.booleans(), min_size=2 * rows * cols, max_size=2 * rows * cols))
    for r in range(rows):
        for c in range(cols):
            a, b = r * (cols + 1) + c, r * (cols + 1) + c + 1
            d, e = a + cols + 1, b + cols + 1
            tris = [(a, b, e), (a, e, d)] if draw(st.booleans()) else [(a, b, d), (b, e, d)]
            for t in tris:
                a2 = np.cross(pos[t[1]] - pos[t[0]], pos[t[2]] - pos[t[0]])[2]
                assume(a2 > 0)      # jitter or snapping folded the grid: its triangles would overlap
                faces.append(t[::-1] if flips[len(faces)] else t)
    return Mesh(pos, np.array(faces)), w, h


@given(grid=jittered_grids())
def test_watertight_grid(grid):
    mesh, w, h = grid
    face = check_watertight(mesh, w, h)
    assert np.all(face >= 0), "the grid covers the whole image, yet a pixel was missed"


@st.composite
def fans(draw):
    """A convex fan: points on an ellipse (angles sorted), centred anywhere, possibly on a pixel centre."""
    w, h = draw(st.integers(8, 40)), draw(st.integers(8, 40))
    n = draw(st.integers(3, 14))
    gaps = np.array(draw(st.lists(st.floats(0.05, 1.0), min_size=n, max_size=n)))
    gaps = gaps / gaps.sum() * 2 * math.pi
    assume(gaps.max() < 0.95 * math.pi)      # the centre inside: the fan's triangles do not overlap
    angles = draw(st.floats(0, 2 * math.pi)) + np.concatenate([[0.0], np.cumsum(gaps[:-1])])
    cx = draw(st.floats(-w / 4, w / 4))
    cy = draw(st.floats(-h / 4, h / 4))
    if draw(st.booleans()):
        cx, cy = math.floor(cx) + 0.5, math.floor(cy) + 0.5
    rx, ry = draw(st.floats(1, w)), draw(st.floats(1, h))
    rim = np.stack([cx + rx * np.cos(angles), cy + ry * np.sin(angles), np.zeros(n)], 1)
    pos = np.concatenate([[[cx, cy, 0.0]], rim])
    faces = np.array([[0, 1 + i, 1 + (i + 1) % n] for i in range(n)])
    return Mesh(pos, faces), w, h


@given(fan=fans())
def test_watertight_fan(fan):
    mesh, w, h = fan
    check_watertight(mesh, w, h)


def test_watertight_on_exact_pixel_centres():
    """Edges through rows and columns of pixel centres: the top-left rule gives each to one triangle."""
    w = h = 8
    pts = [(x + 0.5 - w / 2, y + 0.5 - h / 2) for y in (-1, 3, 8) for x in (-1, 3, 8)]
    pos = np.array([(x, y, 0.0) for x, y in pts])
    faces = []
    for r in range(2):
        for c in range(2):
            a = r * 3 + c
            faces += [(a, a + 1, a + 4), (a, a + 4, a + 3)]
    face = check_watertight(Mesh(pos, np.array(faces)), w, h)
    assert np.all(face >= 0)


# --- determinism -----------------------------------------------------------------------------------

@st.composite
def untied_triangles(draw):
    """Triangles at distinct depths (0.2 apart): which is in front never depends on order."""
    n = draw(st.integers(2, 12))
    pos, faces = [], []
    zs = draw(st.permutations(list(range(n))))
    for i in range(n):
        pts = draw(st.lists(st.tuples(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2)), min_size=3, max_size=3))
        z = -0.2 * zs[i]
        pos += [(x, y, z) for x, y in pts]
        faces.append((3 * i, 3 * i + 1, 3 * i + 2))
    return np.array(pos), np.array(faces)


@given(tris=untied_triangles(), shading=st.sampled_from(SHADINGS), data=st.data())
def test_triangle_order_does_not_change_the_image(tris, shading, data):
    pos, faces = tris
    order = np.array(data.draw(st.permutations(list(range(len(faces))))))
    cam = Camera(eye=(0.3, 0.2, 4.0), target=(0.0, 0.0, -1.0))
    a = shadelab.render(scene_of(Mesh(pos, faces), cam, size=40, shading=shading, two_sided=True))
    b = shadelab.render(scene_of(Mesh(pos, faces[order]), cam, size=40, shading=shading, two_sided=True))
    assert np.array_equal(a, b)


@given(grid=jittered_grids(), data=st.data())
def test_face_order_of_a_shared_edge_mesh_does_not_change_coverage(grid, data):
    mesh, w, h = grid
    order = np.array(data.draw(st.permutations(list(range(len(mesh.faces))))))
    a = faces_of(ortho_scene(mesh, w, h))
    b = faces_of(ortho_scene(Mesh(mesh.positions, mesh.faces[order]), w, h))
    assert np.array_equal(order[b], a)


def test_same_image_every_run_and_thread_count(monkeypatch):
    # SHADELAB_THREADS (threads.count, read at every call) sets the threads; the grains made small so
    # that every stage (vertices, faces, set-up, binning, lighting, tiles, resolve) runs on all of them
    from shadelab import pipeline, prepare, threads as th
    from shadelab.compile import RENDER_KERNELS
    from shadelab.mesh import torus
    monkeypatch.setattr(pipeline, "PARALLEL_FACES", 64)
    monkeypatch.setattr(pipeline, "PARALLEL_LIGHT", 64)
    monkeypatch.setattr(prepare, "PARALLEL_VERTICES", 64)
    ran, run = {}, th.run

    def spy(kernel, args, workers):
        ran[kernel.__name__] = max(ran.get(kernel.__name__, 0), workers)
        return run(kernel, args, workers)
    monkeypatch.setattr(th, "run", spy)
    scene = Scene(objects=(Object(mesh=torus(0.7, 0.3, 24, 48), rotate=(30, 20, 0), material=SHINY),),
                  lights=LIGHTS, image=ImageSettings(width=96, height=80, samples=2))
    images = {}
    for threads in (1, 2, 1, 3, 2):
        monkeypatch.setenv("SHADELAB_THREADS", str(threads))
        for shading in SHADINGS:
            img = shadelab.render(scene, shading=shading)
            if shading in images:
                assert np.array_equal(images[shading], img), f"{shading}: {threads} thread(s) differ"
            images[shading] = img
    assert {k: ran.get(k, 0) for k in RENDER_KERNELS} == dict.fromkeys(RENDER_KERNELS, 3)     # all of them, threaded


# --- memory limits ---------------------------------------------------------------------------------

def test_check_memory_refuses_up_front():
    from shadelab.pipeline import check_memory
    big = Scene(image=ImageSettings(width=100000, height=100000))
    with pytest.raises(ShadelabError, match="GiB") as e:
        check_memory(big)
    assert e.value.field == "image"
    check_memory(Scene(image=ImageSettings(width=64, height=64)))
    with pytest.raises(ShadelabError, match="over the limit"):
        check_memory(Scene(image=ImageSettings(width=64, height=64, samples=4)), max_memory=1000)
    with pytest.raises(ShadelabError):
        shadelab.render(Scene(image=ImageSettings(width=64, height=64, samples=16)), max_memory=10 ** 6)


@pytest.mark.parametrize("argv", [["--size", "100000x100000"], ["--size", "40000x40000", "--samples", "16"],
                                  ["--size", "64x64", "--samples", "4", "--max-memory", "0.0001"]])
def test_cli_refuses_huge_frames(tmp_path, argv):
    scene = tmp_path / "s.toml"
    scene.write_text('[[objects]]\nprimitive = "sphere"\n')
    out = tmp_path / "out.png"
    status, err = cli_run(["render", str(scene), "-o", str(out)] + argv)
    assert status == 2
    assert err.startswith("shadelab: error: ") and len(err.strip().splitlines()) == 1
    assert "GiB" in err and "s.toml" in err
    assert not out.exists()
    assert os.listdir(tmp_path) == ["s.toml"]


def test_cli_max_memory_allows_and_rejects_bad_values(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text('[image]\nwidth = 16\nheight = 16\n[[objects]]\nprimitive = "cube"\n')
    out = tmp_path / "out.png"
    assert cli_run(["render", str(scene), "-o", str(out), "--max-memory", "0.5"])[0] == 0
    assert out.exists()
    for bad in ("0", "-1", "lots", "nan"):
        status, err = cli_run(["render", str(scene), "-o", str(tmp_path / "x.png"), "--max-memory", bad])
        assert status == 2 and not (tmp_path / "x.png").exists(), (bad, err)


# --- atomic output ---------------------------------------------------------------------------------

def _scene_file(tmp_path, body: str = '[[objects]]\nprimitive = "sphere"\n') -> str:
    path = tmp_path / "s.toml"
    path.write_text("[image]\nwidth = 16\nheight = 12\n" + body)
    return str(path)


class _FailingFile:
    """A file that takes a few bytes, then fails like a full disk (or an interrupt)."""

    def __init__(self, f, error):
        self._f, self._error = f, error

    def write(self, data):
        self._f.write(bytes(data)[:9])
        raise self._error

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()


def _fail_writes(monkeypatch, error=None):
    """Image writes (the command's encoder and Pillow's alike, by file descriptor or by the temporary
    file's name) fail half-way through the file."""
    import builtins
    real_fdopen, real_open = os.fdopen, builtins.open
    error = error or OSError(28, "No space left on device")

    def fdopen(fd, mode="r", *args, **kwargs):
        f = real_fdopen(fd, mode, *args, **kwargs)
        return _FailingFile(f, error) if "w" in mode else f

    def open_(file, mode="r", *args, **kwargs):
        f = real_open(file, mode, *args, **kwargs)
        named = isinstance(file, (str, os.PathLike)) and os.path.basename(os.fspath(file)).startswith(".shadelab-")
        return _FailingFile(f, error) if ("w" in mode and named) else f
    monkeypatch.setattr(os, "fdopen", fdopen)
    monkeypatch.setattr(builtins, "open", open_)


def test_failed_save_leaves_old_file_and_no_temporary(tmp_path, monkeypatch):
    scene = _scene_file(tmp_path)
    out = tmp_path / "out.png"
    out.write_bytes(b"old image")
    _fail_writes(monkeypatch)
    status, err = cli_run(["render", scene, "-o", str(out)])
    assert status == 2 and "out.png" in err and "No space left" in err, err
    assert out.read_bytes() == b"old image"
    assert sorted(os.listdir(tmp_path)) == ["out.png", "s.toml"]


def test_failed_save_creates_no_new_file(tmp_path, monkeypatch):
    scene = _scene_file(tmp_path)
    _fail_writes(monkeypatch)
    status, _ = cli_run(["render", scene, "-o", str(tmp_path / "new.png")])
    assert status == 2
    assert os.listdir(tmp_path) == ["s.toml"]
    with pytest.raises(OSError):
        shadelab.save_png(np.zeros((4, 4, 3), np.float32), str(tmp_path / "api.png"))
    assert os.listdir(tmp_path) == ["s.toml"]


def test_interrupted_save_removes_the_temporary(tmp_path, monkeypatch):
    scene = _scene_file(tmp_path)
    out = tmp_path / "out.png"
    out.write_bytes(b"old image")
    _fail_writes(monkeypatch, KeyboardInterrupt())
    status, _ = cli_run(["render", scene, "-o", str(out)])
    assert status == 130
    assert out.read_bytes() == b"old image"
    assert sorted(os.listdir(tmp_path)) == ["out.png", "s.toml"]


def test_failed_rename_leaves_old_file(tmp_path, monkeypatch):
    scene = _scene_file(tmp_path)
    out = tmp_path / "out.png"
    out.write_bytes(b"old image")

    def no_replace(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(os, "replace", no_replace)
    status, err = cli_run(["render", scene, "-o", str(out)])
    assert status == 2 and "Permission denied" in err
    assert out.read_bytes() == b"old image"
    assert sorted(os.listdir(tmp_path)) == ["out.png", "s.toml"]


def test_failed_render_keeps_the_old_file(tmp_path):
    scene = _scene_file(tmp_path, '[[objects]]\nprimitive = "sphere"\nradius = -1\n')
    out = tmp_path / "out.png"
    out.write_bytes(b"old image")
    status, err = cli_run(["render", scene, "-o", str(out)])
    assert status == 2 and "objects[0].radius" in err, err
    assert out.read_bytes() == b"old image"


def test_successful_render_replaces_the_old_file_completely(tmp_path):
    from PIL import Image
    scene = _scene_file(tmp_path)
    out = tmp_path / "out.png"
    out.write_bytes(b"old image" * 1000)
    assert cli_run(["render", scene, "-o", str(out)])[0] == 0
    with Image.open(out) as im:
        assert im.size == (16, 12)
    assert sorted(os.listdir(tmp_path)) == ["out.png", "s.toml"]


@pytest.mark.parametrize("target", ["missing_dir/out.png", ""])     # (-o dir: a folder for it, issue 25)
def test_unwritable_output_is_a_one_line_error(tmp_path, target):
    scene = _scene_file(tmp_path)
    (tmp_path / "dir").mkdir()
    status, err = cli_run(["render", scene, "-o", str(tmp_path / target) if target else "bad\0name.png"])
    assert status == 2 and err.startswith("shadelab: error: ") and len(err.strip().splitlines()) == 1, err
    assert sorted(os.listdir(tmp_path)) == ["dir", "s.toml"] and os.listdir(tmp_path / "dir") == []


# --- scene keys and field errors -------------------------------------------------------------------

@pytest.mark.parametrize("text, field, hint", [
    ('[imag]\nwidth = 4\n', "imag", "image"),
    ('[image]\nwidht = 4\n', "image.widht", "width"),
    ('[render]\nshadding = "flat"\n', "render.shadding", "shading"),
    ('[camera]\nfovy = 30\n', "camera.fovy", "fov_y"),
    ('[[lights]]\ntype = "point"\npostion = [1, 2, 3]\n', "lights[0].postion", "position"),
    ('[[objects]]\nprimitive = "cube"\n[[objects]]\nprimitive = "cube"\ntranslat = [0, 0, 0]\n',
     "objects[1].translate" if False else "objects[1].translat", "translate"),
    ('[[objects]]\nprimitive = "cube"\n[objects.material]\ndifuse = [1, 0, 0]\n',
     "objects[0].material.difuse", "diffuse"),
])
def test_unknown_key_names_the_key_and_the_nearest(tmp_path, text, field, hint):
    for fmt in ("toml", "json"):
        path = tmp_path / f"s.{fmt}"
        if fmt == "toml":
            path.write_text(text)
        else:
            import json
            import tomllib
            path.write_text(json.dumps(tomllib.loads(text)))
        with pytest.raises(ShadelabError) as e:
            Scene.load(str(path))
        assert e.value.field == field and e.value.file == str(path)
        assert f"did you mean {hint!r}" in str(e.value)
        status, err = cli_run(["render", str(path), "-o", str(tmp_path / "o.png")])
        assert status == 2 and f"{path}: {field}: unknown key" in err and hint in err, err


def test_unknown_key_far_from_any_lists_the_valid_ones(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("[camera]\nzzzzzz = 1\n")
    with pytest.raises(ShadelabError, match="valid keys: eye, target, up"):
        Scene.load(str(path))


def test_control_characters_in_keys_stay_one_line(tmp_path):
    path = tmp_path / "s.json"
    path.write_text('{"image": {"wi\\ndth\\u001e": 3}}')
    status, err = cli_run(["render", str(path), "-o", str(tmp_path / "o.png")])
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert "\\n" in err


@pytest.mark.parametrize("text, field", [
    ('[image]\nwidth = "64"\n', "image.width"),
    ('[image]\nwidth = 0\n', "image.width"),
    ('[image]\nsamples = 1.5\n', "image.samples"),
    ('[image]\nbackground = "red"\n', "image.background"),
    ('[image]\nbackground = "123"\n', "image.background"),
    ('[image]\nbackground = [true, 0, 0]\n', "image.background"),
    ('[image]\nbackground = {r = 1}\n', "image.background"),
    ('[render]\nshading = 3\n', "render.shading"),
    ('[render]\ntwo_sided = "yes"\n', "render.two_sided"),
    ('[camera]\neye = [0, 0, nan]\n', "camera.eye"),
    ('[camera]\nfov_y = inf\n', "camera.fov_y"),
    ('[camera]\nnear = 1e-300\nfar = 1e300\n', "camera.far"),
    ('[camera]\nfov_y = "45"\n', "camera.fov_y"),
    ('[camera]\neye = [0, 0, 0]\n', "camera.target"),
    ('[[lights]]\ntype = "point"\n', "lights[0].position"),
    ('[[lights]]\ntype = "spot"\nposition = [0, 0, 1]\ndirection = [0, 0, 0]\nspot_cutoff = 10\n',
     "lights[0].direction"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 1]\nattenuation = [0, 0, 0]\n', "lights[0].attenuation"),
    ('[[lights]]\ntype = "point"\nposition = [0, 0, 1e300]\n', "lights[0].position"),
    ('lights = 3\n', "lights"),
    ('[[objects]]\nmesh = 3\n', "objects[0].mesh"),
    ('[[objects]]\nmesh = "nope.obj"\n', "objects[0].mesh"),
    ('[[objects]]\nmesh = "."\n', "objects[0].mesh"),
    ('[[objects]]\nmesh = "bad\\u0000name.obj"\n', "objects[0].mesh"),
    ('[[objects]]\nprimitive = "cube"\nmatrix = [[1, 0], [0, 1]]\n', "objects[0].matrix"),
    ('[[objects]]\nprimitive = "cube"\nscale = [1e31, 1, 1]\n', "objects[0].scale"),
    ('[[objects]]\nprimitive = "sphere"\nrings = 1e300\n', "objects[0].rings"),
    ('[[objects]]\nprimitive = "sphere"\nradius = 1e300\n', "objects[0].radius"),
    ('[[objects]]\nprimitive = "cube"\n[objects.material]\nshininess = -1\n', "objects[0].material.shininess"),
    ('[[objects]]\nprimitive = "cube"\n[objects.material]\ndiffuse_map = "missing.png"\n',
     "objects[0].material.diffuse_map"),
])
def test_bad_values_name_file_and_field(tmp_path, text, field):
    path = tmp_path / "s.toml"
    path.write_text(text)
    out = tmp_path / "o.png"
    status, err = cli_run(["render", str(path), "-o", str(out), "--size", "8x8"])
    assert status == 2, err
    assert err.startswith(f"shadelab: error: {path}: "), err
    if field:
        assert re.search(f": {re.escape(field)}" + r"(\[\d\])?: ", err), err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
