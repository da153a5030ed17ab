"""Small scene builders shared by the tests."""
from __future__ import annotations

import numpy as np

import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Mesh, Object, RenderSettings, Scene

SHARED = __import__("pathlib").Path(__file__).resolve().parents[2] / "shared"


def quad_mesh(size: float = 2.0, n: int = 1) -> Mesh:
    """A square in the XY plane facing +Z, n x n cells, uv (x+1)/2, (y+1)/2."""
    s = np.linspace(-size / 2, size / 2, n + 1)
    Y, X = np.meshgrid(s, s, indexing="ij")
    p = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3)
    uv = (p[:, :2] / size) + 0.5
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    a = (i * (n + 1) + j).ravel()
    faces = np.concatenate([np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)])
    return Mesh(p, faces, np.tile([0.0, 0.0, 1.0], (len(p), 1)), uv)


def ortho_front(width=32, height=32, view_height=2.0, eye=(0, 0, 3)) -> Camera:
    return Camera(eye=eye, target=(0, 0, 0), projection="orthographic", height=view_height, near=0.5, far=10)


def scene(objects, lights, camera=None, size=(32, 32), **render) -> Scene:
    return Scene(objects=tuple(objects), lights=tuple(lights), camera=camera or ortho_front(),
                 image=ImageSettings(width=size[0], height=size[1]), render=RenderSettings(**render))


def centre(img: np.ndarray) -> np.ndarray:
    h, w = img.shape[:2]
    return img[h // 2, w // 2]


def matte(kd=0.5, ka=0.0, ks=0.0, shininess=0.0, **kw) -> Material:
    return Material(ambient=(ka,) * 3, diffuse=(kd,) * 3, specular=(ks,) * 3, shininess=shininess, **kw)


def render(sc, **kw) -> np.ndarray:
    return shadelab.render(sc, **kw)


__all__ = ["quad_mesh", "ortho_front", "scene", "centre", "matte", "render", "Light", "Object", "Material",
           "Camera", "SHARED"]
