"""Fidelity to the contract, on both backends, in three kinds of scene the OpenGL path once got wrong:

1. mosaics: watertight meshes of small triangles with every vertex on a pixel centre, so many pixel
   centres lie exactly on shared edges (the top-left rule in the image's orientation, row 0 at the top,
   decides them), including triangles that run past the image's edges;
2. repeating diffuse maps of odd sizes sampled near their texel centres, with texture coordinates far
   from 0 and negative (repeat and bilinear filter as the contract's formula says);
3. normal-mapped planes with mirrored and rotated texture coordinates (handedness w = -1, T not along
   the mesh's edges), and meshes whose given tangents have a different w at every vertex (w is the
   triangle's first vertex's).

Each scene is generated here and each image is checked against the contract evaluated in NumPy
(contract_numpy.py), then the two backends against each other.  GL cases skip where no OpenGL
context can be made.
"""
from __future__ import annotations

import numpy as np
import pytest

import shadelab
from shadelab import ImageSettings, Light, Material, Mesh, Object, RenderSettings, Scene

from contract_numpy import (BACKENDS, bilinear_repeat, fraction_off, id_colour, normalize, on_edges, owner_counts,
                            owners, pixel_camera, plane_mesh, require_backend, srgb_decode, to_bytes, unit_camera,
                            unit_pixel_centres)

_renders: dict = {}


def render(key, scene: Scene, backend: str) -> np.ndarray:
    """shadelab.render(scene, backend=...) once per (key, backend) in this module."""
    if (key, backend) not in _renders:
        img = shadelab.render(scene, backend=backend)
        assert img.dtype == np.float32 and img.shape == (scene.image.height, scene.image.width, 3)
        _renders[key, backend] = img
    return _renders[key, backend]


# ============================================================================ 1. mosaics

def mosaic(seed: int, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """A watertight triangulation covering the image and a margin around it: (screen (V, 2) vertices,
    all on pixel centres; faces (F, 3), counter-clockwise as the camera sees them).

    A grid with random column / row spacings of 4-7 pixels, each vertex moved by up to a pixel; each cell
    is split along a random diagonal, or (one in three) into a fan of four around its middle pixel
    centre, so the edges take many slopes through pixel centres."""
    rng = np.random.default_rng(seed)

    def ticks(n):
        t = [-int(rng.integers(3, 8))]
        while t[-1] < n + 3:
            t.append(t[-1] + int(rng.integers(4, 8)))
        return np.array(t)

    xs, ys = ticks(width), ticks(height)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.stack([gx, gy], -1) + rng.integers(-1, 2, size=gx.shape + (2,))
    pts = [tuple(p) for p in grid.reshape(-1, 2)]
    nc = len(xs)
    faces = []
    for r in range(len(ys) - 1):
        for c in range(nc - 1):
            a, b, d, e = r * nc + c, r * nc + c + 1, (r + 1) * nc + c + 1, (r + 1) * nc + c
            choice = rng.integers(3)
            if choice == 0:
                faces += [[a, b, d], [a, d, e]]
            elif choice == 1:
                faces += [[a, b, e], [b, d, e]]
            else:
                m = np.round(np.mean([pts[a], pts[b], pts[d], pts[e]], axis=0)).astype(int)
                pts.append(tuple(m))
                k = len(pts) - 1
                faces += [[a, b, k], [b, d, k], [d, e, k], [e, a, k]]
    screen = np.array(pts, np.float64) + 0.5                   # pixel centres
    faces = np.array(faces)
    p = screen[faces]
    # y-down screen: counter-clockwise as the camera sees it = negative cross product here
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    faces[cross > 0] = faces[cross > 0][:, [0, 2, 1]]
    return screen, faces[cross != 0]


def mosaic_scene(screen, faces, width, height, samples=1) -> Scene:
    """Each face emits its own id_colour (flat shading, no lights): the image is the coverage."""
    world = np.stack([screen[:, 0], height - screen[:, 1], np.zeros(len(screen))], 1)
    mats = tuple(Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), emission=tuple(c))
                 for c in id_colour(np.arange(len(faces))))
    mesh = Mesh(world, faces, np.tile([0.0, 0.0, 1.0], (len(world), 1)),
                face_material=np.arange(len(faces), dtype=np.int32), materials=mats)
    return Scene(objects=(Object(mesh=mesh),), lights=(), camera=pixel_camera(width, height),
                 image=ImageSettings(width=width, height=height, samples=samples),
                 render=RenderSettings(shading="flat"))


