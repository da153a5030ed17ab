"""The CPU pipeline, top to bottom (shadelab.render is pipeline.render):

    scene -> prepare  (vertex stage: every object into the lighting frame and clip space)
          -> set_up   (clip against near/far, divide by w, snap to 1/256 pixel, bin to tiles)
          -> light    (flat: once per face; Gouraud: once per vertex; Phong: nothing yet)
          -> tiles    (per 64 x 64 tile: rasterize, then colour each pixel by its shading mode)
          -> resolve  (with supersampling: clamp each sample, box filter)

Every kernel is in kernels.py.  render_via_fragments() runs the same stages through whole-frame
Fragments, with the Numba or the NumPy reference rasterizer; tests check they give the same image.
"""
from __future__ import annotations

import functools
import os
from typing import Any

import numpy as np

from .errors import ShadelabError
from .scene import Scene

#: refuse frames whose buffers would need more than this many bytes (override with max_memory=)
DEFAULT_MAX_MEMORY = int(os.environ.get("SHADELAB_MAX_MEMORY", 8 * 1024 ** 3))
_BYTES_PER_SAMPLE = 4 + 12 + 4 + 12  # face id, barycentrics, depth, colour
#: buffers that grow with the mesh (prepare's packed rows, set-up, binning, lighting), bytes each
_BYTES_PER_VERTEX = 32 + 96 + 8 + 32 + 4 + 48 * 2      # clip, vtx, obj/mat, screen, code, lit
_BYTES_PER_FACE = 24 + 12 + 12 + 16 + 8 + 48          # fc, tv, face/clip, bounds, items, lit (flat)
#: faces are set up and binned in this many chunks (the order of the triangles does not depend on it)
SETUP_CHUNKS = 16
#: per-vertex and per-face work goes on several threads from this many items a thread
PARALLEL_FACES = 20000
#: faces or vertices are lit on several threads from this many a thread
PARALLEL_LIGHT = 2500


def check_memory(scene: Scene, max_memory: int | None = None, vertices: int = 0, faces: int = 0,
                 term_columns: int = 0) -> None:
    """Refuse a frame whose buffers would need more than max_memory bytes: the per-sample ones, and
    (once the meshes are known) those that grow with their vertices and faces (and, for per-term
    images, term_columns floats per sample and per vertex)."""
    im = scene.image
    need = (im.width * im.height * im.samples ** 2 * (_BYTES_PER_SAMPLE + 4 * term_columns) + im.width * im.height * 12
            + vertices * (_BYTES_PER_VERTEX + 16 * term_columns) + faces * (_BYTES_PER_FACE + 8 * term_columns))
    limit = DEFAULT_MAX_MEMORY if max_memory is None else max_memory
    if need > limit:
        raise ShadelabError(f"{im.width}x{im.height} with {im.samples}x{im.samples} samples needs about "
                            f"{need / 1024 ** 3:.1f} GiB, over the limit of {limit / 1024 ** 3:.1f} GiB "
                            "(raise it with --max-memory GIB or SHADELAB_MAX_MEMORY=bytes)",
                            file=scene.source, field="image")


def render(scene: Scene | str | os.PathLike, backend: str = "cpu", max_memory: int | None = None,
           aovs: Any = None, **overrides: Any) -> Any:
    """Render a Scene (or a scene/mesh file) to a float32 (height, width, 3) linear image in [0, 1].

    overrides: any [render] or [image] field (shading="flat", samples=2, size=(w, h), ...).
    aovs: names of per-term images (terms.py; ../shared/spec/teaching.md): then a dict
    {name: float32 (height, width, C)} instead of the image.
    """
    if not isinstance(scene, Scene):
        scene = Scene.load(os.fspath(scene))
    if overrides:
        scene = scene.with_overrides(**overrides)
    check_memory(scene, max_memory)
    if aovs is not None:
        from .terms import check_aovs
        names = check_aovs(aovs, len(scene.lights))
        if backend == "gl":
            from .gl.backend import render_gl_aovs
            return render_gl_aovs(scene, names)
        if backend != "cpu":
            raise ShadelabError(f"unknown backend {backend!r}; expected cpu or gl", field="backend")
        from .aov import render_cpu_aovs
        return render_cpu_aovs(scene, names, max_memory)
    if backend == "gl":
        from .gl.backend import render_gl
        return render_gl(scene)
    if backend != "cpu":
        raise ShadelabError(f"unknown backend {backend!r}; expected cpu or gl", field="backend")
    return render_cpu(scene, max_memory)


