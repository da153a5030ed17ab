"""Images through Pillow: textures in (decoded per the contract) and PNGs out (atomically)."""
from __future__ import annotations

import os
import tempfile

import numpy as np

from ..errors import ShadelabError

_cache: dict[tuple, np.ndarray] = {}


def read_texture(path: str, referenced_by: str | None, field: str) -> np.ndarray:
    """(H, W, 3) float32 texel values t in [0, 1], row 0 = the image's top row.

    Alpha is ignored, grey is replicated, 16-bit is divided by 65535, EXIF is not applied.
    Raises ShadelabError naming the map, its file and the file that referenced it.
    """
    try:
        st = os.stat(path)
    except (OSError, ValueError) as e:       # ValueError: a path with a NUL byte
        raise ShadelabError(f"cannot read {field} {path!r}: {getattr(e, 'strerror', None) or e}",
                            file=referenced_by, field=field) from None
    key = (path, st.st_size, st.st_mtime_ns)
    if key in _cache:
        return _cache[key]
    from PIL import Image
    try:
        with Image.open(path) as im:
            im.load()
            arr = _to_rgb_float(im)
    except MemoryError:
        raise ShadelabError(f"cannot read {field} {path!r}: not enough memory", file=referenced_by,
                            field=field) from None
    except Exception as e:  # noqa: BLE001 - Pillow's decoders fail in many ways on broken files
        raise ShadelabError(f"cannot read {field} {path!r}: {type(e).__name__}: {e}", file=referenced_by,
                            field=field) from None
    _cache[key] = arr
    return arr


def image_channels(path: str) -> int:
    """How many colour channels (alpha not counted) the image at path has: 1 or 3."""
    from PIL import Image
    try:
        im = Image.open(path)
    except Exception as e:  # noqa: BLE001 - read_texture has read it already; changed since?
        raise ShadelabError(f"cannot read {path!r}: {type(e).__name__}: {e}", file=path) from None
    with im:
        return 1 if im.mode in ("1", "L", "LA", "I", "I;16", "I;16B", "I;16L", "F", "P") and \
            (im.mode != "P" or _palette_is_grey(im)) else 3


def _palette_is_grey(im) -> bool:
    rgb = np.asarray(im.convert("RGB"))
    return bool(np.all(rgb[..., 0] == rgb[..., 1]) and np.all(rgb[..., 1] == rgb[..., 2]))


def _to_rgb_float(im) -> np.ndarray:
    mode = im.mode
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        a = np.asarray(im, dtype=np.float64) / 65535.0
        a = np.repeat(a[..., None], 3, axis=2)
    elif mode == "F":
        a = np.repeat(np.asarray(im, np.float64)[..., None], 3, axis=2)
    else:
        if mode not in ("RGB", "L"):
            im = im.convert("RGBA" if "A" in mode or mode == "P" else "RGB")
        a = np.asarray(im)
        if a.ndim == 2:
            a = np.repeat(a[..., None], 3, axis=2)
        a = a[..., :3]
        scale = 65535.0 if a.dtype == np.uint16 else 255.0
        a = a.astype(np.float64) / scale
    if a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError("image has no pixels")
    a = np.nan_to_num(a, nan=0.0, posinf=1.0, neginf=0.0)    # float ("F") images may hold NaN
    return np.ascontiguousarray(np.clip(a, 0.0, 1.0), dtype=np.float32)


def write_png(path: str, rgb8: np.ndarray, fast: bool = False) -> None:
    """Write an (H, W, 3) uint8 image: to a temporary file in the same folder, then rename.

    An interrupted or failed write never leaves a partial file, and an existing
    file is replaced only by a complete one.  fast: deflate at level 1 (what the command
    line uses: a 512x512 render in ~8 ms instead of ~30 ms at Pillow's default level 6, for
    a file ~1.5x larger); the pixels are the same either way.
    """
    from PIL import Image
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".shadelab-", suffix=".png", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            Image.fromarray(np.ascontiguousarray(rgb8), "RGB").save(f, format="PNG", compress_level=1 if fast else 6)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
