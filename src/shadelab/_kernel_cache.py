"""Keep Numba's on-disk cache honest about inlined code.

Numba keys a cached function on its own source file only.  shadelab's kernels
inline helpers from other modules (lighting.py into shading.py, raster/kernels.py
into tiles.py...), so after editing one of those a stale cached kernel can run
against new code (seen: a segfault after changing raster.kernels.TILE).  On the
first import of a kernel module this compares one hash of all kernel sources with
the hash stored beside the in-tree cache and, when they differ, drops the in-tree
cache files.  Installed upgrades replace every file anyway; a read-only tree is
left alone.
"""
from __future__ import annotations

import glob
import hashlib
import os

KERNEL_SOURCES = ("lanes.py", "lights.py", "lighting.py", "schedule.py", "shading.py", "tiles.py", "vertex.py",
                  os.path.join("raster", "kernels.py"), os.path.join("raster", "setup.py"))
_ROOT = os.path.dirname(os.path.abspath(__file__))
_STAMP = os.path.join(_ROOT, "__pycache__", "kernels.sha1")


def sources_hash() -> str:
    h = hashlib.sha1()
    for rel in KERNEL_SOURCES:
        with open(os.path.join(_ROOT, rel), "rb") as f:
            h.update(f.read())
    return h.hexdigest()


def check() -> None:
    try:
        digest = sources_hash()
        try:
            with open(_STAMP) as f:
                if f.read().strip() == digest:
                    return
        except OSError:
            pass
        for folder in (os.path.join(_ROOT, "__pycache__"), os.path.join(_ROOT, "raster", "__pycache__")):
            for path in glob.glob(os.path.join(folder, "*.nb[ic]")):
                os.unlink(path)
        os.makedirs(os.path.dirname(_STAMP), exist_ok=True)
        with open(_STAMP, "w") as f:
            f.write(digest + "\n")
    except OSError:   # a read-only install: Numba uses its per-user cache there
        pass


check()
