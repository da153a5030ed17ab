"""The pipeline, top to bottom (shadelab.render is pipeline.render):

scene -> prepare (transforms, vertex stage) -> rasterize -> Fragments -> shade -> resolve.

render() runs it fused per tile (tiles.render_tiles: each tile is rasterized and its
winners shaded while in cache).  render_via_fragments() runs the same stages one after
the other through whole-frame Fragments, with the Numba or the NumPy reference
rasterizer; tests check that all of them give the same image.
"""
from __future__ import annotations

import os
from typing import Any

import numpy as np

from .errors import ShadelabError
from .scene import Scene

#: refuse frames whose buffers would need more than this many bytes (override with max_memory=)
DEFAULT_MAX_MEMORY = int(os.environ.get("SHADELAB_MAX_MEMORY", 8 * 1024 ** 3))
_BYTES_PER_SAMPLE = 4 + 12 + 4 + 12  # face id, barycentrics, depth, colour


def check_memory(scene: Scene, max_memory: int | None = None) -> None:
    im = scene.image
    need = im.width * im.height * im.samples ** 2 * _BYTES_PER_SAMPLE + im.width * im.height * 12
    limit = DEFAULT_MAX_MEMORY if max_memory is None else max_memory
    if need > limit:
        raise ShadelabError(f"{im.width}x{im.height} with {im.samples}x{im.samples} samples needs about "
                            f"{need / 1024 ** 3:.1f} GiB, over the limit of {limit / 1024 ** 3:.1f} GiB "
                            "(raise it with --max-memory GIB or SHADELAB_MAX_MEMORY=bytes)",
                            file=scene.source, field="image")


def render(scene: Scene | str | os.PathLike, backend: str = "cpu", max_memory: int | None = None,
           **overrides: Any) -> np.ndarray:
    """Render a Scene (or a scene/mesh file) to a float32 (height, width, 3) linear image in [0, 1].

    overrides: any [render] or [image] field (shading="flat", samples=2, size=(w, h), ...).
    """
    if not isinstance(scene, Scene):
        scene = Scene.load(os.fspath(scene))
    if overrides:
        scene = scene.with_overrides(**overrides)
    check_memory(scene, max_memory)
    if backend == "gl":
        from .gl.backend import render_gl
        return render_gl(scene)
    if backend != "cpu":
        raise ShadelabError(f"unknown backend {backend!r}; expected cpu or gl", field="backend")
    from .prepare import prepare
    from .raster.kernels import setup_and_bin
    from .shading import resolve
    from .tiles import render_tiles
    from .workspace import default
    ws = default()
    prep = prepare(scene, ws)
    H, W = prep.height, prep.width
    setup = list(setup_and_bin(prep.clip, _drawn_faces(prep), W, H, ws))
    setup[2] = _face_ids(prep, setup[2])
    mark, winners = raster_ahead(prep, setup, ws)
    face_colors, front, back = light_stage(prep, ws, mark, summed=True)
    final = prep.samples == 1
    out = np.empty((scene.image.height, scene.image.width, 3), np.float32)
    color = out if final else ws.get("color", (H, W, 3), np.float32)
    face = ws.get("frag.face", (H, W), np.int32)
    render_tiles(*setup, winners, prep.shading, prep.faces, prep.p, prep.n, prep.tangents, prep.uv, prep.face_obj,
                 prep.face_mat, prep.face_front, prep.materials, prep.lights, prep.view, prep.dist_scale,
                 prep.params, prep.tex_data, prep.tex_info, prep.two_sided, prep.tangent_space,
                 face_colors, front, back, prep.background, final, color, face)
    if not final:
        resolve(color, face, prep.background, prep.samples, out)
    return out


def _drawn_faces(prep) -> np.ndarray:
    return prep.faces[prep.draw] if len(prep.draw) != len(prep.faces) else prep.faces


def _face_ids(prep, raster_face: np.ndarray) -> np.ndarray:
    """Raster triangles' face numbers in the drawn list -> prep.faces numbers (-1 stays)."""
    if len(prep.draw) == len(prep.faces):
        return raster_face
    return np.where(raster_face >= 0, prep.draw[np.maximum(raster_face, 0)], -1).astype(np.int32)


#: flat lights only the faces that win a pixel when there are at least this many faces per sample
#: (below it, rasterizing ahead costs more than the lighting it saves; measured on
#: benchmarks/bm_llvmpipe.py's meshes: 0.04 faces per sample (10k at 512x512) 6 % slower that way,
#: 0.07-0.1 about the same, 1M faces 15-20 % faster).  Gouraud's vertices gain nothing (measured).
VISIBLE_ONLY_PER_SAMPLE = 1 / 20


def raster_ahead(prep, setup, ws, per_sample=None):
    """Flat with many faces for its samples (VISIBLE_ONLY_PER_SAMPLE, or per_sample): rasterize every
    tile now (tiles.raster_winners), so that light_stage lights only the faces the frame shows.
    Returns (mark, winners) for light_stage and tiles.render_tiles; otherwise winners has no rows
    (each tile is then rasterized as it is shaded) and mark is _drawn_mark's."""
    from .prepare import FLAT
    from .raster.kernels import TILE
    from .tiles import raster_winners
    per_sample = VISIBLE_ONLY_PER_SAMPLE if per_sample is None else per_sample
    if prep.shading != FLAT or len(prep.faces) < per_sample * prep.width * prep.height:
        return _drawn_mark(prep, ws), np.zeros((0, TILE * TILE), np.int32)
    sv, tv, face, _, _, bounds, starts, items, tiles_x, order = setup
    mark = ws.get("light.mark", (len(prep.faces),), np.uint8)
    mark[:] = 0
    winners = ws.get("tiles.winners", (len(starts) - 1, TILE * TILE), np.int32)
    raster_winners(sv, tv, face, bounds, starts, items, tiles_x, order, prep.width, prep.height, winners, mark)
    return mark, winners


