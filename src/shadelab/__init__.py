"""shadelab: triangle meshes under the classic local illumination models, correctly and fast.

    import shadelab
    img = shadelab.render("scene.toml", shading="gouraud")   # float32 (H, W, 3), linear [0, 1]
"""
from __future__ import annotations

from .errors import ShadelabError
from .mesh import Mesh
from .scene import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene


def __getattr__(name: str):
    # __version__ is looked up on first use: the metadata scan costs a fresh process a few ms
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version
        try:
            v = version("shadelab")
        except PackageNotFoundError:  # running from a source tree
            v = "0.1.0"
        globals()["__version__"] = v
        return v
    if name == "view":      # shadelab.view(scene): the viewer package, callable (view/__init__.py)
        import importlib
        return importlib.import_module(".view", __name__)   # (`from . import view` would recurse here)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def render(scene, backend: str = "cpu", **overrides):
    """Render a Scene or a scene/mesh path to a float32 (height, width, 3) linear image in [0, 1]."""
    from .pipeline import render as _render
    return _render(scene, backend=backend, **overrides)


def save_png(image, path: str, transfer: str = "linear") -> None:
    """Write a linear float image as PNG bytes (transfer curve, round half up), atomically."""
    from .conventions import to_png_bytes
    from .io.images import write_png
    write_png(path, to_png_bytes(image, transfer))


__all__ = ["render", "save_png", "Scene", "Camera", "Light", "Material", "Object", "ImageSettings",
           "RenderSettings", "Mesh", "ShadelabError", "__version__", "view"]
