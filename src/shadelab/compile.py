"""Compiling the kernels: once per machine, said out loud, and ahead of time when asked.

Numba compiles a kernel on its first call and keeps it in its on-disk cache (``cache=True``), so
only the very first render on a machine (or after an upgrade) pays for it.  This module makes that
visible and controllable, with Numba's public API only:

- ``ensure_compiled()`` (called by the first render of a process) compiles or loads every kernel
  the renderer calls, by ``Dispatcher.compile(signature)``, with the signatures of KERNELS; when that
  takes more than a moment it says so on stderr, with progress, so a first run is never silent.
- ``compile_all(jobs)`` (``shadelab compile``) builds the whole set ahead, the kernels shared among
  `jobs` processes (each writes its own kernels' cache files), and reports where the cache went:
  for containers, CI images and cluster workers.

The signatures are those of the real calls: the example structures below have the same types as
what pipeline.py passes (tests/test_compile.py checks that a render of every mode adds none).
"""
from __future__ import annotations

import os
import sys
import threading
import time

import numpy as np

#: the kernels a render calls, in pipeline order; the Fragments ones (tests, reference rasterizer)
#: come last and are compiled by ensure_compiled only when asked for
RENDER_KERNELS = ("transform_vertices", "prepare_faces", "snap_vertices", "count_slots", "emit_triangles",
                  "count_bins", "fill_bins", "light_points", "render_tiles", "resolve")
FRAGMENT_KERNELS = ("raster_fragments", "shade_fragments")
KERNELS = RENDER_KERNELS + FRAGMENT_KERNELS
#: say so on stderr when getting the kernels ready takes longer than this (seconds)
ANNOUNCE_AFTER = 1.0

_ready: set[str] = set()
_lock = threading.Lock()


def _examples() -> dict:
    """Example arguments of every kernel, of the very types pipeline.py passes (tiny arrays)."""
    from . import kernels as K
    i4, i8 = np.int32, np.int64
    z = np.zeros
    geom = K.Geometry(vtx=z((1, K.VTX_FIELDS)), vert_obj=z(1, i4), vert_mat=z(1, i4), fc=z((1, K.FC_FIELDS), i8))
    look = K.Look(materials=z((1, K.MAT_FIELDS)), lights=z((1, 1, K.LIGHT_FIELDS)), objs=z((1, K.OBJ_FIELDS)),
                  params=z(K.PARAM_FIELDS), tex_data=z((1, 3), np.float32), tex_info=z((1, 3), i8))
    screen = K.Screen(sv=z((1, 4)), tv=z((1, 3), i4), face=z(1, i4), clip_index=z(1, i4), clip_bary=z((1, 3, 3)))
    bins = K.Bins(bounds=z((1, 4), i4), starts=z(2, i8), items=z(1, i4), tiles_x=1, tiles_y=1, order=z((1, 1), i8))
    lit = z((1, 1, K.LIT_FIELDS))
    frame = (geom, look, lit)
    color, face = z((1, 1, 3), np.float32), z((1, 1), i4)
    target = K.Target(color=color, face=face, background=z(3), final=True)
    src = (z((1, 3)), z((1, 3)), z((1, 4)), z((1, 2)), z(1, i4))
    code, pairs, share = z(1, i4), z((1, 2), i8), (z(3, i8), 0, 1)
    frags = (face, z((1, 1, 3), np.float32), z((1, 1), np.float32))
    return {
        "transform_vertices": (src, z((4, 4, 4)), 0, 0, (z((1, 4)), geom, z((1, 3))), share),
        "prepare_faces": (z((1, 3), i8), z(1, i4), 0, (0, 0), (True, True, z((1, 3))), geom.fc, share),
        "snap_vertices": (z((1, 4)), (1, 1), code, z((1, 4)), share),
        "count_slots": (z((1, 3), i8), z(1, i8), code, pairs, share),
        "emit_triangles": (z((1, 4)), z((1, 3), i8), z(1, i8), code, (1, 1), pairs, screen, share),
        "count_bins": (screen, (1, 1), 1, z((1, 4), i4), z((1, 1), i8), share),
        "fill_bins": (z((1, 4), i4), 1, z((1, 1), i8), z(1, i4), share),
        "light_points": (geom, look, 0, lit, share),
        "render_tiles": (frame, screen, bins, target, share),
        "resolve": (color, face, z(3), 1, color, share),
        "raster_fragments": (screen, bins, frags, share),
        "shade_fragments": (frame, frags[:2], color, share),
    }


