"""Per-term images to files: BASE.NAME.exr (OpenEXR, float32) or BASE.NAME.npy, and for colour
terms a PNG preview BASE.NAME.png (clamped, with the scene's output transfer), as
../shared/spec/teaching.md names them.  Each file is written whole, then renamed into place."""
from __future__ import annotations

import numpy as np

from ..errors import ShadelabError

FORMATS = ("exr", "npy")
#: EXR channel names by channel count
_CHANNELS = {1: ("Y",), 2: ("U", "V"), 3: ("R", "G", "B")}


def write_exr(path: str, a: np.ndarray) -> None:
    """An (H, W, C) float32 array as a scanline OpenEXR file (ZIP), channels Y / U V / R G B."""
    try:
        import OpenEXR
    except ImportError:
        raise ShadelabError("writing .exr needs the openexr package (pip install openexr), or use "
                            "--aov-format npy", field="--aov-format") from None
    a = np.ascontiguousarray(a, np.float32)
    names = _CHANNELS[a.shape[2]]
    channels = {"RGB": a} if a.shape[2] == 3 else {n: np.ascontiguousarray(a[..., i]) for i, n in enumerate(names)}
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}

    from .images import replacing
    with replacing(path) as tmp, OpenEXR.File(header, channels) as f:
        f.write(tmp)


def read_exr(path: str) -> np.ndarray:
    """An EXR written by write_exr back as (H, W, C) float32."""
    import OpenEXR
    with OpenEXR.File(path) as f:
        ch = f.channels()
        if "RGB" in ch:
            return np.asarray(ch["RGB"].pixels, np.float32)
        for names in _CHANNELS.values():
            if all(n in ch for n in names):
                return np.stack([np.asarray(ch[n].pixels, np.float32) for n in names], axis=-1)
    raise ValueError(f"{path}: unexpected channels {sorted(ch)}")


def write_aovs(base: str, aovs: dict, fmt: str, transfer: str) -> list[str]:
    """Write each AOV as BASE.NAME.<fmt> and each colour term's PNG preview; the paths written."""
    from ..conventions import to_png_bytes
    from ..terms import is_color_term
    from .images import replacing, write_png
    if fmt not in FORMATS:
        raise ShadelabError(f"must be one of {', '.join(FORMATS)}, got {fmt!r}", field="--aov-format")
    written = []
    for name, a in aovs.items():
        path = f"{base}.{name}.{fmt}"
        if fmt == "exr":
            write_exr(path, a)
        else:
            with replacing(path) as tmp, open(tmp, "wb") as f:
                np.save(f, np.ascontiguousarray(a, np.float32))
        written.append(path)
        if is_color_term(name):
            preview = f"{base}.{name}.png"
            write_png(preview, to_png_bytes(np.clip(a, 0.0, 1.0), transfer), fast=True)
            written.append(preview)
    return written
