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
           "Camera", "SHARED", "raster_input", "rasterize"]


def raster_input(clip, faces, width: int, height: int):
    """What pipeline.rasterize (and set_up, raster.reference) read of a prepare.Prepared, for raw
    clip-space triangles: clip (V, 4), faces (F, 3) indexing it, every face drawn, in order."""
    from types import SimpleNamespace
    from shadelab import kernels as K
    faces = np.asarray(faces, np.int64).reshape(-1, 3)
    fc = np.zeros((len(faces), K.FC_FIELDS), np.int32)
    fc[:, :3] = faces
    fc[:, K.FFRONT] = 1
    return SimpleNamespace(clip=np.ascontiguousarray(clip, np.float64), geometry=SimpleNamespace(fc=fc),
                           draw=np.arange(len(faces), dtype=np.int64), width=int(width), height=int(height))


def rasterize(clip, faces, width: int, height: int, reference: bool = False):
    """Fragments of raw clip-space triangles (raster_input) by the Numba rasterizer, or the NumPy one."""
    from shadelab import pipeline
    return pipeline.rasterize(raster_input(clip, faces, width, height), reference=reference)
