"""Defaults for a mesh given alone: a camera that frames its bounds and one light."""
from __future__ import annotations

import math

import numpy as np

from .scene import Camera, Light

#: the default camera looks at the mesh from this direction (world space, from the target)
VIEW_FROM = np.array([0.35, 0.3, 1.0])


def default_camera(positions_world: np.ndarray, fov_y: float = 40.0, aspect: float = 1.0) -> Camera:
    """A perspective camera whose view holds the points' sphere about their box centre, with a 10 % margin."""
    lo, hi = positions_world.min(axis=0), positions_world.max(axis=0)
    center = (lo + hi) / 2
    radius = max(float(np.sqrt(((positions_world - center) ** 2).sum(axis=1).max())), 1e-6)
    half = math.radians(fov_y) / 2 * min(1.0, aspect)
    dist = radius * 1.1 / math.sin(half)
    d = VIEW_FROM / np.linalg.norm(VIEW_FROM)
    eye = center + d * dist
    return Camera(eye=tuple(eye), target=tuple(center), up=(0.0, 1.0, 0.0), fov_y=fov_y,
                  near=max(dist - radius * 1.5, dist * 1e-3), far=dist + radius * 1.5)


def default_lights(camera: Camera) -> tuple[Light, ...]:
    """A white directional light over the viewer's right shoulder, with a mild specular."""
    eye, target = np.array(camera.eye), np.array(camera.target)
    fwd = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(fwd, camera.up)
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    direction = fwd - 0.5 * up - 0.4 * right
    return (Light(type="directional", direction=tuple(direction), diffuse=(1.0, 1.0, 1.0),
                  specular=(0.5, 0.5, 0.5)),)
