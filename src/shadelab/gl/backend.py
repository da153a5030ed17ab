"""render_gl(scene): the OpenGL backend, through moderngl on a headless EGL context.

What runs where:
- CPU (shared with the CPU backend): the whole vertex stage, ``prepare.prepare`` (transforms,
  clip-space positions, normals/tangents in the lighting frame, lights and viewer carried into each
  object's frame, materials, texture atlas).  For flat shading the per-face colours
  (``shading.light_faces``) and for Gouraud the per-vertex colour parts (``shading.light_vertices``)
  are computed by the very same Numba functions the CPU backend uses.
- GL: clipping, rasterization (GL's own coverage rules), the depth test, perspective-correct
  interpolation, two-sided facing (``gl_FrontFacing``), the per-pixel diffuse-map sampling for
  Gouraud and Phong, and, for Phong shading, the whole per-pixel lighting (the GLSL chunks in
  chunks/, which mirror lighting.py / shading.py function for function, in float32).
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
        tangent_space=bool(prep.tangent_space) and prep.shading == PHONG,
        normal_maps=bool(prep.shading == PHONG and np.any(mats[:, NORMAL_MAP] >= 0)),
        diffuse_maps=bool(np.any(mats[:, DIFFUSE_MAP] >= 0)),
        n_lights=int(prep.lights.shape[1]))


def _f4(a) -> np.ndarray:
    return np.ascontiguousarray(a, np.float32)


def _vertex_attributes(prep, key: ShadingKey) -> dict[str, tuple[np.ndarray, str]]:
    """Per-vertex data of the drawn faces, expanded to 3 vertices per face: name -> (array, format)."""
    from .. import shading as sh
    from ..prepare import FLAT, GOURAUD
    faces = prep.faces[prep.draw]
    idx = faces.reshape(-1)
    attrs = {"in_clip": (_f4(prep.clip[idx]), "4f")}
    common = (prep.materials, prep.lights, prep.view, prep.dist_scale, prep.params, prep.tex_data, prep.tex_info)
    if prep.shading == FLAT:
        colors = np.zeros((len(prep.faces), 3))
        sh.light_faces(prep.p, prep.n, prep.tangents, prep.uv, prep.faces, prep.face_obj, prep.face_mat,
                       prep.face_front, *common, prep.two_sided, prep.tangent_space, prep.provoking, colors)
        attrs["in_color"] = (_f4(np.repeat(colors[prep.draw], 3, axis=0)), "3f")
    elif prep.shading == GOURAUD:
        for back, prefix in ((False, "in_"), (True, "in_b")):
            if back and not prep.two_sided:
                break
            parts = np.zeros((len(prep.p), 9))
            sh.light_vertices(prep.p, prep.n, prep.tangents, prep.uv, prep.vert_obj, prep.vert_mat, *common,
                              back, prep.tangent_space, parts)
            parts = parts[idx]
            attrs[prefix + "e"] = (_f4(parts[:, 0:3]), "3f")
            attrs[prefix + "ad"] = (_f4(parts[:, 3:6]), "3f")
            attrs[prefix + "s"] = (_f4(parts[:, 6:9]), "3f")
        attrs["in_uv"] = (_f4(prep.uv[idx]), "2f")
        attrs["in_mat"] = (np.ascontiguousarray(np.repeat(prep.face_mat[prep.draw], 3), np.int32), "1i")
    else:
        t = np.array(prep.tangents[idx], np.float64)
        t[:, 3] = np.repeat(prep.tangents[faces[:, 0], 3], 3)      # w from the face's first vertex
        attrs["in_p"] = (_f4(prep.p[idx]), "3f")
        attrs["in_n"] = (_f4(prep.n[idx]), "3f")
        attrs["in_t"] = (_f4(t), "4f")
        attrs["in_uv"] = (_f4(prep.uv[idx]), "2f")
        attrs["in_obj"] = (np.ascontiguousarray(np.repeat(prep.face_obj[prep.draw], 3), np.int32), "1i")
        attrs["in_mat"] = (np.ascontiguousarray(np.repeat(prep.face_mat[prep.draw], 3), np.int32), "1i")
    return attrs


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
            for name, (arr, fmt) in _vertex_attributes(prep, key).items():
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
