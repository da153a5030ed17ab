"""render_gl(scene): the OpenGL backend, through moderngl on a headless EGL context.

What runs where:
- CPU (shared with the CPU backend): the vertex stage, ``prepare.prepare`` (transforms, clip-space
  positions, normals/tangents in the lighting frame, lights and viewer carried into each object's
  frame, culling, the facing of each face, materials, texture atlas).  Then, geometry only, the
  surface point each vertex of the expanded (3 per face) triangle list is lit at: for flat shading
  the face's centroid, geometric normal, summed tangent and centroid uv (or its last vertex, for
  `provoking`), as ``shading.light_faces`` chooses them.  No lighting is evaluated on the CPU.
- GL, all the lighting, in the GLSL chunks of chunks/ (which mirror lighting.py / shading.py
  function for function, in float32): in the vertex shader for flat (once per face, the colour with
  its texel passed ``flat``) and Gouraud (per vertex: emission, ambient + diffuse and specular as
  three perspective-correct varyings), in the fragment shader for Phong (per pixel).  Also clipping,
  rasterization (GL's own coverage rules), the depth test, perspective-correct interpolation and
  the per-pixel diffuse-map sampling for Gouraud and Phong.  Two-sided lighting picks the back
  side from ``prep.face_front`` (the CPU's facing), not ``gl_FrontFacing``.
- CPU again: the resolve of the supersamples (``shading.resolve``: clamp each sample, box filter),
  from the raw float32 samples read back from the framebuffer.

The context is created once per process and reused; programs are cached per ShadingKey.
"""
from __future__ import annotations

import numpy as np

from ..errors import ShadelabError
from .program import ProgramCache, ShadingKey

NO_CONTEXT_HINT = ("install Mesa's EGL (apt-get install libegl1 libgl1-mesa-dri) "
                   "and moderngl (pip install 'shadelab[gl]')")

_state: dict = {}


def _create_context():
    """A standalone headless context (overridable in tests)."""
    import moderngl
    return moderngl.create_standalone_context(backend="egl", require=330)


def get_context():
    """The process's GL context and its program cache, made on first use."""
    if "ctx" not in _state:
        try:
            ctx = _create_context()
        except ImportError as e:
            raise ShadelabError(f"no OpenGL context: moderngl is not importable ({e}); "
                                + NO_CONTEXT_HINT, field="backend") from None
        except Exception as e:  # noqa: BLE001  (moderngl/glcontext raise plain Exceptions)
            reason = " ".join(str(e).split()) or type(e).__name__
            raise ShadelabError(f"no OpenGL context ({reason}): " + NO_CONTEXT_HINT, field="backend") from None
        _state["ctx"] = ctx
        _state["programs"] = ProgramCache(ctx)
    return _state["ctx"], _state["programs"]


def release_context() -> None:
    """Drop the cached context (the next render makes a new one)."""
    ctx = _state.pop("ctx", None)
    _state.pop("programs", None)
    if ctx is not None:
        try:
            ctx.release()
        except Exception:  # noqa: BLE001
            pass


def shading_key(prep) -> ShadingKey:
    from ..lighting import ATT_AMBIENT, BLINN, DIFFUSE_MAP, LOCAL_VIEWER, NORMAL_MAP
    from ..prepare import PHONG
    mats = prep.materials
    return ShadingKey(
        shading=int(prep.shading), blinn=bool(prep.params[BLINN]), local_viewer=bool(prep.params[LOCAL_VIEWER]),
        att_ambient=bool(prep.params[ATT_AMBIENT]), two_sided=bool(prep.two_sided),
        tangent_space=bool(prep.tangent_space),
        normal_maps=bool(prep.shading == PHONG and np.any(mats[:, NORMAL_MAP] >= 0)),
        diffuse_maps=bool(np.any(mats[:, DIFFUSE_MAP] >= 0)),
        n_lights=int(prep.lights.shape[1]))