def _drawn_mark(prep, ws) -> np.ndarray:
    """Flat with culling: (F,) uint8, 1 for the faces that are drawn, so that light_stage lights only
    those (a culled face's colour is never read; back-face culling drops half or more of a closed
    mesh's faces, 2/3 of the benchmark sphere's in perspective); otherwise an array of no rows
    (light them all)."""
    from .prepare import FLAT
    if prep.shading != FLAT or len(prep.draw) == len(prep.faces):
        return np.zeros(0, np.uint8)
    mark = ws.get("light.mark", (len(prep.faces),), np.uint8)
    mark[:] = 0
    mark[prep.draw] = 1
    return mark


def light_stage(prep, ws=None, mark=None, summed=False):
    """The lighting done before shading pixels: (face colours (F, 3) for flat, front and back vertex
    colours (V, 9) for Gouraud); arrays of no rows where the mode does not use them.

    ws: a workspace.Workspace to take the colour arrays from (default: fresh arrays).
    mark: raster_ahead's (F,) uint8 for flat, nonzero where a face is to be lit (the other rows of
    the face colours are left undefined), or None / empty: light them all.
    summed: for tiles.render_tiles, front and back colours (V, 3) summed where
    shading.vertex_color_columns allows it (plain Gouraud).
    """
    from numba import get_num_threads
    from . import shading as sh
    from .prepare import FLAT, GOURAUD
    from .workspace import fresh
    ws = ws or fresh()
    workers = get_num_threads()
    mark = np.zeros(0, np.uint8) if mark is None else mark
    common = (prep.materials, prep.lights, prep.view, prep.dist_scale, prep.params, prep.tex_data, prep.tex_info)
    face_colors = np.zeros((0, 3))
    front = back = np.zeros((0, 9))
    if prep.shading == FLAT:
        face_colors = ws.get("light.face", (len(prep.faces), 3), np.float64)
        sh.light_faces(prep.p, prep.n, prep.tangents, prep.uv, prep.faces, prep.face_obj, prep.face_mat,
                       prep.face_front, *common, prep.two_sided, prep.tangent_space, prep.provoking, mark, face_colors,
                       workers)
    elif prep.shading == GOURAUD:
        columns = sh.vertex_color_columns(prep.materials) if summed else 9
        front = ws.get("light.front", (len(prep.p), columns), np.float64)
        sh.light_vertices(prep.p, prep.n, prep.tangents, prep.uv, prep.vert_obj, prep.vert_mat, *common,
                          False, prep.tangent_space, front, workers)
        back = front
        if prep.two_sided:
            back = ws.get("light.back", (len(prep.p), columns), np.float64)
            sh.light_vertices(prep.p, prep.n, prep.tangents, prep.uv, prep.vert_obj, prep.vert_mat, *common,
                              True, prep.tangent_space, back, workers)
    return face_colors, front, back


def render_via_fragments(scene: Scene, reference: bool = False) -> np.ndarray:
    """The same image as render(), stage by stage through Fragments (reference: the NumPy rasterizer)."""
    from .prepare import prepare
    from .shading import resolve
    prep = prepare(scene)
    if reference:
        from .raster.reference import rasterize_reference
        frags = rasterize_reference(prep.clip, _drawn_faces(prep), prep.width, prep.height)
        face = np.where(frags.face >= 0, _face_ids(prep, np.arange(len(prep.draw)))[np.maximum(frags.face, 0)], -1)
        frags = type(frags)(face.astype(np.int32), frags.bary, frags.depth)
    else:
        frags = rasterize(prep)
    color = shade(prep, frags)
    out = np.empty((scene.image.height, scene.image.width, 3), np.float32)
    resolve(color, frags.face, prep.background, prep.samples, out)
    return out


def rasterize(prep, ws=None):
    """Fragments of the prepared faces that survive culling (face ids index prep.faces).

    ws: a workspace.Workspace to reuse buffers from (the Fragments live there until its next frame).
    """
    from .raster.kernels import rasterize as raster
    frags = raster(prep.clip, _drawn_faces(prep), prep.width, prep.height, ws)
    if len(prep.draw) != len(prep.faces):
        face = np.where(frags.face >= 0, prep.draw[np.maximum(frags.face, 0)], -1).astype(np.int32)
        frags = type(frags)(face, frags.bary, frags.depth)
    return frags


def shade(prep, frags, ws=None) -> np.ndarray:
    """Colour every covered sample: (H, W, 3) float32 linear, unclamped (uncovered samples undefined)."""
    from . import shading as sh
    from .prepare import FLAT, GOURAUD
    from .workspace import fresh
    H, W = frags.face.shape
    out = (ws or fresh()).get("color", (H, W, 3), np.float32)
    face_colors, front, back = light_stage(prep)
    common = (prep.materials, prep.lights, prep.view, prep.dist_scale, prep.params, prep.tex_data, prep.tex_info)
    if prep.shading == FLAT:
        sh.shade_flat(frags.face, face_colors, out)
    elif prep.shading == GOURAUD:
        sh.shade_gouraud(frags.face, frags.bary, prep.faces, prep.uv, prep.face_mat, prep.face_front,
                         prep.materials, front, back, prep.two_sided, prep.tex_data, prep.tex_info, out)
    else:
        sh.shade_phong(frags.face, frags.bary, prep.faces, prep.p, prep.n, prep.tangents, prep.uv, prep.face_obj,
                       prep.face_mat, prep.face_front, *common, prep.two_sided, prep.tangent_space, out)
    return out