MOSAICS = [(1, 72, 56, 1), (2, 64, 64, 1), (3, 96, 80, 1), (4, 48, 40, 2)]


def _mosaic_case(seed, width, height, samples):
    screen, faces = mosaic(seed, width, height)
    sc = mosaic_scene(screen, faces, width, height, samples)
    s = samples
    counts = owner_counts(screen * s, faces, width * s, height * s)
    ids = owners(screen * s, faces, width * s, height * s)
    colour = id_colour(ids).reshape(height, s, width, s, 3).mean(axis=(1, 3))
    return sc, counts, ids, to_bytes(colour)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("seed,width,height,samples", MOSAICS)
def test_mosaic_coverage_is_the_contracts(backend, seed, width, height, samples):
    """Every pixel of the image is the colour of the one triangle the top-left rule gives it."""
    require_backend(backend)
    sc, counts, ids, expected = _mosaic_case(seed, width, height, samples)
    assert np.all(counts == 1)                  # the mosaic is watertight: one owner per sample
    screen, faces = mosaic(seed, width, height)
    assert np.all(np.mod(screen, 1.0) == 0.5)                  # every vertex sits on a pixel centre
    assert on_edges(screen * samples, faces, width * samples, height * samples).mean() > 0.03  # ties matter
    got = to_bytes(render(("mosaic", seed, width, height, samples), sc, backend))
    wrong = np.any(got != expected, axis=-1)
    assert not wrong.any(), f"{wrong.mean():.2%} of the pixels, first at (x, y) = {np.argwhere(wrong)[0][::-1]}"


@pytest.mark.parametrize("seed,width,height,samples", MOSAICS)
def test_mosaic_backends_identical(seed, width, height, samples):
    require_backend("gl")
    sc = _mosaic_case(seed, width, height, samples)[0]
    cpu = to_bytes(render(("mosaic", seed, width, height, samples), sc, "cpu"))
    gl = to_bytes(render(("mosaic", seed, width, height, samples), sc, "gl"))
    assert np.array_equal(cpu, gl)


# ============================================================================ 2. repeating diffuse maps

def texels_png(path, width, height, seed) -> np.ndarray:
    """A random RGB map written to path; returns its bytes / 255, (height, width, 3)."""
    from PIL import Image
    data = np.random.default_rng(seed).integers(0, 256, size=(height, width, 3), dtype=np.uint8)
    Image.fromarray(data, "RGB").save(path)
    return data / 255.0


# (map width, height, transfer, uv = offset + A @ (x, y), shading), several repeats across a 60 x 60 image.
# gouraud-srgb-far: pixel centres fall 1e-7 texel past texel centres and quarters between them
# (u W - 0.5 = whole + k / 4 + 5e-7), 730 repeats from 0
REPEATS = {
    "gouraud-srgb-far": (5, 3, "srgb", ((-3657 + 7.875) / 5 + 1e-7, 389.25 + 1e-6), ((1.5, 0.0), (0.0, 2.7)),
                         "gouraud"),
    "phong-srgb-negative": (7, 5, "srgb", (-3.3, -2.7), ((0.0, -5.25), (4.375, 0.0)), "phong"),
    "gouraud-linear-sheared": (3, 4, "linear", (1201.0 + 1 / 6, -977.5), ((3.0, 1.5), (-1.0, 4.0)), "gouraud"),
    "flat-srgb-far": (6, 7, "srgb", (-64.2, 512.9), ((2.5, -0.75), (1.0, 3.5)), "flat"),
}


