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
    """Render a Scene or a scene/mesh path to a float32 (height, width, 3) linear image in [0, 1].

    backend: "cpu" (NumPy + Numba) or "gl" (OpenGL through moderngl).
    overrides (keywords; None leaves the scene's value):
      [render] fields: shading ("flat" | "gouraud" | "phong"), lighting ("phong" | "blinn-phong"),
        viewer ("local" | "infinite"), space ("object" | "world" | "eye" | "tangent"),
        flat_normal ("face" | "provoking"), global_ambient (RGB), attenuate_ambient (bool),
        blinn_exponent ("same" | "matched"), two_sided (bool), cull ("none" | "back" | "front"),
        mistakes (names from shadelab.scene.MISTAKES);
      [image] fields: width, height, size=(width, height), background (RGB), samples (1..16),
        transfer ("linear" | "srgb": only what save_png writes; the array stays linear);
      max_memory: refuse frames needing more bytes than this (default 8 GiB);
      aovs: names of per-term images (shadelab.terms): then a dict {name: float32 (H, W, C)}.
    A misspelt override is refused with a suggestion.  Any other field (materials, lights, camera,
    objects) by its dotted path: ``shadelab.overrides.apply(scene, "objects.0.material.shininess", 64)``.
    """
    from .pipeline import render as _render
    return _render(scene, backend=backend, **overrides)


def show(x, transfer: str = "linear", labels: bool = True):
    """Wrap an image (ndarray), a dict of AOVs, a list of frames, a Scene or a matplotlib Figure
    for inline display in Jupyter (an object with _repr_png_; .array holds the uint8 pixels)."""
    from .notebook import show as _show
    return _show(x, transfer=transfer, labels=labels)


def save_png(image, path: str, transfer: str | None = None, scene=None) -> None:
    """Write a linear float (H, W, 3) image, as the command line does: the transfer curve, then
    floor(clamp(c, 0, 1) * 255 + 0.5), written atomically with the usual permissions.

    The transfer is ``transfer`` when given ("linear" or "srgb"), else the scene's ``[image].transfer``
    when ``scene`` (a Scene or a scene path) is given, else "linear".  The format follows path's extension
    (.png; .jpg/.jpeg, .webp, .tif/.tiff too, despite the name).
    """
    from .conventions import to_png_bytes
    from .io.images import write_image
    from .scene import TRANSFERS
    if transfer is None:
        if scene is not None:
            if not isinstance(scene, Scene):
                scene = Scene.load(scene)
            from .conventions import output_transfer
            transfer = output_transfer(scene)      # (linear under the classic mistake no-srgb)
        else:
            transfer = "linear"
    if transfer not in TRANSFERS:
        import difflib
        near = difflib.get_close_matches(str(transfer).lower(), TRANSFERS, n=1)
        raise ShadelabError(f"unknown transfer {transfer!r}; expected {' or '.join(TRANSFERS)}"
                            + (f" (did you mean {near[0]!r}?)" if near else ""), field="transfer")
    write_image(path, to_png_bytes(image, transfer))


save_image = save_png

__all__ = ["render", "show", "save_png", "save_image", "Scene", "Camera", "Light", "Material", "Object", "ImageSettings",
           "RenderSettings", "Mesh", "ShadelabError", "__version__", "view"]