def _f4(a) -> np.ndarray:
    return np.ascontiguousarray(a, np.float32)


def _vertex_attributes(prep) -> dict[str, tuple[np.ndarray, str]]:
    """Per-vertex data of the drawn faces, expanded to 3 vertices per face: name -> (array, format).

    Geometry only, no lighting: the surface point each vertex is lit at (in the lighting frame), in
    float64 here and rounded to float32 once.  phong and gouraud: each vertex's own data (phong takes
    the tangent's w from the face's first vertex).  flat: the same point on all 3 vertices, as
    shading.light_faces picks it (the centroid with the geometric normal, the summed tangent and the
    centroid's uv; or the last vertex for `provoking`), w from the face's first vertex.
    """
    from ..prepare import FLAT, PHONG
    faces = prep.faces[prep.draw]
    idx = faces.reshape(-1)
    if prep.shading == FLAT:
        i0, i1, i2 = faces[:, 0], faces[:, 1], faces[:, 2]
        if prep.provoking:
            p, n, t, uv = prep.p[i2], prep.n[i2], np.array(prep.tangents[i2], np.float64), prep.uv[i2]
        else:
            p0, p1, p2 = prep.p[i0], prep.p[i1], prep.p[i2]
            p = (p0 + p1 + p2) / 3.0
            n = np.cross(p1 - p0, p2 - p0)
            length = np.linalg.norm(n, axis=1, keepdims=True)    # unit before float32: no underflow
            n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
            t = prep.tangents[i0] + prep.tangents[i1] + prep.tangents[i2]
            uv = (prep.uv[i0] + prep.uv[i1] + prep.uv[i2]) / 3.0
        t[:, 3] = prep.tangents[i0, 3]
        p, n, t, uv = (np.repeat(a, 3, axis=0) for a in (p, n, t, uv))
    else:
        p, n, t, uv = prep.p[idx], prep.n[idx], np.array(prep.tangents[idx], np.float64), prep.uv[idx]
        if prep.shading == PHONG:
            t[:, 3] = np.repeat(prep.tangents[faces[:, 0], 3], 3)      # w from the face's first vertex
    back = np.logical_and(prep.two_sided, ~prep.face_front[prep.draw])

    def per_face_int(a):
        return np.ascontiguousarray(np.repeat(a, 3), np.int32), "1i"

    return {"in_clip": (_f4(prep.clip[idx]), "4f"), "in_p": (_f4(p), "3f"), "in_n": (_f4(n), "3f"),
            "in_t": (_f4(t), "4f"), "in_uv": (_f4(uv), "2f"), "in_obj": per_face_int(prep.face_obj[prep.draw]),
            "in_mat": per_face_int(prep.face_mat[prep.draw]), "in_back": per_face_int(back)}


def _table_texture(ctx, rows: np.ndarray, components: int = 1, dtype: str = "f4"):
    """A 2D texture holding one row per record (at least 1 x 1), read with texelFetch."""
    rows = np.asarray(rows)
    h = max(1, rows.shape[0])
    w = max(1, rows.shape[1] // components if rows.ndim > 1 and rows.shape[0] else 1)
    if h > _max_texture_size(ctx):
        raise ShadelabError(f"{h} light/material/texture records exceed this OpenGL's texture size limit "
                            f"({_max_texture_size(ctx)}); use fewer objects x lights or the CPU backend",
                            field="backend")
    data = np.zeros((h, w * components), np.float32 if dtype == "f4" else np.int32)
    if rows.size:
        data[:rows.shape[0], :rows.shape[1]] = rows
    tex = ctx.texture((w, h), components, data.tobytes(), dtype=dtype)
    tex.filter = (_nearest(), _nearest())
    return tex


def _nearest():
    import moderngl
    return moderngl.NEAREST


def _max_texture_size(ctx) -> int:
    return int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 4096))