def render_image_and_aovs(scene: Scene, names: tuple[str, ...], backend: str = "cpu",
                          max_memory: int | None = None) -> tuple[np.ndarray, dict]:
    """(render(scene), render(scene, aovs=names)) for checked AOV names (terms.check_aovs), with one
    frame on the CPU where the per-term images render one (its image is the same)."""
    if backend != "cpu":
        return render(scene, backend, max_memory), render(scene, backend, max_memory, aovs=names)
    from .aov import image_and_aovs
    check_memory(scene, max_memory)
    image, aovs = image_and_aovs(scene, names, max_memory)
    return (render_cpu(scene, max_memory) if image is None else image), aovs


def render_cpu(scene: Scene, max_memory: int | None = None) -> np.ndarray:
    """The CPU pipeline: see the module docstring."""
    from .workspace import KEEP_BYTES, default
    ws = default()
    out = render_frame(scene, ws, max_memory)[0]
    ws.trim(KEEP_BYTES)
    return out


def render_frame(scene: Scene, ws, max_memory: int | None = None, terms: bool = False, raw: bool = False,
                 image: bool = True):
    """The stages of render_cpu: (the image (height, width, 3) float32, or None without `image`,
    prep, target).

    terms: also every covered sample's terms (kernels.Target.terms: (H * W, term_columns(L))
    float32 at the raster size, 0 where uncovered, for aov.py).  raw (implied by terms): the
    target keeps the raw sample colours and face ids (its color and face, at the raster size)
    whatever the sample count; image False (with raw) skips resolving them into the image."""
    from . import kernels as K
    from . import threads
    from .compile import NO_TERMS, ensure_compiled
    from .prepare import prepare
    ensure_compiled()
    prep = prepare(scene, ws)
    columns = K.term_columns(len(scene.lights)) if terms else 0
    check_memory(scene, max_memory, len(prep.clip), len(prep.draw), columns)
    screen, bins = set_up(prep, ws)
    lit = light(prep, ws, K.LIT_FIELDS + (K.wide_columns(len(scene.lights)) if terms else 0))
    H, W = prep.height, prep.width
    final = prep.samples == 1 and not (terms or raw)
    out = np.empty((scene.image.height, scene.image.width, 3), np.float32) if final or image else None
    target = K.Target(color=out if final else ws.get("color", (H, W, 3), np.float32),
                      face=ws.get("frag.face", (H, W) if not final else (1, 1), np.int32),
                      background=np.clip(prep.background, 0.0, 1.0), final=final,   # a sample, clamped
                      terms=np.empty((H * W, columns), np.float32) if terms else NO_TERMS)   # (all written)
    threads.run(K.render_tiles, ((prep.geometry, prep.look, lit), screen, bins, target), len(bins.order))
    if final or not image:
        return (out if final else None), prep, target
    threads.run(K.resolve, (target.color, target.face, prep.background, prep.samples, out),
                threads.workers_for(out.shape[0], 16))
    return out, prep, target