def _repeat_case(name, tmp_path_factory):
    tw, th, transfer, offset, A, shading = REPEATS[name]
    folder = tmp_path_factory.mktemp(f"repeat-{name}")
    texels = texels_png(folder / "map.png", tw, th, seed=len(name))
    A, offset = np.array(A), np.array(offset)

    def uv_of(xy):
        return offset + xy @ A.T

    mesh = plane_mesh(3, 2.4, uv_of)
    mat = Material(ambient=(1, 1, 1), diffuse=(0, 0, 0), diffuse_map=str(folder / "map.png"))
    W = H = 60
    sc = Scene(objects=(Object(mesh=mesh, material=mat),), lights=(), camera=unit_camera(),
               image=ImageSettings(width=W, height=H, transfer=transfer),
               render=RenderSettings(shading=shading, global_ambient=(1, 1, 1)))
    decoded = srgb_decode(texels) if transfer == "srgb" else texels
    if shading == "flat":            # the texel at each face's centroid uv, over the pixels it owns
        screen = np.stack([(mesh.positions[:, 0] + 1) / 2 * W, (1 - mesh.positions[:, 1]) / 2 * H], 1)
        ids = owners(screen, mesh.faces, W, H)
        centroid_uv = mesh.uvs[mesh.faces].mean(axis=1)
        expected = bilinear_repeat(decoded, centroid_uv[:, 0], centroid_uv[:, 1])[ids]
    else:                            # ambient only: the filtered texel at the pixel's uv
        X, Y = unit_pixel_centres(W, H)
        uv = uv_of(np.stack([X, Y], -1))
        expected = bilinear_repeat(decoded, uv[..., 0], uv[..., 1])
    return sc, expected, transfer


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", sorted(REPEATS))
def test_repeating_map_is_the_contracts_sample(backend, name, tmp_path_factory):
    require_backend(backend)
    sc, expected, transfer = _repeat_case(name, tmp_path_factory)
    img = render(("repeat", name), sc, backend)
    err = np.abs(img - expected).max()
    assert err < 2e-4, (err, np.mean(np.abs(img - expected).max(-1) > 1e-3))
    assert fraction_off(to_bytes(img, transfer), to_bytes(expected, transfer), 1) == 0.0


@pytest.mark.parametrize("name", sorted(REPEATS))
def test_repeating_map_backends_agree(name, tmp_path_factory):
    require_backend("gl")
    sc, _, transfer = _repeat_case(name, tmp_path_factory)
    cpu, gl = (to_bytes(render(("repeat", name), sc, b), transfer) for b in BACKENDS)
    assert np.abs(cpu - gl).max() <= 1


# ============================================================================ 3. normal maps, handedness

def bricks_png(path, width=10, height=6) -> np.ndarray:
    """A tangent-space normal map of bricks (grooves tilted along x and y, a slope across each brick,
    so that flipping B changes the image): writes path, returns bytes / 255 (height, width, 3)."""
    from PIL import Image
    n = np.zeros((height, width, 3))
    for j in range(height):
        for i in range(width):
            shift = 3 * (j // 3)
            if j % 3 == 0:
                n[j, i] = (0.1, 0.7, 0.7)                      # groove above: tilted up the v axis
            elif (i + shift) % 5 == 0:
                n[j, i] = (-0.7, -0.2, 0.7)                    # groove at the left: tilted along -u
            else:
                n[j, i] = (0.25 * ((i + shift) % 5 - 2), -0.3, 0.9)
    n = normalize(n)
    data = np.round((n + 1) / 2 * 255).astype(np.uint8)
    Image.fromarray(data, "RGB").save(path)
    return data / 255.0


def _rot(deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s], [s, c]])


# uv = A @ (x, y) + offset in object space, A = scale @ rotation [@ mirror of v];
# (uv rotation (degrees), mirrored v, object rotation about z (degrees), space, given tangents)
NORMAL_MAPS = {
    "mirrored-rot270-eye": (270, True, 0, "eye", False),
    "mirrored-rot270-tangent": (270, True, 0, "tangent", False),
    "mirrored-rot250-turned-eye": (250, True, 20, "eye", False),
    "mirrored-rot250-turned-tangent": (250, True, 20, "tangent", False),
    "rot35-eye": (35, False, -15, "eye", False),
    "given-w-per-vertex-eye": (110, True, 10, "eye", True),
    "given-w-per-vertex-tangent": (110, True, 10, "tangent", True),
}
LIGHT_DIRS = ((-0.6, -0.5, -0.6), (0.7, 0.1, -0.7))         # directional lights, world space
LIGHT_RGB = ((0.9, 0.8, 0.7), (0.2, 0.4, 0.6))


