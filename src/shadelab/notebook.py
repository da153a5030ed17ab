"""Inline images in Jupyter: a Scene previews itself, shadelab.show() wraps anything else.

    scene                                  # the last line of a cell: a 256 px preview render
    shadelab.show(shadelab.render(scene))  # an ndarray (render() keeps returning plain arrays)
    shadelab.show({"diffuse": d, "specular": s})   # AOVs side by side, labelled
    shadelab.show([frame0, frame1, frame2])        # a strip
    shadelab.show(fig)                     # a matplotlib Figure (e.g. shadelab.highlight.plot)

Arrays are shown as the PNG writer would write them: float (H, W, 3) are linear values, clamped to
[0, 1], with the transfer curve asked for (``transfer="srgb"``) and rounded half up; uint8 arrays as
they are.  Geometry AOVs (teaching.md) are mapped to colours for viewing: ``normal`` n -> (n + 1) / 2,
``uv`` (u, v, 0), ``position``, ``face``, ``object`` stretched over their range on the covered
pixels, ``depth`` too (near bright, far dim), ``coverage`` grey; any other one-channel array in [0, 1] as grey, else stretched.
"""
from __future__ import annotations

import io
from typing import Any

import numpy as np

from .errors import ShadelabError

#: the long side of a Scene's preview (pixels)
PREVIEW = 256


def png_bytes(rgb8: np.ndarray) -> bytes:
    """PNG bytes of an (H, W, 3) uint8 image."""
    from PIL import Image
    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb8, dtype=np.uint8), "RGB").save(buf, format="PNG")
    return buf.getvalue()


def preview(scene, long_side: int = PREVIEW, backend: str = "cpu") -> np.ndarray:
    """The scene rendered with its long side `long_side` px (aspect kept, samples at most 2), as
    the uint8 (H, W, 3) bytes its PNG would hold."""
    from .conventions import output_transfer, to_png_bytes
    from .pipeline import render
    w, h = scene.image.width, scene.image.height
    k = long_side / max(w, h)
    size = (max(1, round(w * k)), max(1, round(h * k)))
    small = scene.with_overrides(size=size, samples=min(scene.image.samples, 2))
    return to_png_bytes(render(small, backend=backend), output_transfer(small))


def scene_png(scene) -> bytes | None:
    """Scene._repr_png_: the preview's PNG bytes; None (Jupyter then shows the repr) with a warning
    naming what is wrong where the scene cannot render (a missing mesh file, ...)."""
    try:
        return png_bytes(preview(scene))
    except ShadelabError as e:
        import warnings
        warnings.warn(f"shadelab: cannot preview the scene: {e}", stacklevel=2)
        return None


class Shown:
    """An image that shows itself inline: ``array`` (H, W, 3) uint8; ``_repr_png_()`` its PNG bytes;
    ``save(path)`` writes that PNG."""

    def __init__(self, array: np.ndarray):
        self.array = np.ascontiguousarray(array, dtype=np.uint8)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.array.shape

    def _repr_png_(self) -> bytes:
        return png_bytes(self.array)

    def save(self, path: str) -> None:
        from .io.images import write_png
        write_png(path, self.array)

    def __repr__(self) -> str:
        h, w = self.array.shape[:2]
        return f"<shadelab image {w}x{h}>"


