"""The contract (../shared/spec/scene-format.md) evaluated in plain NumPy float64, written from the text of
the spec and sharing no code with shadelab, plus the backend fixture the fidelity tests share.

Frames: "screen" is the contract's image space, x right, y down, row 0 at the top, pixel (i, j) centred
at (i + 0.5, j + 0.5).  The orthographic helpers use the camera of ``pixel_camera`` (world x = screen x,
world y = H - screen y, so world units are pixels) or ``unit_camera`` (world [-1, 1]^2 fills the image).
"""
from __future__ import annotations

import numpy as np
import pytest

from shadelab import Camera, Mesh
from shadelab.errors import ShadelabError

SUBPIXEL = 256      # the contract's sub-pixel grid (conventions: vertices snapped to 1/256 pixel)
BACKENDS = ("cpu", "gl")


def require_backend(name: str) -> str:
    """name, or a pytest skip (with the reason) for "gl" where no OpenGL context can be made."""
    if name == "gl":
        from shadelab.gl import backend
        try:
            backend.get_context()
        except ShadelabError as e:
            pytest.skip(f"no OpenGL context here: {e}")
    return name


# ----------------------------------------------------------------------------- pixels and bytes

def srgb_encode(c):
    c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(np.maximum(c, 0.0031308), 1 / 2.4) - 0.055)


def srgb_decode(t):
    t = np.asarray(t, np.float64)
    return np.where(t <= 0.04045, t / 12.92, np.power((t + 0.055) / 1.055, 2.4))


def to_bytes(img, transfer: str = "linear") -> np.ndarray:
    """Linear (H, W, 3) -> the PNG's bytes (H, W, 3) int: clamp, transfer curve, round half up."""
    c = np.clip(np.asarray(img, np.float64), 0.0, 1.0)
    if transfer == "srgb":
        c = srgb_encode(c)
    return np.floor(c * 255.0 + 0.5).astype(np.int64)


def fraction_off(a_bytes: np.ndarray, b_bytes: np.ndarray, levels: int = 2) -> float:
    """Fraction of pixels with some channel more than `levels` apart (the conformance metric)."""
    return float(np.mean(np.abs(a_bytes - b_bytes).max(axis=-1) > levels))


# ----------------------------------------------------------------------------- cameras

def pixel_camera(width: int, height: int) -> Camera:
    """Orthographic, looking down -z at the plane z = 0: world (x, y) = screen (x, height - y)."""
    return Camera(eye=(width / 2, height / 2, 5.0), target=(width / 2, height / 2, 0.0), projection="orthographic",
                  height=float(height), near=1.0, far=10.0)


def unit_camera() -> Camera:
    """Orthographic, looking down -z from (0, 0, 3): world [-1, 1]^2 at z = 0 fills a square image."""
    return Camera(eye=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0), projection="orthographic", height=2.0,
                  near=0.5, far=10.0)


def unit_pixel_centres(width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) (H, W) of every pixel centre for unit_camera."""
    x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    y = 1.0 - (np.arange(height) + 0.5) / height * 2.0
    return np.meshgrid(x, y)


# ----------------------------------------------------------------------------- coverage

def owners(screen: np.ndarray, faces: np.ndarray, width: int, height: int) -> np.ndarray:
    """The contract's coverage: (H, W) int, the index of the first face (in order) whose triangle covers
    each pixel centre, -1 where none does; and, through ``owner_counts``, how many do.

    screen (V, 2): vertex positions in screen space (snapped here to 1/SUBPIXEL as the contract says).
    A centre exactly on an edge belongs to the triangle for which that edge is a top or left edge:
    with the triangle oriented positively in y-down screen space, edge a -> b is top-left when
    (a.y == b.y and b.x > a.x) or b.y < a.y.  Integer arithmetic (exact)."""
    return _coverage(screen, faces, width, height)[0]


def owner_counts(screen: np.ndarray, faces: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W): how many faces cover each pixel centre under the rule of ``owners``."""
    return _coverage(screen, faces, width, height)[1]


