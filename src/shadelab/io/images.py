"""Images through Pillow: textures in (decoded per the contract) and PNGs out (atomically)."""
from __future__ import annotations

import contextlib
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


#: output formats by file extension (Pillow's format name, save options); lossless where the format allows
IMAGE_FORMATS = {
    ".png": ("PNG", {}),
    ".jpg": ("JPEG", {"quality": 95}),
    ".jpeg": ("JPEG", {"quality": 95}),
    ".webp": ("WEBP", {"lossless": True}),
    ".tif": ("TIFF", {"compression": "tiff_deflate"}),
    ".tiff": ("TIFF", {"compression": "tiff_deflate"}),
}


def image_format(path: str) -> str:
    """The Pillow format an output path's extension names (PNG, JPEG, WEBP, TIFF); else ShadelabError."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in IMAGE_FORMATS:
        raise ShadelabError(f"cannot write {ext or 'a file without an extension'!r} images; the output's extension "
                            f"names its format: {', '.join(IMAGE_FORMATS)}", file=os.fspath(path))
    return IMAGE_FORMATS[ext][0]


def _umask() -> int:
    """The process's umask, read without changing it where /proc tells it (os.umask only sets it)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def new_file_mode(path: str) -> int:
    """The permission bits a file written at path gets: an existing file's own, else 0o666 less the umask
    (what open() would give; tempfile.mkstemp makes 0o600 files)."""
    try:
        return os.stat(path).st_mode & 0o7777
    except OSError:
        return 0o666 & ~_umask()


#: the name prefix of replacing()'s temporary files (batch removes those a killed run left)
TEMP_PREFIX = ".shadelab-"


@contextlib.contextmanager
def replacing(path: str):
    """Write a file whole, then rename it into place: yields a temporary path beside `path` (same
    extension) to write to; when the block ends without an error that file gets the usual
    permissions (new_file_mode) and replaces `path`, else it is removed.  So an interrupted or failed
    write never leaves a partial file, and an existing file is replaced only by a complete one."""
    path = os.fspath(path)
    mode = new_file_mode(path)
    fd, tmp = tempfile.mkstemp(prefix=TEMP_PREFIX, suffix=os.path.splitext(path)[1],
                               dir=os.path.dirname(os.path.abspath(path)))
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_image(path: str, rgb8: np.ndarray, fast: bool = False) -> None:
    """Write an (H, W, 3) uint8 image in the format its extension names (image_format): to a temporary file
    in the same folder, then rename, so an interrupted or failed write never leaves a partial file and an
    existing file is replaced only by a complete one.  The file gets the usual permissions (the umask's,
    or the replaced file's).  fast: PNG deflate level 1 (see write_png)."""
    from PIL import Image
    path = os.fspath(path)
    fmt = image_format(path)
    options = dict(IMAGE_FORMATS[os.path.splitext(path)[1].lower()][1])
    if fmt == "PNG":
        options["compress_level"] = 1 if fast else 6
    with replacing(path) as tmp:
        Image.fromarray(np.ascontiguousarray(rgb8), "RGB").save(tmp, format=fmt, **options)


def write_png(path: str, rgb8: np.ndarray, fast: bool = False) -> None:
    """Write an (H, W, 3) uint8 image as PNG whatever the extension: to a temporary file in the same folder,
    then rename (write_image's guarantees and permissions).

    fast: deflate at level 1 (what the command line uses: a 512x512 render in ~8 ms instead of ~30 ms at
    Pillow's default level 6, for a file ~1.5x larger); the pixels are the same either way.
    """
    from PIL import Image
    with replacing(os.fspath(path)) as tmp:
        Image.fromarray(np.ascontiguousarray(rgb8), "RGB").save(tmp, format="PNG", compress_level=1 if fast else 6)