def _stretch(a: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
    """a (H, W, C) float stretched to [0, 1] over the masked pixels (per channel), 0 elsewhere."""
    a = np.asarray(a, np.float64)
    sel = a[mask] if mask is not None and mask.any() else a.reshape(-1, a.shape[-1])
    if sel.size == 0:
        return np.zeros_like(a)
    lo, hi = sel.min(axis=0), sel.max(axis=0)
    out = (a - lo) / np.where(hi > lo, hi - lo, 1.0)
    if mask is not None:
        out[~mask] = 0.0
    return np.clip(out, 0.0, 1.0)


def to_rgb8(x: Any, name: str | None = None, transfer: str = "linear", covered: np.ndarray | None = None) -> np.ndarray:
    """One image as (H, W, 3) uint8 for viewing (see the module's docstring); name: its AOV name."""
    from .conventions import to_png_bytes
    a = np.asarray(x)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[-1] not in (1, 2, 3, 4):
        raise ShadelabError(f"expected an (H, W), (H, W, 1..4) array, got shape {a.shape}", field=name or "show")
    if a.dtype == np.uint8:
        rgb = a[..., :3] if a.shape[-1] >= 3 else np.repeat(a[..., :1], 3, axis=-1)
        return rgb
    a = np.asarray(a, np.float64)
    if not np.isfinite(a).all():
        a = np.nan_to_num(a, nan=0.0, posinf=1.0, neginf=0.0)
    c = a.shape[-1]
    if covered is None and name in ("normal", "position", "depth", "uv"):
        covered = np.any(a != 0.0, axis=-1)          # uncovered pixels hold 0 in these terms
    if name == "normal" and c == 3:
        rgb = (a + 1.0) / 2.0
        rgb[~covered] = 0.0
        return to_png_bytes(rgb, "linear")
    if name == "uv" and c == 2:
        return to_png_bytes(np.concatenate([a, np.zeros_like(a[..., :1])], axis=-1), "linear")
    if name in ("position", "depth", "face", "object"):
        mask = covered
        if name in ("face", "object"):
            mask = a[..., 0] >= 0
        out = _stretch(a, mask)
        if name == "depth":                           # near bright, far dim, uncovered black
            out = np.where(mask[..., None], 1.0 - 0.85 * out, 0.0)
        return to_png_bytes(out if c == 3 else np.repeat(out[..., :1], 3, axis=-1), "linear")
    if c == 3 or c == 4:
        return to_png_bytes(a[..., :3], transfer)
    if c == 2:
        a = np.concatenate([a, np.zeros_like(a[..., :1])], axis=-1)
        return to_png_bytes(a, "linear")
    if a.min() < 0.0 or a.max() > 1.0:
        a = _stretch(a, covered)
    return to_png_bytes(np.repeat(a, 3, axis=-1), "linear")


def show(x: Any, transfer: str = "linear", labels: bool = True) -> Shown:
    """Wrap x for inline display: a Scene (its preview), an ndarray, a dict {name: array} (side by
    side, labelled with the names), a list of arrays (a strip), or a matplotlib Figure."""
    from .scene import Scene
    if isinstance(x, Shown):
        return x
    if isinstance(x, Scene):
        return Shown(preview(x))
    if hasattr(x, "savefig"):            # a matplotlib Figure
        from PIL import Image
        buf = io.BytesIO()
        x.savefig(buf, format="png", dpi=90)
        with Image.open(io.BytesIO(buf.getvalue())) as im:
            return Shown(np.asarray(im.convert("RGB")))
    if isinstance(x, dict):
        if not x:
            raise ShadelabError("nothing to show (an empty dict)", field="show")
        covered = None
        if "coverage" in x:
            covered = np.asarray(x["coverage"])[..., 0] > 0
        elif "object" in x:
            covered = np.asarray(x["object"])[..., 0] >= 0
        cells = [to_rgb8(v, str(k), transfer, covered) for k, v in x.items()]
        return Shown(_strip(cells, [str(k) for k in x] if labels else None))
    if isinstance(x, (list, tuple)):
        if not x:
            raise ShadelabError("nothing to show (an empty list)", field="show")
        return Shown(_strip([to_rgb8(v, None, transfer) for v in x], None))
    return Shown(to_rgb8(x, None, transfer))


def _strip(cells: list[np.ndarray], names: list[str] | None) -> np.ndarray:
    from .grid import compose
    return compose([cells], None, names)


__all__ = ["show", "Shown", "preview", "scene_png", "png_bytes", "to_rgb8", "PREVIEW"]