def _atlas_texture(ctx, tex_data: np.ndarray):
    """The texel atlas (N, 3) as an RGB32F texture, texel k at (k % width, k // width)."""
    n = max(1, len(tex_data))
    limit = _max_texture_size(ctx)
    w = min(n, 4096 if n <= 4096 * limit else limit)
    h = -(-n // w)
    if h > limit:
        raise ShadelabError(f"the textures hold {n} texels, more than this OpenGL can store in one "
                            f"{limit}x{limit} texture; use smaller maps or the CPU backend", field="backend")
    data = np.zeros((h * w, 3), np.float32)
    data[:len(tex_data)] = tex_data
    tex = ctx.texture((w, h), 3, data.tobytes(), dtype="f4")
    tex.filter = (_nearest(), _nearest())
    return tex


def render_samples(prep):
    """Rasterize and shade prep on the GPU: (colour (H, W, 3) float32 unclamped, coverage (H, W) bool),
    row 0 at the top, H x W = prep.height x prep.width (the supersampled raster)."""
    import moderngl
    ctx, programs = get_context()
    key = shading_key(prep)
    W, H = int(prep.width), int(prep.height)
    owned = []
    try:
        color_rb = ctx.renderbuffer((W, H), components=4, dtype="f4")
        depth_rb = ctx.depth_renderbuffer((W, H))
        fbo = ctx.framebuffer(color_attachments=[color_rb], depth_attachment=depth_rb)
        owned += [color_rb, depth_rb, fbo]
        fbo.use()
        ctx.viewport = (0, 0, W, H)
        ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)   # culling: only prep.draw faces are drawn
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"            # at equal depth the earlier triangle stays
        ctx.front_face = "ccw"
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        if len(prep.draw):
            prog = programs.get(key)
            units = {"u_lights": (prep.lights.reshape(-1, prep.lights.shape[-1]), 1, "f4"),
                     "u_materials": (prep.materials, 1, "f4"),
                     "u_views": (np.concatenate([prep.view, prep.dist_scale[:, None]], 1), 4, "f4"),
                     "u_tex_info": (np.concatenate([prep.tex_info, np.zeros((len(prep.tex_info), 1))], 1)
                                    .astype(np.int32), 4, "i4")}
            for unit, name in enumerate(("u_lights", "u_materials", "u_views", "u_tex_info", "u_tex_data")):
                if name not in prog:
                    continue
                if name == "u_tex_data":
                    tex = _atlas_texture(ctx, prep.tex_data)
                else:
                    tex = _table_texture(ctx, *units[name])
                owned.append(tex)
                tex.use(location=unit)
                prog[name].value = unit
            if "u_global_ambient" in prog:
                from ..lighting import GLOBAL_AMBIENT
                prog["u_global_ambient"].value = tuple(float(x) for x in
                                                       prep.params[GLOBAL_AMBIENT:GLOBAL_AMBIENT + 3])
            content = []
            for name, (arr, fmt) in _vertex_attributes(prep).items():
                if name in prog:
                    buf = ctx.buffer(arr.tobytes())
                    owned.append(buf)
                    content.append((buf, fmt, name))
            vao = ctx.vertex_array(prog, content)
            owned.append(vao)
            vao.render(moderngl.TRIANGLES, vertices=3 * len(prep.draw))
        raw = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(H, W, 4)[::-1]
    finally:
        for obj in reversed(owned):
            obj.release()
    return np.ascontiguousarray(raw[..., :3]), raw[..., 3] > 0.5


def render_gl(scene) -> np.ndarray:
    """The scene rendered on the GPU: float32 (height, width, 3) linear in [0, 1], like the CPU path."""
    from ..prepare import prepare
    from ..shading import resolve
    get_context()               # fail early, before the CPU work, when there is no context
    prep = prepare(scene)
    color, covered = render_samples(prep)
    face = np.where(covered, 0, -1).astype(np.int32)
    out = np.empty((scene.image.height, scene.image.width, 3), np.float32)
    resolve(color, face, prep.background, prep.samples, out)
    return out