def _normal_map_case(name, tmp_path_factory):
    uv_rot, mirrored, turn, space, given = NORMAL_MAPS[name]
    folder = tmp_path_factory.mktemp(f"nmap-{name}")
    texels = bricks_png(folder / "bricks.png")
    A = 1.6 * _rot(uv_rot) @ (np.diag([1.0, -1.0]) if mirrored else np.eye(2))
    offset = np.array([0.37, -0.81])

    def uv_of(xy):
        return offset + xy @ A.T

    mesh = plane_mesh(4, 3.0, uv_of)      # unturned: vertices on whole pixels (-16, 8, 32, ...)
    rng = np.random.default_rng(len(name))
    t_dir = np.array([np.cos(np.radians(35)), np.sin(np.radians(35)), 0.0])
    if given:           # the same T everywhere, a random handedness at each vertex
        w = rng.choice([-1.0, 1.0], len(mesh.positions))
        mesh = Mesh(mesh.positions, mesh.faces, mesh.normals, mesh.uvs,
                    tangents=np.concatenate([np.tile(t_dir, (len(w), 1)), w[:, None]], 1))
    mat = Material(ambient=(0, 0, 0), diffuse=(0.9, 0.9, 0.9), specular=(0, 0, 0),
                   normal_map=str(folder / "bricks.png"))
    lights = tuple(Light(type="directional", direction=d, diffuse=c, specular=(0, 0, 0))
                   for d, c in zip(LIGHT_DIRS, LIGHT_RGB))
    W = H = 64
    sc = Scene(objects=(Object(mesh=mesh, material=mat, rotate=(0, 0, turn)),), lights=lights,
               camera=unit_camera(), image=ImageSettings(width=W, height=H),
               render=RenderSettings(shading="phong", space=space, viewer="infinite"))
    # the contract, in object space (the plane turns about z only, so it stays in z = 0)
    X, Y = unit_pixel_centres(W, H)
    turn_m = _rot(turn)
    xy_obj = np.stack([X, Y], -1) @ turn_m                     # = turn_m.T @ (x, y) per pixel
    uv = uv_of(xy_obj)
    nt = normalize(2.0 * bilinear_repeat(texels, uv[..., 0], uv[..., 1]) - 1.0)
    n = np.array([0.0, 0.0, 1.0])
    if given:
        T = t_dir
        screen = np.stack([(mesh.positions[:, :2] @ turn_m.T)[:, 0] + 1, 1 - (mesh.positions[:, :2] @ turn_m.T)[:, 1]],
                          1) * np.array([W, H]) / 2
        ids = owners(screen, mesh.faces, W, H)
        assert np.all(ids >= 0)
        hand = w[mesh.faces[ids, 0]][..., None]               # the first vertex's w
    else:               # generated tangents of an affine uv map: T along dP/du, B_f along dP/dv
        dp = np.linalg.inv(A)                                  # columns: dP/du, dP/dv (object x, y)
        T = normalize(np.array([dp[0, 0], dp[1, 0], 0.0]))
        B_f = np.array([dp[0, 1], dp[1, 1], 0.0])
        hand = 1.0 if np.dot(np.cross(n, T), B_f) >= 0 else -1.0
        assert hand == (-1.0 if mirrored else 1.0)
    B = hand * np.cross(n, T)
    sn = normalize(nt[..., :1] * T + nt[..., 1:2] * B + nt[..., 2:] * n)
    sn = np.concatenate([sn[..., :2] @ turn_m.T, sn[..., 2:]], -1)     # object -> world (eye: a translation)
    expected = np.zeros((H, W, 3))
    for d, c in zip(LIGHT_DIRS, LIGHT_RGB):
        l_dir = -normalize(np.array(d))
        expected += 0.9 * np.array(c) * np.maximum(sn @ l_dir, 0.0)[..., None]
    # the same scene with w flipped must differ where it matters (so the test can tell)
    B_wrong = -B
    sn_wrong = normalize(nt[..., :1] * T + nt[..., 1:2] * B_wrong + nt[..., 2:] * n)
    assert np.mean(np.abs(sn_wrong - normalize(nt[..., :1] * T + nt[..., 1:2] * B + nt[..., 2:] * n)).max(-1)
                   > 0.1) > 0.3
    return sc, expected


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name", sorted(NORMAL_MAPS))
def test_normal_map_frame_is_the_contracts(backend, name, tmp_path_factory):
    require_backend(backend)
    sc, expected = _normal_map_case(name, tmp_path_factory)
    img = render(("nmap", name), sc, backend)
    err = np.abs(img - expected).max(-1)
    assert err.max() < 2e-3, (err.max(), np.mean(err > 2e-3))
    assert fraction_off(to_bytes(img), to_bytes(expected), 1) == 0.0


@pytest.mark.parametrize("name", sorted(NORMAL_MAPS))
def test_normal_map_backends_agree(name, tmp_path_factory):
    require_backend("gl")
    sc, _ = _normal_map_case(name, tmp_path_factory)
    cpu, gl = (to_bytes(render(("nmap", name), sc, b)) for b in BACKENDS)
    assert np.abs(cpu - gl).max() <= 1
