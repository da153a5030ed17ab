"""Per-term images (AOVs) on the CPU, as ../shared/spec/teaching.md defines them.

One frame through the usual pipeline (pipeline.render_frame) with wide outputs: the kernels that
light the points write each term beside the colour (kernels.py, TERM_E...), and the pixel path of
each shading mode holds (flat), interpolates (Gouraud) or evaluates (Phong) the terms exactly as
it does the colour, the diffuse map's texel applied to the textured ones.  So in every mode
color = emission + global_ambient + ambient + diffuse + specular, and with one sample the
clamped ``color`` is the rendered image.

Geometry terms are per pixel at the pixel's surface point whatever the shading mode: the
fragments' barycentrics interpolate the prepared vertices (lighting frame), carried to world space
here; Phong's shading normal is the kernels' own (after the normal map).
"""
from __future__ import annotations

import numpy as np

from . import kernels as K
from . import terms as T
from . import transforms as tf
from .scene import Scene


def render_cpu_aovs(scene: Scene, names: tuple[str, ...], max_memory: int | None = None) -> dict:
    """{name: float32 (height, width, C)} for the checked AOV names (terms.check_aovs).

    Colour terms: linear, unclamped, 0 where uncovered; with samples N the plain mean of the N x N
    samples.  Geometry terms: see terms.GEOMETRY_TERMS and teaching.md.  With one sample the colour
    terms are views (H, W, 3) of one (H, W, columns) buffer, not C-contiguous arrays."""
    from .pipeline import rasterize, render_frame
    from .workspace import fresh
    phong = scene.render.shading == "phong"
    need_terms = any(T.is_color_term(n) for n in names) or ("normal" in names and phong)
    ws = fresh()
    _, prep, target = render_frame(scene, ws, max_memory, terms=need_terms, raw=True)
    covered = target.face >= 0                                   # (H, W) at the raster size
    n = prep.samples
    out: dict[str, np.ndarray] = {}

    def mean(a: np.ndarray) -> np.ndarray:
        """(H, W, C) samples -> (h, w, C) pixel means, float32 (one sample: a itself)."""
        if n == 1:
            return a if a.dtype == np.float32 else a.astype(np.float32)
        H, W, C = a.shape
        return a.reshape(H // n, n, W // n, n, C).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)

    if need_terms:
        t = target.terms.reshape(covered.shape + (-1,))          # (H, W, columns)
        first = {"emission": K.TERM_E, "global_ambient": K.TERM_G, "ambient": K.TERM_A, "diffuse": K.TERM_D,
                 "specular": K.TERM_S}
        for name in names:
            i = T.light_index(name)
            if i is not None:
                first[name] = K.TERM_LIGHTS + 3 * i
            if name in first:               # (H, W, 3) views of the columns: no copies
                out[name] = mean(t[..., first[name]:first[name] + 3])
            elif name == "color":
                out[name] = mean(np.where(covered[..., None], target.color, np.float32(0.0)))

    geometry = [n_ for n_ in names if n_ in T.GEOMETRY_TERMS]
    if geometry:
        out.update(_geometry(scene, prep, target, geometry, rasterize, mean, n))
    return {name: out[name] for name in names}


def _world_from_frame(scene: Scene, obj_index: int) -> np.ndarray:
    """(4, 4) world_from_frame of object obj_index's lighting frame (eye space for tangent)."""
    space = scene.render.space
    if space == "world":
        return np.eye(4)
    if space == "object":
        return tf.world_from_object(scene.objects[obj_index])
    return np.linalg.inv(tf.view_from_world(scene.camera))


def _geometry(scene, prep, target, names, rasterize, mean, n) -> dict:
    """The geometry AOVs (terms.GEOMETRY_TERMS) asked for."""
    out = {}
    face = target.face                                           # global face ids, -1 uncovered
    covered = face >= 0
    fc = prep.geometry.fc
    f = np.where(covered, face, 0)
    obj = np.where(covered, fc[f, K.FOBJ], -1)
    h, w = face.shape[0] // n, face.shape[1] // n
    if "coverage" in names:
        out["coverage"] = mean(covered[..., None].astype(np.float32))
    if "face" in names or "object" in names:
        # the first covered sample of each pixel, in row order
        blocks = covered.reshape(h, n, w, n).transpose(0, 2, 1, 3).reshape(h, w, n * n)
        first = np.argmax(blocks, axis=2)
        any_ = blocks.any(axis=2)
        fb = f.reshape(h, n, w, n).transpose(0, 2, 1, 3).reshape(h, w, n * n)
        ob = obj.reshape(h, n, w, n).transpose(0, 2, 1, 3).reshape(h, w, n * n)
        pick = lambda a: np.take_along_axis(a, first[..., None], axis=2)[..., 0]  # noqa: E731
        gf = pick(fb)
        go = pick(ob)
        n_obj = len(scene.objects)
        starts = np.searchsorted(fc[:, K.FOBJ], np.arange(n_obj)) if len(fc) else np.zeros(n_obj, np.int64)
        local = gf - starts[np.maximum(go, 0)]
        if "face" in names:
            out["face"] = np.where(any_, local, -1).astype(np.float32)[..., None]
        if "object" in names:
            out["object"] = np.where(any_, go, -1).astype(np.float32)[..., None]
    rest = [x for x in names if x in ("normal", "position", "depth", "uv")]
    if not rest:
        return out
    from .compile import KERNELS, ensure_compiled
    ensure_compiled(KERNELS)
    frags = rasterize(prep)                                      # the same faces as the frame's
    b = frags.bary.astype(np.float64)
    vtx = prep.geometry.vtx
    corners = fc[f, :3]                                          # (H, W, 3) vertex rows

    def interp(col: int, width: int) -> np.ndarray:
        v = vtx[corners, col:col + width]                        # (H, W, 3, width)
        return np.einsum("hwk,hwkc->hwc", b, v)

    frame_p = interp(K.VP, 3)
    objs = np.maximum(obj, 0)
    mats = np.stack([_world_from_frame(scene, i) for i in range(len(scene.objects))]) if scene.objects \
        else np.zeros((1, 4, 4))
    m = mats[objs]                                               # (H, W, 4, 4)
    world_p = np.einsum("hwij,hwj->hwi", m[..., :3, :3], frame_p) + m[..., :3, 3]
    mask = covered[..., None]
    if "position" in names:
        out["position"] = mean(np.where(mask, world_p, 0.0))
    if "depth" in names:
        view = tf.view_from_world(scene.camera)
        z_eye = world_p @ view[2, :3] + view[2, 3]
        out["depth"] = mean(np.where(covered, -z_eye, 0.0)[..., None])
    if "uv" in names:
        out["uv"] = mean(np.where(mask, interp(K.VUV, 2), 0.0))
    if "normal" in names:
        if scene.render.shading == "phong":
            c = K.TERM_LIGHTS + 3 * len(scene.lights)
            nf = target.terms.reshape(face.shape + (-1,))[..., c:c + 3].astype(np.float64)
        else:
            nf = interp(K.VN, 3)
            if scene.render.two_sided:
                back = fc[f, K.FFRONT] == 0
                nf = np.where(back[..., None], -nf, nf)
        normal_mats = np.stack([np.linalg.inv(x[:3, :3]).T for x in mats])
        nw = np.einsum("hwij,hwj->hwi", normal_mats[objs], nf)
        length = np.linalg.norm(nw, axis=-1, keepdims=True)
        nw = np.divide(nw, length, out=np.zeros_like(nw), where=length > 0)
        out["normal"] = mean(np.where(mask, nw, 0.0))
    return out
