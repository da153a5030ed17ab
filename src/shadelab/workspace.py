"""Reusable frame buffers, so a re-render does not pay for fresh memory.

A megapixel frame needs tens of MB of buffers (fragments, colours, triangle
setup, tile lists); allocating them anew each frame costs more in page faults
than rasterizing.  A Workspace hands out grow-only buffers by name; arrays it
returns are overwritten by the next frame that uses the same workspace, so only
internal stages use it (render() returns a fresh image).  ``default()`` is one
workspace per thread.
"""
from __future__ import annotations

import math
import threading

import numpy as np


class Workspace:
    def __init__(self) -> None:
        self._buffers: dict[str, np.ndarray] = {}

    def get(self, name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
        """An uninitialised C-contiguous array of this shape, reusing the buffer called ``name``."""
        dtype = np.dtype(dtype)
        n = math.prod(shape) * dtype.itemsize
        buf = self._buffers.get(name)
        if buf is None or buf.nbytes < n:
            buf = np.empty(max(n, 1), np.uint8)
            self._buffers[name] = buf
        return buf[:n].view(dtype).reshape(shape)

    def clear(self) -> None:
        self._buffers.clear()


_local = threading.local()


def default() -> Workspace:
    """This thread's workspace."""
    ws = getattr(_local, "ws", None)
    if ws is None:
        ws = _local.ws = Workspace()
    return ws


def fresh() -> Workspace:
    """A workspace whose arrays nobody else will overwrite (for callers that keep results)."""
    return Workspace()
