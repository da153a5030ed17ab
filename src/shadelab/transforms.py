"""4x4 matrices acting on column vectors, named <to>_from_<from>.

world_from_object (model), view_from_world (look-at), clip_from_view (projection).
"""
from __future__ import annotations

import math

import numpy as np


def translate(t) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m


def scale(s) -> np.ndarray:
    return np.diag([s[0], s[1], s[2], 1.0])


def rotate_x(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rotate_y(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rotate_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def world_from_object(obj) -> np.ndarray:
    """The model matrix: ``matrix`` when given, else T * Rz * Ry * Rx * S."""
    if obj.matrix is not None:
        return np.array(obj.matrix, np.float64)
    rx, ry, rz = obj.rotate
    return translate(obj.translate) @ rotate_z(rz) @ rotate_y(ry) @ rotate_x(rx) @ scale(obj.scale)


def view_from_world(camera) -> np.ndarray:
    """gluLookAt: eye at the origin looking down -Z, up = +Y."""
    eye, target, up = (np.asarray(v, np.float64) for v in (camera.eye, camera.target, camera.up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = _cross(f, up)
    s /= np.linalg.norm(s)
    u = _cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def _cross(a, b) -> np.ndarray:
    """a x b of two 3-vectors (np.cross's arithmetic, without its overhead for one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def clip_from_view(camera, aspect: float) -> np.ndarray:
    """gluPerspective / glOrtho (symmetric, height = camera.height) for width / height = aspect."""
    n, f = camera.near, camera.far
    m = np.zeros((4, 4))
    if camera.projection == "perspective":
        t = 1.0 / math.tan(math.radians(camera.fov_y) / 2)
        m[0, 0], m[1, 1] = t / aspect, t
        m[2, 2], m[2, 3] = (f + n) / (n - f), 2 * f * n / (n - f)
        m[3, 2] = -1.0
    else:
        h = camera.height / 2
        m[0, 0], m[1, 1] = 1.0 / (h * aspect), 1.0 / h
        m[2, 2], m[2, 3] = -2.0 / (f - n), -(f + n) / (f - n)
        m[3, 3] = 1.0
    return m


def normal_matrix(m4: np.ndarray) -> np.ndarray:
    """The inverse transpose of the upper 3x3 (normals of a frame_from_object transform)."""
    a = m4[:3, :3]
    try:
        return np.linalg.inv(a).T
    except np.linalg.LinAlgError:
        return np.zeros((3, 3))


def apply_point(m4: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(N, 3) points -> (N, 3) through an affine 4x4."""
    return p @ m4[:3, :3].T + m4[:3, 3]


def world_from_frames(scene) -> list[np.ndarray]:
    """Per object, the (4, 4) matrix from its lighting frame (prepare's, by render.space; eye space
    for "tangent") to world space."""
    space = scene.render.space
    if space == "world":
        return [np.eye(4)] * len(scene.objects)
    if space == "object":
        return [world_from_object(obj) for obj in scene.objects]
    world_from_view = np.linalg.inv(view_from_world(scene.camera))
    return [world_from_view] * len(scene.objects)


def normals_to_world(scene, normal: np.ndarray, obj: np.ndarray) -> np.ndarray:
    """Normals (H, W, 3) in each sample's object's lighting frame -> unit world-space normals, float64
    (by the inverse transpose of world_from_frames; 0 stays 0); obj (H, W) the object (< 0: none)."""
    mats = world_from_frames(scene)
    n = normal.astype(np.float64)
    if not mats:
        return n
    if all(m is mats[0] for m in mats):
        w = n @ normal_matrix(mats[0]).T
    else:
        nm = np.stack([normal_matrix(m) for m in mats])
        w = np.einsum("hwij,hwj->hwi", nm[np.clip(obj, 0, len(mats) - 1)], n)
    length = np.linalg.norm(w, axis=2, keepdims=True)
    return np.divide(w, length, out=np.zeros_like(w), where=length > 0)