def signature(name: str, examples: dict | None = None) -> tuple:
    """The argument types of kernel `name` as pipeline.py calls it (numba.typeof of each)."""
    from numba import typeof
    return tuple(typeof(a) for a in (examples or _examples())[name])


def compile_kernel(name: str, examples: dict | None = None) -> float:
    """Compile (or load from the cache) kernel `name` for its signature; returns the seconds taken."""
    from . import kernels as K
    start = time.perf_counter()
    getattr(K, name).compile(signature(name, examples))
    return time.perf_counter() - start


def ensure_compiled(names=RENDER_KERNELS, out=None) -> None:
    """Every kernel in `names` compiled or loaded in this process; if that takes longer than
    ANNOUNCE_AFTER, what is happening and the progress are written to `out` (stderr)."""
    with _lock:
        todo = [n for n in names if n not in _ready]
        if not todo:
            return
        out = out or sys.stderr
        start = time.perf_counter()
        examples = _examples()
        announced = False
        for i, name in enumerate(todo):
            if not announced and time.perf_counter() - start > ANNOUNCE_AFTER:
                announced = True
                print("shadelab: compiling the CPU kernels; this happens once, later runs load them from "
                      f"the cache (`shadelab compile` builds them ahead)", file=out, flush=True)
            if announced:
                print(f"shadelab:   [{i + 1}/{len(todo)}] {name}", file=out, flush=True)
            seconds = compile_kernel(name, examples)
            if not announced and seconds > ANNOUNCE_AFTER:     # one slow kernel: say it now
                announced = True
                print("shadelab: compiling the CPU kernels; this happens once, later runs load them from "
                      f"the cache (`shadelab compile` builds them ahead)", file=out, flush=True)
                print(f"shadelab:   [{i + 1}/{len(todo)}] {name} ({seconds:.0f} s)", file=out, flush=True)
            _ready.add(name)
        if announced:
            print(f"shadelab: kernels ready in {time.perf_counter() - start:.0f} s (cache: {cache_location()})",
                  file=out, flush=True)


def _compile_in_child(name: str) -> tuple[str, float]:
    return name, compile_kernel(name)


def compile_all(jobs: int | None = None, out=None) -> list[tuple[str, float]]:
    """Build every kernel (KERNELS) into the on-disk cache, shared among `jobs` processes (default:
    one per core).  Returns (kernel, seconds) in the order they finished; prints progress to `out`."""
    import concurrent.futures as cf
    import multiprocessing
    out = out or sys.stderr
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(KERNELS)))
    # the biggest kernels first, so that the last to finish is a small one
    order = sorted(KERNELS, key=lambda n: n not in ("render_tiles", "shade_fragments", "light_points"))
    done = []
    if jobs == 1:
        for name in order:
            done.append((name, compile_kernel(name)))
            print(f"shadelab: [{len(done)}/{len(order)}] {name} ({done[-1][1]:.1f} s)", file=out, flush=True)
        return done
    with cf.ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
        for fut in cf.as_completed([pool.submit(_compile_in_child, n) for n in order]):
            done.append(fut.result())
            print(f"shadelab: [{len(done)}/{len(order)}] {done[-1][0]} ({done[-1][1]:.1f} s)", file=out,
                  flush=True)
    return done


def cache_location() -> str:
    """Where Numba keeps shadelab's compiled kernels: the folder holding kernels' index files
    (NUMBA_CACHE_DIR when set, else the package's __pycache__ when writable, else a per-user
    folder), found by looking for them."""
    import glob
    from numba import config
    from . import kernels as K
    src = os.path.dirname(os.path.abspath(K.__file__))
    roots = [config.CACHE_DIR] if config.CACHE_DIR else [os.path.join(src, "__pycache__"),
                                                          os.path.expanduser("~/.cache")]
    for root in roots:
        hits = glob.glob(os.path.join(root, "**", "kernels.*.nbi"), recursive=True)
        if hits:
            return os.path.dirname(max(hits, key=os.path.getmtime))
    return roots[0]