def on_edges(screen: np.ndarray, faces: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) bool: the pixel centre lies exactly on an edge of some (closed) triangle, where only the
    tie rule decides."""
    return _coverage(screen, faces, width, height)[2]


def _coverage(screen, faces, width, height):
    q = np.floor(np.asarray(screen, np.float64) * SUBPIXEL + 0.5).astype(np.int64)
    cy, cx = np.mgrid[0:height, 0:width]
    cx = cx * SUBPIXEL + SUBPIXEL // 2
    cy = cy * SUBPIXEL + SUBPIXEL // 2
    owner = np.full((height, width), -1, np.int64)
    count = np.zeros((height, width), np.int64)
    tie = np.zeros((height, width), bool)
    for f, (i0, i1, i2) in enumerate(np.asarray(faces)):
        a, b, c = q[i0], q[i1], q[i2]
        area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        if area == 0:
            continue
        if area < 0:
            b, c = c, b
        inside = np.ones((height, width), bool)
        closed = np.ones((height, width), bool)
        on_edge = np.zeros((height, width), bool)
        for p, r in ((a, b), (b, c), (c, a)):
            e = (r[0] - p[0]) * (cy - p[1]) - (r[1] - p[1]) * (cx - p[0])     # > 0 inside
            top_left = (p[1] == r[1] and r[0] > p[0]) or r[1] < p[1]
            inside &= (e > 0) | ((e == 0) & top_left)
            closed &= e >= 0
            on_edge |= e == 0
        count += inside
        tie |= closed & on_edge
        owner[(owner < 0) & inside] = f
    return owner, count, tie


def id_colour(ids: np.ndarray) -> np.ndarray:
    """A distinct colour per face id >= 0 (ids < 60 * 60), each channel a multiple of 4/255 (so the mean of
    2 x 2 of them is still a whole byte): (..., 3) float64."""
    ids = np.asarray(ids)
    return np.stack([4 * (ids % 60 + 1), 4 * (ids // 60 % 60 + 1), np.full(ids.shape, 252)], -1) / 255.0


# ----------------------------------------------------------------------------- textures

def bilinear_repeat(texels: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The contract's sample of texels (h, w, C) at (u, v) (any shape): texel column i, row j (row 0 =
    the image's top row) centred at u = (i + 0.5) / w, v = 1 - (j + 0.5) / h; bilinear between the four
    nearest centres, repeat-wrapped.  float64, (..., C)."""
    h, w = texels.shape[:2]
    x = np.asarray(u, np.float64) * w - 0.5
    y = (1.0 - np.asarray(v, np.float64)) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    ax, ay = (x - x0)[..., None], (y - y0)[..., None]
    i0, j0 = np.mod(x0, w).astype(np.int64), np.mod(y0, h).astype(np.int64)
    i1, j1 = (i0 + 1) % w, (j0 + 1) % h
    t = np.asarray(texels, np.float64)
    return ((1 - ax) * (1 - ay) * t[j0, i0] + ax * (1 - ay) * t[j0, i1]
            + (1 - ax) * ay * t[j1, i0] + ax * ay * t[j1, i1])


def normalize(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


# ----------------------------------------------------------------------------- meshes

def plane_mesh(cells: int, size: float, uv_of=None) -> Mesh:
    """A square of side `size` in z = 0 centred on the origin (object space), cells x cells quads, each
    split along its (-,-) -> (+,+) diagonal, counter-clockwise seen from +z, normals +z; uv_of maps
    positions (V, 2) -> uv (V, 2) (default: no uvs)."""
    s = np.linspace(-size / 2, size / 2, cells + 1)
    Y, X = np.meshgrid(s, s, indexing="ij")
    pos = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(cells), np.arange(cells), indexing="ij")
    a = (i * (cells + 1) + j).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + cells + 2], 1), np.stack([a, a + cells + 2, a + cells + 1], 1)])
    return Mesh(pos, faces, np.tile([0.0, 0.0, 1.0], (len(pos), 1)),
                uv_of(pos[:, :2]) if uv_of is not None else None)
