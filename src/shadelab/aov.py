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
    """{name: float32 (height, width, C)} for the checked AOV names (terms.check_aovs)."""
    return image_and_aovs(scene, names, max_memory, image=False)[1]


def image_and_aovs(scene: Scene, names: tuple[str, ...], max_memory: int | None = None, image: bool = True):
    """(the image render_cpu gives, (height, width, 3) float32, or None where no frame was needed
    (or without `image`),
    {name: float32 (height, width, C)} for the checked AOV names (terms.check_aovs)).

    Colour terms: linear, unclamped, 0 where uncovered; with samples N the plain mean of the N x N
    samples.  Geometry terms: see terms.GEOMETRY_TERMS and teaching.md.  With one sample the colour
    terms are views (H, W, 3) of one (H, W, columns) buffer, not C-contiguous arrays.  A frame is
    rendered only for the colour terms (and Phong's normal, the kernels' own); the geometry terms
    take the fragments of one rasterization (the frame's faces where there is one)."""
    from .compile import KERNELS, ensure_compiled
    from .pipeline import check_memory, rasterize, render_frame
    from .prepare import prepare
    from .workspace import KEEP_BYTES, default
    phong = scene.render.shading == "phong"
    need_terms = any(T.is_color_term(n) for n in names) or ("normal" in names and phong)
    ws = default()          # (nothing returned is the workspace's: the terms have a buffer of their own)
    target = frame_image = None
    if need_terms:
        frame_image, prep, target = render_frame(scene, ws, max_memory, terms=True, image=image)
    else:
        prep = prepare(scene, ws)
        check_memory(scene, max_memory, len(prep.clip), len(prep.draw))
    frags = None
    if target is None or any(n_ in ("normal", "position", "depth", "uv") for n_ in names):
        ensure_compiled(KERNELS)
        frags = rasterize(prep, ws)
    face = target.face if target is not None else frags.face      # (H, W) at the raster size, -1 uncovered
    covered = face >= 0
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
        normal = None
        if "normal" in names and phong:     # the shading normal the kernels lit with (lighting frame)
            c = K.TERM_LIGHTS + 3 * len(scene.lights)
            normal = target.terms.reshape(face.shape + (-1,))[..., c:c + 3]
        out.update(_geometry(scene, prep, face, frags, normal, geometry, mean))
    ws.trim(KEEP_BYTES)
    return frame_image, {name: out[name] for name in names}


def _geometry(scene, prep, face, frags, normal, names, mean) -> dict:
    """The geometry AOVs (terms.GEOMETRY_TERMS) asked for, from the face ids (H, W) and, for normal,
    position, depth and uv, the fragments' barycentrics; normal: Phong's shading normals (H, W, 3)
    in the lighting frame, else None (then the interpolated vertex normals)."""
    n = prep.samples
    out = {}
    covered = face >= 0
    fc = prep.geometry.fc
    f = np.where(covered, face, 0)
    obj = np.where(covered, fc[f, K.FOBJ], -1)
    if "coverage" in names:
        out["coverage"] = mean(covered[..., None].astype(np.float32))
    if "face" in names:                  # the face's index in its object, at the first covered sample
        n_obj = len(scene.objects)
        starts = np.searchsorted(fc[:, K.FOBJ], np.arange(n_obj)) if len(fc) else np.zeros(n_obj, np.int64)
        out["face"] = T.first_covered(f - starts[np.maximum(obj, 0)], covered, n)
    if "object" in names:
        out["object"] = T.first_covered(obj, covered, n)
    rest = [x for x in names if x in ("normal", "position", "depth", "uv")]
    if not rest:
        return out
    b = frags.bary.astype(np.float64)
    vtx = prep.geometry.vtx
    corners = fc[f, :3]                                          # (H, W, 3) vertex rows

    def interp(col: int, width: int) -> np.ndarray:
        v = vtx[corners, col:col + width]                        # (H, W, 3, width)
        return np.einsum("hwk,hwkc->hwc", b, v)

    frame_p = interp(K.VP, 3)
    objs = np.maximum(obj, 0)
    mats = np.stack(tf.world_from_frames(scene)) if scene.objects else np.zeros((1, 4, 4))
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
        if normal is None:
            normal = interp(K.VN, 3)
            if scene.render.two_sided:
                back = fc[f, K.FFRONT] == 0
                normal = np.where(back[..., None], -normal, normal)
        out["normal"] = mean(np.where(mask, tf.normals_to_world(scene, normal, obj), 0.0))
    return out