def set_up(prep, ws):
    """Triangle set-up and binning of the faces drawn (prep.draw): (kernels.Screen, kernels.Bins)."""
    from . import kernels as K
    from . import threads
    clip, faces, draw, size = prep.clip, prep.geometry.fc, prep.draw, (prep.width, prep.height)
    V = len(clip)
    workers = threads.workers_for(len(draw), PARALLEL_FACES)
    code = ws.get("setup.code", (V,), np.int32)
    sv = ws.get("setup.sv", (V, 4), np.float64)
    threads.run(K.snap_vertices, (clip, size, code, sv), workers)
    slots = ws.get("setup.slots", (SETUP_CHUNKS, 2), np.int64)
    threads.run(K.count_slots, (faces, draw, code, slots), workers)
    firsts = np.cumsum(slots, axis=0) - slots           # each chunk's first slot and clip row
    T, n_bary = (int(x) for x in slots.sum(axis=0))
    if n_bary:                      # room for the clipped polygons' vertices
        snapped = sv
        sv = ws.get("setup.sv_clipped", (V + n_bary // K.MAX_PIECES * K.CLIP_VERTICES, 4), np.float64)
        sv[:V] = snapped
    screen = K.Screen(sv=sv, tv=ws.get("setup.tv", (T, 3), np.int32), face=ws.get("setup.face", (T,), np.int32),
                      clip_index=ws.get("setup.clip_index", (T,), np.int32),
                      clip_bary=ws.get("setup.clip_bary", (n_bary, 3, 3), np.float64))
    threads.run(K.emit_triangles, (clip, faces, draw, code, size, firsts, screen), workers)
    tiles_x, tiles_y = (size[0] + K.TILE - 1) // K.TILE, (size[1] + K.TILE - 1) // K.TILE
    bounds = ws.get("bin.bounds", (T, 4), np.int32)
    counts = ws.get("bin.counts", (SETUP_CHUNKS, tiles_x * tiles_y), np.int64)
    threads.run(K.count_bins, (screen, size, tiles_x, bounds, counts), workers)
    # tile k's list: its triangles of chunk 0, then of chunk 1, ...: in triangle order
    ends = np.cumsum(counts.T.ravel()).reshape(counts.shape[1], SETUP_CHUNKS)
    offsets = np.ascontiguousarray((ends - counts.T).T)
    starts = np.concatenate(([0], ends[:, -1])).astype(np.int64) if len(ends) else np.zeros(1, np.int64)
    items = ws.get("bin.items", (int(starts[-1]),), np.int32)
    threads.run(K.fill_bins, (bounds, tiles_x, offsets, items), workers)
    order = tile_order(tiles_x, tiles_y, threads.workers_for(tiles_x * tiles_y))
    return screen, K.Bins(bounds, starts, items, tiles_x, tiles_y, order)


@functools.lru_cache(maxsize=16)
def tile_order(tiles_x: int, tiles_y: int, threads: int) -> np.ndarray:
    """The tiles of each of `threads` workers (kernels.claim), (threads, n) int64, -1 padded: worker
    i's run is tile rows i, i + threads, ..., each left to right (neighbouring tiles share triangles,
    which keeps them in cache, and every run spans the frame, so the runs' work is about even)."""
    threads = max(int(threads), 1)
    runs = [(np.arange(first, tiles_y, threads)[:, None] * tiles_x + np.arange(tiles_x)).ravel()
            for first in range(threads)]
    order = np.full((threads, max(len(r) for r in runs)), -1, np.int64)
    for i, run in enumerate(runs):
        order[i, :len(run)] = run
    return order


def light(prep, ws=None, width: int | None = None) -> np.ndarray:
    """The lighting done before the pixels: (N, sides, width) (kernels.py: lit; width LIT_FIELDS,
    or more for the terms) of each face's colour (flat) or each vertex's parts (Gouraud; sides 2
    when two-sided); no rows for Phong."""
    from . import kernels as K
    from . import threads
    from .prepare import FLAT, GOURAUD
    from .workspace import fresh
    ws = ws or fresh()
    width = width or K.LIT_FIELDS
    if prep.shading not in (FLAT, GOURAUD):
        return np.zeros((0, 1, width))
    n = len(prep.faces) if prep.shading == FLAT else len(prep.p)
    sides = 2 if prep.two_sided and prep.shading == GOURAUD else 1
    lit = ws.get("light.lit", (n, sides, width), np.float64)
    workers = threads.workers_for(n, PARALLEL_LIGHT)
    for side in range(sides):
        threads.run(K.light_points, (prep.geometry, prep.look, side, lit), workers)
    return lit


def render_via_fragments(scene: Scene, reference: bool = False) -> np.ndarray:
    """The same image as render(), stage by stage through Fragments (reference: the NumPy rasterizer)."""
    from . import kernels as K
    from . import threads
    from .compile import KERNELS, ensure_compiled
    from .prepare import prepare
    ensure_compiled(KERNELS)
    prep = prepare(scene)
    frags = rasterize(prep, reference=reference)
    color = shade(prep, frags)
    out = np.empty((scene.image.height, scene.image.width, 3), np.float32)
    threads.run(K.resolve, (color, frags.face, prep.background, prep.samples, out), threads.workers_for(len(out), 16))
    return out


def rasterize(prep, ws=None, reference: bool = False):
    """Fragments of the prepared faces that survive culling (face ids index prep.faces)."""
    from . import kernels as K
    from . import threads
    from .raster.fragments import Fragments
    from .workspace import fresh
    ws = ws or fresh()
    if reference:
        from .raster.reference import rasterize_reference
        return rasterize_reference(prep, ws)
    screen, bins = set_up(prep, ws)
    H, W = prep.height, prep.width
    frags = Fragments(np.empty((H, W), np.int32), np.empty((H, W, 3), np.float32), np.empty((H, W), np.float32))
    threads.run(K.raster_fragments, (screen, bins, (frags.face, frags.bary, frags.depth)), len(bins.order))
    return frags


def shade(prep, frags) -> np.ndarray:
    """Colour every covered sample of Fragments: (H, W, 3) float32 linear, unclamped (uncovered
    samples undefined)."""
    from . import kernels as K
    from . import threads
    out = np.empty(frags.face.shape + (3,), np.float32)
    threads.run(K.shade_fragments, ((prep.geometry, prep.look, light(prep)), (frags.face, frags.bary), out),
                threads.workers_for(len(out), 16))
    return out
