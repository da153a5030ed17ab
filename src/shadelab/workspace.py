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
        self._last: dict[str, tuple] = {}     # name -> (shape, dtype, the view get last returned)

    def get(self, name: str, shape: tuple[int, ...], dtype) -> np.ndarray:
        """An uninitialised C-contiguous array of this shape, reusing the buffer called ``name``
        (the same view as last time when the shape and dtype are the same: a frame asks for ~30)."""
        last = self._last.get(name)
        if last is not None and last[0] == shape and last[1] == dtype:
            return last[2]
        dt = np.dtype(dtype)
        n = math.prod(shape) * dt.itemsize
        buf = self._buffers.get(name)
        if buf is None or buf.nbytes < n:
            buf = np.empty(max(n, 1), np.uint8)
            self._buffers[name] = buf
        view = buf[:n].view(dt).reshape(shape)
        self._last[name] = (shape, dtype, view)
        return view

    def clear(self) -> None:
        self._buffers.clear()
        self._last.clear()

    @property
    def nbytes(self) -> int:
        return sum(b.nbytes for b in self._buffers.values())

    def trim(self, keep: int) -> None:
        """Let the buffers go when they hold more than `keep` bytes (after one huge frame a
        long-lived process would otherwise keep them for good); the next frame allocates anew."""
        if self.nbytes > keep:
            self.clear()


_local = threading.local()
#: a thread's workspace keeps at most this much between frames (SHADELAB_KEEP_BUFFERS bytes)
KEEP_BYTES = int(__import__("os").environ.get("SHADELAB_KEEP_BUFFERS", 512 * 1024 ** 2))


def default() -> Workspace:
    """This thread's workspace."""
    ws = getattr(_local, "ws", None)
    if ws is None:
        ws = _local.ws = Workspace()
    return ws


def fresh() -> Workspace:
    """A workspace whose arrays nobody else will overwrite (for callers that keep results)."""
    return Workspace()
