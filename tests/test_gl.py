"""The OpenGL backend (shadelab.gl): parity with the CPU backend, textures, the GLSL assembly, and
the error when no context can be made.  GL tests skip only when no OpenGL context is available."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene
from shadelab.errors import ShadelabError

# the conformance tolerance (check.py): at most 0.2 % of pixels with a channel more than 2/255 off,
# at most 0.1 % of pixels covered in one image and not the other
MAX_FRAC_GT2 = 0.002
MAX_COVERAGE_MISMATCH = 0.001
BACKGROUND = (0.1, 0.2, 0.3)


def to_bytes(img: np.ndarray) -> np.ndarray:
    return np.floor(np.clip(np.asarray(img, np.float64), 0, 1) * 255 + 0.5).astype(np.int16)


def differences(a: np.ndarray, b: np.ndarray, background=BACKGROUND) -> tuple[float, float, int]:
    """(fraction of pixels off by more than 2/255, coverage mismatch fraction, max abs) as check.py measures."""
    A, B = to_bytes(a), to_bytes(b)
    bg = to_bytes(np.asarray(background))
    d = np.abs(A - B)
    frac_gt2 = float(np.mean(d.max(axis=2) > 2))
    cov = float(np.mean(np.any(A != bg, axis=2) != np.any(B != bg, axis=2)))
    return frac_gt2, cov, int(d.max())


def assert_parity(scene: Scene):
    cpu = shadelab.render(scene, backend="cpu")
    glim = shadelab.render(scene, backend="gl")
    assert glim.dtype == np.float32 and glim.shape == cpu.shape == (scene.image.height, scene.image.width, 3)
    assert np.all(glim >= 0) and np.all(glim <= 1)
    frac, cov, mx = differences(cpu, glim, scene.image.background)
    assert frac <= MAX_FRAC_GT2 and cov <= MAX_COVERAGE_MISMATCH, (frac, cov, mx)
    return cpu, glim


# --------------------------------------------------------------------------- random scenes

def _rgb(rng, lo=0.0, hi=1.0):
    return tuple(float(x) for x in rng.uniform(lo, hi, 3))


def random_light(rng) -> Light:
    kind = rng.choice(["directional", "point", "spot"])
    pos = tuple(float(x) for x in rng.uniform(-3, 3, 3) + np.array([0, 0, 2.5]))
    att = (1.0, float(rng.uniform(0, 0.3)), float(rng.uniform(0, 0.1))) if rng.random() < 0.6 else (1.0, 0.0, 0.0)
    common = dict(ambient=_rgb(rng, 0, 0.3) if rng.random() < 0.5 else (0.0, 0.0, 0.0),
                  diffuse=_rgb(rng, 0.3, 1.0), specular=_rgb(rng, 0.3, 1.0), attenuation=att)
    if kind == "directional":
        return Light(type="directional", direction=tuple(float(x) for x in rng.normal(size=3) - [0, 0, 1]),
                     **common)
    if kind == "point":
        return Light(type="point", position=pos, **common)
    return Light(type="spot", position=pos, direction=tuple(float(x) for x in -np.array(pos)),
                 spot_cutoff=float(rng.uniform(15, 60)), spot_exponent=float(rng.choice([0, 2, 10])), **common)


def random_object(rng, i: int) -> Object:
    prim = ["sphere", "torus", "cube", "plane"][i % 4] if rng.random() < 0.5 else rng.choice(
        ["sphere", "torus", "cube", "plane"])
    params = {"sphere": {"rings": 10, "segments": 16}, "torus": {"rings": 12, "segments": 16},
              "cube": {}, "plane": {"segments": 3}}[prim]
    mat = Material(ambient=_rgb(rng, 0, 0.4), diffuse=_rgb(rng, 0.2, 0.9), specular=_rgb(rng, 0, 1),
                   shininess=float(rng.choice([0, 1, 8, 32, 100, 12.5])),
                   emission=_rgb(rng, 0, 0.1) if rng.random() < 0.3 else (0.0, 0.0, 0.0))
    return Object(primitive=prim, params=params, translate=tuple(float(x) for x in rng.uniform(-0.6, 0.6, 3)),
                  rotate=tuple(float(x) for x in rng.uniform(-180, 180, 3)),
                  scale=(float(rng.uniform(0.5, 0.9)),) * 3, material=mat)


def random_scene(seed: int, size=(96, 96)) -> Scene:
    rng = np.random.default_rng(seed)
    render = RenderSettings(
        shading=str(rng.choice(["flat", "gouraud", "phong"])), lighting=str(rng.choice(["phong", "blinn-phong"])),
        viewer=str(rng.choice(["local", "infinite"])), space=str(rng.choice(["object", "world", "eye", "tangent"])),
        flat_normal=str(rng.choice(["face", "provoking"])), global_ambient=_rgb(rng, 0, 0.2),
        attenuate_ambient=bool(rng.random() < 0.5), blinn_exponent=str(rng.choice(["same", "matched"])),
        two_sided=bool(rng.random() < 0.5), cull=str(rng.choice(["none", "back", "front"], p=[0.6, 0.3, 0.1])))
    ortho = rng.random() < 0.3
    cam = Camera(eye=tuple(float(x) for x in rng.normal(size=3) * 0.8 + [0, 0, 4]), target=(0, 0, 0),
                 projection="orthographic" if ortho else "perspective", height=3.0, fov_y=float(rng.uniform(35, 60)),
                 near=0.5, far=20.0)
    objects = [random_object(rng, i) for i in range(int(rng.integers(1, 3)))]
    lights = [random_light(rng) for _ in range(int(rng.integers(0, 4)))]
    image = ImageSettings(width=size[0], height=size[1], background=BACKGROUND, samples=int(rng.choice([1, 1, 2])))
    return Scene(objects=tuple(objects), lights=tuple(lights), camera=cam, image=image, render=render)


@pytest.mark.parametrize("seed", range(8))
def test_random_scene_parity(gl, seed):
    cpu, _ = assert_parity(random_scene(seed))
    assert np.any(np.any(to_bytes(cpu) != to_bytes(np.asarray(BACKGROUND)), axis=2))   # something drawn


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_modes_two_sided_cull_supersampled(gl, shading):
    """Every shading mode with two-sided lighting on an open surface seen from both sides, 2x2 samples."""
    objs = (Object(primitive="plane", params={"segments": 4}, rotate=(-60, 20, 0),
                   material=Material(specular=(0.5, 0.5, 0.5), shininess=16)),
            Object(primitive="torus", params={"rings": 10, "segments": 14}, rotate=(70, 0, 0), translate=(0, 0, 0.3)))
    lights = (Light(type="spot", position=(0.5, 2, 2), direction=(-0.5, -2, -2), spot_cutoff=35, spot_exponent=2,
                    attenuation=(1, 0.1, 0.02)),
              Light(type="point", position=(-1, -2, 1.5), ambient=(0.1, 0.1, 0.1)))
    for cull in ("none", "back"):
        sc = Scene(objects=objs, lights=lights, camera=Camera(eye=(0, 0.5, 3.5)),
                   image=ImageSettings(width=64, height=64, samples=2, background=BACKGROUND),
                   render=RenderSettings(shading=shading, two_sided=True, cull=cull, space="tangent"))
        assert_parity(sc)


# --------------------------------------------------------------------------- textures

@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    from PIL import Image
    d = tmp_path_factory.mktemp("maps")
    rng = np.random.default_rng(7)
    checker = np.kron((np.indices((4, 8)).sum(0) % 2)[..., None] * [200, 60, 30] + [30, 120, 60],
                      np.ones((4, 4, 1))).astype(np.uint8)
    Image.fromarray(checker, "RGB").save(d / "diffuse.png")
    # smooth random bumps as a tangent-space normal map
    h = rng.normal(size=(16, 16))
    gy, gx = np.gradient(np.kron(h, np.ones((2, 2))))
    n = np.stack([-gx, -gy, np.full_like(gx, 1.5)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    Image.fromarray(np.round((n + 1) / 2 * 255).astype(np.uint8), "RGB").save(d / "normal.png")
    return str(d / "diffuse.png"), str(d / "normal.png")


@pytest.mark.parametrize("shading,space,transfer", [("phong", "eye", "linear"), ("phong", "tangent", "srgb"),
                                                    ("gouraud", "world", "linear"), ("flat", "eye", "srgb")])
def test_textured_parity(gl, maps, shading, space, transfer):
    diffuse, normal = maps
    mat = Material(ambient=(0.3, 0.3, 0.3), diffuse=(0.9, 0.9, 0.9), specular=(0.6, 0.6, 0.6), shininess=24,
                   emission=(0.02, 0.0, 0.0), diffuse_map=diffuse, normal_map=normal)
    objs = (Object(primitive="sphere", params={"rings": 12, "segments": 20}, rotate=(20, 30, 0),
                   translate=(-0.5, 0, 0), scale=(0.8, 0.8, 0.8), material=mat),
            Object(primitive="plane", params={"segments": 2}, rotate=(-50, 0, 10), translate=(0.6, 0, -0.3),
                   material=mat))
    lights = (Light(type="point", position=(1, 1.5, 2.5), attenuation=(1, 0.05, 0.0)),
              Light(type="directional", direction=(0.3, -0.2, -1), diffuse=(0.4, 0.4, 0.5)))
    sc = Scene(objects=objs, lights=lights, camera=Camera(eye=(0, 0.3, 3.2)),
               image=ImageSettings(width=96, height=96, background=BACKGROUND, transfer=transfer),
               render=RenderSettings(shading=shading, space=space, global_ambient=(0.05, 0.05, 0.05)))
    cpu, glim = assert_parity(sc)
    if shading == "phong":        # the normal map changes the image (so it really is sampled in GLSL)
        plain = Scene(objects=tuple(Object(primitive=o.primitive, params=o.params, rotate=o.rotate,
                                           translate=o.translate, scale=o.scale,
                                           material=Material(ambient=mat.ambient, diffuse=mat.diffuse,
                                                             specular=mat.specular, shininess=mat.shininess,
                                                             emission=mat.emission, diffuse_map=diffuse))
                                    for o in objs), lights=lights, camera=sc.camera, image=sc.image,
                      render=sc.render)
        assert differences(shadelab.render(plain, backend="gl"), glim)[0] > 0.05


def _both_sides_scene(diffuse, normal, **render) -> Scene:
    """Two open planes, one showing its front and one its back, and a torus; textured when diffuse is given."""
    mat = Material(ambient=(0.3, 0.25, 0.2), diffuse=(0.9, 0.8, 0.7), specular=(0.6, 0.6, 0.6), shininess=20,
                   emission=(0.03, 0.0, 0.01), diffuse_map=diffuse, normal_map=normal)
    objs = (Object(primitive="plane", params={"segments": 3}, rotate=(-55, 25, 0), translate=(-0.7, 0.3, 0),
                   scale=(0.7, 0.7, 0.7), material=mat),
            Object(primitive="plane", params={"segments": 3}, rotate=(125, -20, 0), translate=(0.7, 0.3, 0),
                   scale=(0.7, 0.7, 0.7), material=mat),
            Object(primitive="torus", params={"rings": 10, "segments": 14}, rotate=(60, 10, 0),
                   translate=(0, -0.6, 0.2), scale=(0.6, 0.6, 0.6), material=mat))
    lights = (Light(type="spot", position=(0.5, 2, 2.5), direction=(-0.5, -2, -2.5), spot_cutoff=50,
                    spot_exponent=2, attenuation=(1, 0.1, 0.02), ambient=(0.05, 0.05, 0.05)),
              Light(type="point", position=(0.5, -0.5, -2.5), diffuse=(0.7, 0.8, 1.0)),     # lights the backs
              Light(type="directional", direction=(0.3, -0.2, -1), diffuse=(0.4, 0.4, 0.5)))
    return Scene(objects=objs, lights=lights, camera=Camera(eye=(0, 0.3, 3.4)),
                 image=ImageSettings(width=96, height=96, background=BACKGROUND, transfer="srgb"),
                 render=RenderSettings(global_ambient=(0.05, 0.05, 0.05), **render))


@pytest.mark.parametrize("textured", [True, False], ids=["textured", "plain"])
@pytest.mark.parametrize("render", [
    dict(shading="flat", flat_normal="face", space="eye"),
    dict(shading="flat", flat_normal="face", space="tangent", lighting="phong", viewer="infinite"),
    dict(shading="flat", flat_normal="provoking", space="world"),
    dict(shading="flat", flat_normal="provoking", space="tangent", attenuate_ambient=True),
    dict(shading="gouraud", space="tangent"),
    dict(shading="gouraud", space="object", lighting="phong", viewer="infinite", attenuate_ambient=True),
], ids=["flat-face-eye", "flat-face-tangent", "flat-provoking-world", "flat-provoking-tangent",
        "gouraud-tangent", "gouraud-object"])
def test_flat_gouraud_two_sided_parity(gl, maps, render, textured):
    """Flat (face and provoking) and Gouraud, lit in GLSL, against the CPU: two-sided, every space, maps."""
    diffuse, normal = maps if textured else (None, None)
    sc = _both_sides_scene(diffuse, normal, two_sided=True, **render)
    cpu, glim = assert_parity(sc)
    one_sided = shadelab.render(_both_sides_scene(diffuse, normal, two_sided=False, **render), backend="gl")
    assert differences(one_sided, glim)[0] > 0.02          # the back faces really are lit from behind
    if textured:                                             # and the diffuse map really is applied
        untextured = shadelab.render(_both_sides_scene(None, None, two_sided=True, **render), backend="gl")
        assert differences(untextured, glim)[0] > 0.05


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_gl_lights_nothing_on_the_cpu(gl, maps, monkeypatch, shading):
    """With backend = "gl" no lighting or pixel kernel of kernels.py runs: every evaluation is in GLSL
    (the CPU's vertex stage and resolve are shared)."""
    from shadelab import kernels as K

    def forbidden(*args, **kwargs):
        raise AssertionError("a CPU lighting kernel ran for the GL backend")

    for name in ("shade_points", "light_points", "color_samples", "render_tiles", "shade_fragments",
                 "raster_fragments"):
        monkeypatch.setattr(K, name, forbidden)
    sc = _both_sides_scene(*maps, shading=shading, two_sided=True, space="tangent")
    img = shadelab.render(sc, backend="gl")
    assert np.any(np.any(to_bytes(img) != to_bytes(np.asarray(BACKGROUND)), axis=2))


def test_texel_centres_exact(gl, tmp_path):
    """A 4x4 texture on an ortho quad, ambient only: every pixel is the bilinear blend the CPU computes."""
    from PIL import Image
    Image.fromarray(np.arange(48, dtype=np.uint8).reshape(4, 4, 3) * 5, "RGB").save(tmp_path / "t.png")
    sys.path.insert(0, os.path.dirname(__file__))
    from helpers import ortho_front, quad_mesh
    mat = Material(ambient=(1, 1, 1), diffuse=(0, 0, 0), diffuse_map=str(tmp_path / "t.png"))
    sc = Scene(objects=(Object(mesh=quad_mesh(2.0, 1), material=mat),), lights=(), camera=ortho_front(),
               image=ImageSettings(width=64, height=64),
               render=RenderSettings(shading="phong", global_ambient=(1, 1, 1)))
    cpu = shadelab.render(sc, backend="cpu")
    glim = shadelab.render(sc, backend="gl")
    assert np.abs(cpu.astype(np.float64) - glim).max() < 1e-5


# --------------------------------------------------------------------------- window positions

@pytest.mark.parametrize("size", [(64, 64), (97, 33), (1024, 768)])
def test_window_clip_lands_on_the_contracts_grid(size):
    """What GL makes of window_clip's float32 positions (divide by w, the viewport transform, its 1/256
    snapping, all in float32) is the contract's snapped screen position, y down; GL's window y is the
    image's row."""
    from shadelab.gl.backend import guard_viewport, window_clip
    W, H = size
    rng = np.random.default_rng(W)
    w = rng.uniform(0.2, 30.0, 20000)
    ndc = rng.uniform(-1.3, 1.3, (20000, 2))
    clip = np.stack([ndc[:, 0] * w, ndc[:, 1] * w, rng.uniform(-1, 1, 20000) * w, w], 1)
    vp = guard_viewport(W, H, (16384, 16384))
    x0, y0, vw, vh = vp
    assert vw == vh == 16384 and x0 == -((16384 - W) // 2) and y0 == -((16384 - H) // 2)
    out = window_clip(clip, W, H, vp).astype(np.float32)
    f = np.float32
    gx = (out[:, 0] / out[:, 3] + f(1)) * f(vw / 2) + f(x0)
    gy = (out[:, 1] / out[:, 3] + f(1)) * f(vh / 2) + f(y0)
    X = np.floor((ndc[:, 0] + 1) * 0.5 * W * 256 + 0.5)
    Y = np.floor((1 - ndc[:, 1]) * 0.5 * H * 256 + 0.5)
    assert np.array_equal(np.round(gx.astype(np.float64) * 256), X)
    assert np.array_equal(np.round(gy.astype(np.float64) * 256), Y)
    assert np.abs(gx * 256 - X).max() < 0.1 and np.abs(gy * 256 - Y).max() < 0.1
    assert np.array_equal(out[:, 2:], clip[:, 2:].astype(np.float32))     # depth and w untouched


def test_raster_beyond_the_framebuffer_limit_is_a_clear_error(gl, tmp_path):
    from shadelab import cli
    ctx, _ = gl.get_context()
    limit = min(int(ctx.info["GL_MAX_RENDERBUFFER_SIZE"]), int(ctx.info["GL_MAX_VIEWPORT_DIMS"][1]))
    p = tmp_path / "tall.toml"
    p.write_text(f'[image]\nwidth = 4\nheight = {limit // 2 + 1}\nsamples = 2\n[[objects]]\nprimitive = "cube"\n')
    with pytest.raises(ShadelabError, match=rf"tall.toml: image.height: .* = {2 * (limit // 2 + 1)} pixels, more than"):
        shadelab.render(str(p), backend="gl")
    out = tmp_path / "o.png"
    assert cli.main(["render", str(p), "-o", str(out), "--backend", "gl"]) == 2 and not out.exists()


def test_guard_viewport_falls_back_to_the_raster():
    from shadelab.gl.backend import guard_viewport
    assert guard_viewport(20000, 100, (16384, 16384)) == (0, -((16384 - 100) // 2), 20000, 16384)
    assert guard_viewport(100, 50, (10000, 9000)) == (-((8192 - 100) // 2), -((8192 - 50) // 2), 8192, 8192)


# --------------------------------------------------------------------------- GLSL assembly

def test_chunks_mirror_python_functions():
    from shadelab.gl import program
    names = set(program.chunk_names())
    for fn in ("power", "attenuation", "spot_factor", "lambert", "phong_spec", "blinn_phong_spec", "incident",
               "light_terms", "view_vector", "normalize3", "shade_point", "shade_surface", "sample_texture",
               "tangent_frame", "texel_factor"):
        assert fn in names
        assert f" {fn}(" in program.load_chunk(fn)        # the chunk defines the function of its name


def test_include_resolver():
    from shadelab.gl import program
    src = program.assemble("shade_point", {"N_LIGHTS": 2})
    assert src.startswith("#version 330 core\n#define N_LIGHTS 2\n")
    assert "#include" not in src.replace("// ", "")
    assert src.count("float power(") == 1                       # included by three chunks, emitted once
    with pytest.raises(program.ChunkError, match="no_such_chunk"):
        program.resolve_includes("no_such_chunk")


def test_programs_compiled_once_per_key(gl):
    from shadelab.gl.program import SHADING_PHONG, ShadingKey
    ctx, cache = gl.get_context()
    key = ShadingKey(shading=SHADING_PHONG, n_lights=3, tangent_space=True, normal_maps=True)
    assert cache.get(key) is cache.get(ShadingKey(shading=SHADING_PHONG, n_lights=3, tangent_space=True,
                                                  normal_maps=True))
    assert gl.get_context()[0] is ctx


# --------------------------------------------------------------------------- no context

def _scene_file(tmp_path) -> str:
    p = tmp_path / "s.toml"
    p.write_text('[image]\nwidth = 16\nheight = 16\n[[objects]]\nprimitive = "cube"\n'
                 '[[lights]]\ntype = "point"\nposition = [2, 2, 2]\n')
    return str(p)


def test_no_context_is_a_clear_error(monkeypatch, tmp_path):
    from shadelab import cli
    from shadelab.gl import backend

    def fail():
        raise Exception("eglGetDisplay failed")       # what glcontext raises without EGL

    monkeypatch.setattr(backend, "_state", {})
    monkeypatch.setattr(backend, "_create_context", fail)
    with pytest.raises(ShadelabError) as e:
        shadelab.render(_scene_file(tmp_path), backend="gl")
    msg = str(e.value)
    assert "\n" not in msg and "no OpenGL context" in msg and "eglGetDisplay failed" in msg
    assert "apt-get install libegl1" in msg and "shadelab[gl]" in msg
    out = tmp_path / "o.png"
    assert cli.main(["render", _scene_file(tmp_path), "-o", str(out), "--backend", "gl"]) == 2
    assert not out.exists()


def test_no_moderngl_is_a_clear_error(monkeypatch, tmp_path):
    from shadelab.gl import backend
    monkeypatch.setattr(backend, "_state", {})
    monkeypatch.setitem(sys.modules, "moderngl", None)       # import moderngl -> ImportError
    with pytest.raises(ShadelabError, match=r"no OpenGL context.*pip install 'shadelab\[gl\]'"):
        shadelab.render(_scene_file(tmp_path), backend="gl")


def test_cpu_backend_never_imports_moderngl(tmp_path):
    code = ("import sys, shadelab; shadelab.render(sys.argv[1], backend='cpu'); "
            "bad = [m for m in sys.modules if m.startswith(('moderngl', 'glcontext', 'shadelab.gl'))]; "
            "assert not bad, bad")
    r = subprocess.run([sys.executable, "-c", code, _scene_file(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


# --------------------------------------------------------------------------- the resident scene

def test_changed_scene_never_shows_a_stale_image(gl, maps):
    """Render A, then a modified copy B (camera, a light, a material, shading), then A again: every
    frame matches the CPU, so data kept on the GPU for A is never shown for B or vice versa."""
    import dataclasses
    from shadelab.mesh import primitive
    mesh = primitive("sphere", {"rings": 12, "segments": 20})
    mat = Material(diffuse=(0.8, 0.3, 0.2), specular=(0.5, 0.5, 0.5), shininess=20)
    a = Scene(objects=(Object(mesh=mesh, material=mat),
                       Object(primitive="cube", translate=(0.9, 0.0, -0.5), scale=(0.4, 0.4, 0.4))),
              lights=(Light(type="point", position=(1, 1.5, 2.5)),),
              camera=Camera(eye=(0, 0.3, 3.2)), image=ImageSettings(width=80, height=64, background=BACKGROUND),
              render=RenderSettings(shading="phong"))
    b_light = dataclasses.replace(a, lights=(Light(type="point", position=(-1.5, 0.5, 2.0), diffuse=(0.3, 0.9, 0.4)),))
    b_mat = dataclasses.replace(a, objects=(Object(mesh=mesh, material=dataclasses.replace(mat, diffuse=(0.1, 0.2, 0.9))),
                                            a.objects[1]))
    b_cam = dataclasses.replace(a, camera=Camera(eye=(0.8, 0.0, 3.0)))
    b_mesh = dataclasses.replace(a, objects=(Object(mesh=primitive("torus", {"rings": 10, "segments": 14}),
                                                    material=mat), a.objects[1]))
    b_tex = dataclasses.replace(a, objects=(Object(mesh=mesh, material=dataclasses.replace(mat, diffuse_map=maps[0])),
                                            a.objects[1]))
    b_flat = dataclasses.replace(a, render=RenderSettings(shading="flat"))
    b_size = dataclasses.replace(a, image=ImageSettings(width=48, height=48, samples=2, background=BACKGROUND))
    a_img = None
    for b in (b_light, b_mat, b_cam, b_mesh, b_tex, b_flat, b_size):
        first, _ = assert_parity(a)
        _, b_img = assert_parity(b)
        again = shadelab.render(a, backend="gl")
        assert differences(first, again)[0] <= MAX_FRAC_GT2
        if b_img.shape == again.shape:
            assert differences(b_img, again)[0] > 0.001                # B really differs from A
        a_img = again if a_img is None else a_img
        assert np.array_equal(a_img, again)                             # A is the same image every time


def test_changed_texture_file_is_reread(gl, tmp_path):
    """A map file rewritten between two frames of an equal Scene: the second frame shows the new map."""
    from PIL import Image
    path = tmp_path / "m.png"
    Image.fromarray(np.full((4, 4, 3), 250, np.uint8), "RGB").save(path)
    sc = Scene(objects=(Object(primitive="plane", params={"segments": 2}, rotate=(70, 0, 0),
                               material=Material(diffuse_map=str(path))),),
               lights=(Light(type="directional", direction=(0, -0.3, -1)),), camera=Camera(eye=(0, 0, 3)),
               image=ImageSettings(width=48, height=48, background=BACKGROUND))
    _, bright = assert_parity(sc)
    st = os.stat(path)
    Image.fromarray(np.full((4, 4, 3), 20, np.uint8), "RGB").save(path)
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))         # a new mtime even on coarse clocks
    _, dark = assert_parity(sc)
    assert differences(bright, dark)[0] > 0.05
