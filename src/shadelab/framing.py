"""Automatic framing: a camera that shows the objects' whole bounding box, for the image's aspect.

Used for a mesh file given alone and for a scene file with no ``[camera]`` table (``Scene.framed``),
and by ``--view``.  The rule (documented in docs/decisions.md):

- the box is the world-space axis-aligned bounding box of every object (each object's own box,
  transformed by its model matrix, boxed again);
- the camera is a perspective camera with fov_y = 45 degrees (the contract's default), up = +Y
  (-Z for the ``top`` view), looking at the box's centre from the direction VIEWS[name] (world
  space, from the target towards the eye; by default ``VIEW_FROM``: in front (+Z), a little to
  the right and above);
- its distance is the smallest one at which all 8 corners of the box project inside the image
  (horizontally with the image's width/height, so tall and wide images alike hold the whole box),
  times MARGIN;
- near and far enclose the box: near = half the nearest corner's depth, far = 1.5 x the farthest.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import ShadelabError
from .scene import Camera, Light

#: the default camera looks at the objects from this direction (world space, from the target): in front
#: (+Z, where OpenGL's default camera stands), a little to the right and above
VIEW_FROM = (0.35, 0.3, 1.0)
#: --view NAME: the direction the camera looks from (world space, from the target), and its up vector
VIEWS = {
    "front": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    "back": ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    "left": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "right": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "top": ((0.0, 1.0, 0.0), (0.0, 0.0, -1.0)),
    "iso": ((1.0, 1.0, 1.0), (0.0, 1.0, 0.0)),
    "default": (VIEW_FROM, (0.0, 1.0, 0.0)),
}
#: the box fills the image up to this factor (1.1: a 10 % margin around its widest projection)
MARGIN = 1.1
FOV_Y = 45.0


def box_corners(lo, hi) -> np.ndarray:
    """(8, 3) the corners of the box [lo, hi]."""
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], np.float64)


def _near_far(nearest: float, farthest: float) -> tuple[float, float]:
    """The framing rule for the depth range: half the nearest depth, 1.5 x the farthest."""
    near = max(nearest * 0.5, farthest * 1e-5)
    return near, max(farthest * 1.5, near * 2)


def frame_box(lo, hi, aspect: float = 1.0, view: str = "default", fov_y: float = FOV_Y) -> Camera:
    """A perspective camera that shows the whole world-space box [lo, hi] in a width/height = aspect image.

    lo, hi: (3,) world-space corners.  See the module docstring for the direction and distance.
    """
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    center = (lo + hi) / 2
    half_size = max(float(np.max(hi - lo)) / 2, 1e-6)
    d, up = (np.asarray(v, np.float64) for v in VIEWS[view])
    d = d / np.linalg.norm(d)
    right = np.cross(-d, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, -d)
    corners = box_corners(lo, hi) - center
    # corners in camera axes: x right, y up, z towards the eye (depth = dist - z)
    cx, cy, cz = corners @ right, corners @ true_up, corners @ d
    ty = math.tan(math.radians(fov_y) / 2)
    tx = ty * aspect
    dist = float(np.max(np.maximum(cz + np.abs(cx) / tx, cz + np.abs(cy) / ty)))
    dist = max(dist * MARGIN, float(np.max(cz)) + half_size * 0.05, half_size * 1e-3)
    eye = center + d * dist
    near, far = _near_far(dist - float(np.max(cz)), dist - float(np.min(cz)))
    return Camera(eye=tuple(float(x) for x in eye), target=tuple(float(x) for x in center),
                  up=tuple(float(x) for x in up), fov_y=fov_y, near=near, far=far)


def fit_depth(camera: Camera, lo, hi) -> Camera:
    """camera with near and far enclosing the box [lo, hi] by the framing rule (half the nearest corner's
    depth, 1.5 x the farthest); as it is when the box is wholly behind it."""
    import dataclasses
    from .transforms import apply_point, view_from_world
    corners = box_corners(lo, hi)
    depth = -apply_point(view_from_world(camera), corners)[:, 2]
    if not np.any(depth > 0):
        return camera
    near, far = _near_far(float(depth.min()), float(depth.max()))
    return dataclasses.replace(camera, near=near, far=far)


def object_box(obj, base_dir: str):
    """(lo, hi) world-space box of one object (its mesh's box through the model matrix), or None when the
    mesh has no vertices."""
    from .prepare import resolve_mesh
    from .transforms import apply_point, world_from_object
    mesh = resolve_mesh(obj, base_dir)
    if "box" not in mesh._cache:
        p = mesh.positions
        mesh._cache["box"] = (p.min(axis=0), p.max(axis=0)) if len(p) else None
    box = mesh._cache["box"]
    if box is None:
        return None
    lo, hi = box
    corners = box_corners(lo, hi)
    w = apply_point(world_from_object(obj), corners)
    return w.min(axis=0), w.max(axis=0)


def scene_box(objects, base_dir: str):
    """(lo, hi) world-space box of all the objects, or None when there are none."""
    boxes = []
    for i, o in enumerate(objects):
        try:
            b = object_box(o, base_dir)
        except ShadelabError as e:
            if e.file is not None:
                raise
            raise ShadelabError(e.reason, field=(e.field or "mesh").replace("objects.", f"objects[{i}].")) from None
        if b is not None:
            boxes.append(b)
    if not boxes:
        return None
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def frame_objects(objects, base_dir: str, aspect: float, view: str = "default") -> Camera:
    """The framing camera for these objects (Camera() when there are none); errors name the objects."""
    box = scene_box(objects, base_dir)
    if box is None:
        return Camera()
    try:
        return frame_box(box[0], box[1], aspect, view)
    except ShadelabError as e:      # a camera that frames it would sit beyond the supported range
        raise ShadelabError(f"cannot frame the objects: {e.reason}", field="camera") from None


#: a mesh alone: its material when the file has none (a visible highlight, so that --lighting and
#: --viewer change the image), and the global ambient it gets (no part of it pitch black)
MESH_SPECULAR = 0.5
MESH_SHININESS = 32.0
MESH_GLOBAL_AMBIENT = (0.2, 0.2, 0.2)


def default_lights(camera: Camera) -> tuple[Light, ...]:
    """A white directional light from over the viewer's right shoulder (it does not depend on the
    camera's distance, so a re-framed camera keeps the same lighting)."""
    eye, target = np.array(camera.eye), np.array(camera.target)
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, camera.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    direction = fwd - 0.5 * up - 0.4 * right
    return (Light(type="directional", direction=tuple(float(x) for x in direction)),)
