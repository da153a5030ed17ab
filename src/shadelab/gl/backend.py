"""render_gl(scene): the OpenGL backend, through moderngl on a headless EGL context.

What runs where:
- CPU (shared with the CPU backend): the vertex stage, ``prepare.prepare`` (transforms, clip-space
  positions, normals/tangents in the lighting frame, lights and viewer carried into each object's
  frame, culling, the facing of each face, materials, texture atlas).  Then, geometry only, the
  surface point each vertex of the expanded (3 per face) triangle list is lit at: for flat shading
  the face's centroid, geometric normal, summed tangent and centroid uv (or its last vertex, for
  `provoking`), as ``shading.light_faces`` chooses them.  No lighting is evaluated on the CPU.
- GL, all the lighting, in the GLSL chunks of chunks/ (which mirror kernels.py's shade_points and its
  helpers function for function, in float32): in the vertex shader for flat (once per face, the colour
  with its texel passed ``flat``) and Gouraud (per vertex: emission + specular and ambient + diffuse,
  which a geometry shader hands each fragment with one set of perspective-correct barycentrics, as
  kernels.gouraud_color interpolates them), in the fragment shader for Phong (per pixel).  The
  classic mistakes the kernels make (params[MISTAKES], set by prepare) are the uniform u_mistakes
  (mistakes.glsl; compiled in only for a scene with some mistake on); those made on the data arrive in
  the prepared arrays.  The term weights and the one light of a light<i> image (params[TERMS:],
  ONLY_LIGHT) are the uniforms u_terms and u_only_light of a `weighted` variant.  Also clipping,
  rasterization, the depth test, perspective-correct interpolation and the per-pixel texture
  sampling (by hand, with texelFetch: sample_texture.glsl) for Gouraud and Phong.  Two-sided
  lighting picks the back side from ``prep.face_front`` (the CPU's facing), not ``gl_FrontFacing``.
- Coverage is the contract's, not GL's default: positions are snapped on the CPU to the contract's
  1/256-pixel grid, GL draws the image upside down (its window y = the image's row, so its tie rule
  for pixel centres on an edge is the contract's top-left rule in the image's orientation) and its
  viewport is a guard band around the image, so GL does not clip triangles at the image's edges
  (window_clip, guard_viewport).
- CPU again, with 2 x 2 or more samples per pixel: the resolve (``kernels.resolve``: clamp each
  sample, box filter), straight from the raw float32 samples read back (alpha -1 = no face).  With one
  sample per pixel the fragment shader clamps (the uniform u_clamp_output) and the target is cleared to
  the clamped background, so the read-back rgb already is the image.
- Per-term images (render_gl_aovs, ../shared/spec/teaching.md).  Flat and Phong: the colour terms
  asked are numbered slots (color, the five terms, light<i>) of the image program's slots variant
  (term_slots.glsl), as many to a draw as 8 RGBA32F targets hold (10: every colour term of up to 4
  lights in one draw), `color` the image's own colour expression unclamped (so it clamps to the
  image's bits); each draw is cleared, drawn and read back only in the rows its faces can reach
  (raster_box), and only the targets holding an asked slot are read.  Gouraud (its terms ride per
  corner to the fragments, too many varyings for the slots): `color` a frame of the image's own
  program, the five terms one frame of its terms variant (TERMS_OUT, into six float targets), each
  light<i> a frame of the same variant with the weights and the one light as uniforms (u_terms,
  u_only_light).  The geometry terms one frame of the geometry program; box means in NumPy.

Lookup tables (lights per object, materials, views) are float32 rows repacked 4 fields to a texel, held
in uniform arrays when they fit a small budget (else RGBA32F textures); the ShadingKey also compiles in
what is known per scene (light types, one object / one material, no normal or diffuse maps, whole
specular exponents) so llvmpipe does not evaluate ruled-out branches under a mask.  The values are the
same float32 numbers; the specialised code may round the last bit differently (the 8-bit images of the
tests and the conformance metrics are unchanged).

What is kept between frames (all in ``_state``, freed by release_context):
- the context, and the programs per ShadingKey;
- the framebuffer and read-back arrays of the last raster size (another size replaces them);
- the last scene rendered (``_resident_for``): its prepared arrays and its vertex buffers, vertex
  array and tables on the GPU.  They are reused only for a Scene that compares equal (a frozen
  dataclass; meshes given as Mesh objects compare by identity) whose map files have the same size and
  mtime; scenes with meshes read from files or given as trimesh objects are never reused.  Any other
  scene replaces it.  Editing a Mesh's arrays in place is not detected (Mesh's own caches assume it
  does not happen).  Every frame still clears, draws and reads back.
"""
from __future__ import annotations

import numpy as np

from ..conventions import SUBPIXEL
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
    """Drop the cached context and everything on it (the next render makes a new one)."""
    try:
        _drop_scene()
        _release_target()
        _release_slot_target()
    except Exception:  # noqa: BLE001
        _state.pop("scene", None)
        _state.pop("target", None)
        _state.pop("slots", None)
    ctx = _state.pop("ctx", None)
    _state.pop("programs", None)
    if ctx is not None:
        try:
            ctx.release()
        except Exception:  # noqa: BLE001
            pass


def _f4(a) -> np.ndarray:
    return np.ascontiguousarray(a, np.float32)


def guard_viewport(width: int, height: int, max_dims: tuple[int, int] = (16384, 16384)) -> tuple[int, int, int, int]:
    """The GL viewport (x0, y0, w, h) for a width x height raster: a guard band around the image.

    GL clips triangles against the viewport's edges, and a clipped triangle's new vertices land off the
    sub-pixel grid, which moves its edges (and so which triangle owns a pixel centre on them).  The CPU
    clips in x, y only far outside the image (its guard band), so here the viewport is as large as GL
    allows (a power of two per axis, at most max_dims = GL_MAX_VIEWPORT_DIMS) with the image in its
    middle: x0 = -((w - width) // 2) <= 0, and the framebuffer, width x height, still only holds the
    image.  Where the raster is wider than the largest power of two, the viewport is the raster itself.
    """
    def axis(n: int, limit: int) -> tuple[int, int]:
        size = 1 << (max(int(limit), 1).bit_length() - 1)       # the largest power of two <= limit
        if size < n:
            return 0, n
        return -((size - n) // 2), size

    x0, w = axis(width, max_dims[0])
    y0, h = axis(height, max_dims[1])
    return x0, y0, w, h


def window_clip(clip: np.ndarray, width: int, height: int, viewport: tuple[int, int, int, int]) -> np.ndarray:
    """prepare's clip-space positions (V, 4) -> the clip-space positions GL is given (V, 4), float64.

    The contract's screen space (conventions.py): x_s = (x/w + 1) W / 2, y_s = (1 - y/w) H / 2, y down,
    row 0 at the top, W x H = width x height (the raster, samples included); vertices snapped to
    X = floor(x_s * SUBPIXEL + 0.5) / SUBPIXEL, Y likewise.  GL's window space is made the same as
    that screen space: GL window y = y_s (the image is drawn upside down by GL's bottom-left-origin
    rule, so the framebuffer's first row in memory is the image's row 0, and GL's own tie rule for
    centres on an edge becomes the contract's top-left rule), and the viewport is ``viewport`` (see
    guard_viewport), so GL window x = x_s too.

    Every vertex goes through the linear map of clip space that does this (z and w unchanged, so GL's
    near/far clipping, depth and perspective-correct interpolation are those of prepare's positions).
    A vertex with w > 0 and a snapped position within the viewport is then moved onto the snapped
    point at its own w.  With the viewport's size a power of two, each snapped position is a short
    binary fraction in NDC, so GL's own 1/256 snapping gives back X, Y (up to the rounding of the
    division by w, far under half a sub-pixel)."""
    x0, y0, vw, vh = viewport
    clip = np.asarray(clip, np.float64)
    w = np.ascontiguousarray(clip[:, 3])
    out = np.empty((len(clip), 4))
    out[:, 2:] = clip[:, 2:]
    snap = w > 0
    snapped = []
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for axis, size, origin, extent, sign in ((0, width, x0, vw, 1.0), (1, height, y0, vh, -1.0)):
            c = np.ascontiguousarray(clip[:, axis])
            half = 0.5 * extent
            # GL: window = (c'/w + 1) half + origin must be the contract's (sign c/w + 1) size / 2
            out[:, axis] = ((sign * c + w) * (0.5 * size) - (origin + half) * w) / half
            # the snapped point in sub-pixels, then in the viewport's NDC (exact: short binary fractions)
            sub = c / w
            sub *= sign
            sub += 1.0
            sub *= 0.5 * size * SUBPIXEL
            sub += 0.5
            np.floor(sub, out=sub)
            sub -= (origin + half) * SUBPIXEL
            sub /= half * SUBPIXEL
            snap &= np.abs(sub) <= 1.0
            snapped.append(sub)
        for axis, sub in enumerate(snapped):
            sub *= w
            np.copyto(out[:, axis], sub, where=snap)
    return out


def _repeat_reduced(uv: np.ndarray) -> np.ndarray:
    """Texture coordinates (D, k, 2) of D faces' k corners, less the whole part of each face's first
    corner (float64 -> float32).  Maps repeat with period 1, so the contract's sample is the same;
    the float32 the shaders interpolate and scale by the map's size then stays near 0, where it
    holds a texel position to ~1e-6 of a texel however far the mesh's uvs run from 0."""
    uv = np.asarray(uv, np.float64)
    return _f4(uv - np.floor(uv[:, :1, :]))


def _vertex_attributes(prep, viewport: tuple[int, int, int, int]) -> dict[str, tuple[np.ndarray, str]]:
    """Per-vertex data of the drawn faces, expanded to 3 vertices per face: name -> (array, format).

    Geometry only, no lighting: the surface point each vertex is lit at (in the lighting frame), in
    float64 here and rounded to float32 once.  phong and gouraud: each vertex's own data (phong takes
    the tangent's w from the face's first vertex).  flat: the same point on all 3 vertices, as
    shading.light_faces picks it (the centroid with the geometric normal, the summed tangent and the
    centroid's uv; or the last vertex for `provoking`), w from the face's first vertex.
    in_clip: window_clip's positions for viewport; in_uv: reduced per face (_repeat_reduced).
    """
    from ..lighting import DIFFUSE_MAP, NORMAL_MAP
    from ..prepare import FLAT, PHONG
    faces = prep.faces[prep.draw]
    idx = faces.reshape(-1)
    D = len(faces)
    mats = prep.materials
    any_normal_map = bool(np.any(mats[:, NORMAL_MAP] >= 0))
    uses_uv = any_normal_map or bool(np.any(mats[:, DIFFUSE_MAP] >= 0))
    uses_tangents = bool(prep.tangent_space) or any_normal_map
    # the shaders read uv only where a map is, tangents only for a normal map or tangent space; give
    # them defined rows otherwise
    if uses_tangents:
        tangents = prep.tangents
    else:
        tangents = np.tile(np.array([0.0, 0.0, 0.0, 1.0]), (len(prep.p), 1))
    uv_all = prep.uv if uses_uv else None
    if prep.shading == FLAT:
        i0, i1, i2 = faces[:, 0], faces[:, 1], faces[:, 2]
        if prep.provoking:
            p, n, t = prep.p[i2], prep.n[i2], np.array(tangents[i2], np.float64)
            uv = uv_all[i2] if uv_all is not None else None
        else:
            p0, p1, p2 = prep.p[i0], prep.p[i1], prep.p[i2]
            p = (p0 + p1 + p2) / 3.0
            n = np.cross(p1 - p0, p2 - p0)
            length = np.linalg.norm(n, axis=1, keepdims=True)    # unit before float32: no underflow
            n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
            t = tangents[i0] + tangents[i1] + tangents[i2]
            uv = (uv_all[i0] + uv_all[i1] + uv_all[i2]) / 3.0 if uv_all is not None else None
        t[:, 3] = tangents[i0, 3]
        uv = _repeat_reduced(uv[:, None, :])[:, 0] if uv is not None else np.zeros((D, 2), np.float32)
        p, n, t, uv = (np.repeat(_f4(a), 3, axis=0) for a in (p, n, t, uv))
    else:
        # rounded to float32 per vertex, then gathered per face corner (the same values, less work)
        p, n = (np.take(_f4(a), idx, axis=0) for a in (prep.p, prep.n))
        t = np.take(_f4(tangents), idx, axis=0)
        if prep.shading == PHONG:
            t[:, 3] = np.repeat(_f4(tangents[faces[:, 0], 3]), 3)      # w from the face's first vertex
        if uv_all is not None:
            uv = _repeat_reduced(np.take(uv_all, faces, axis=0)).reshape(-1, 2)
        else:
            uv = np.zeros((3 * D, 2), np.float32)
    back = ~prep.face_front[prep.draw] if prep.two_sided else np.zeros(D, bool)

    def per_face_int(a):
        return np.ascontiguousarray(np.repeat(a, 3), np.int32), "1i"

    # per vertex (each snapped once), then gathered per face corner as float32
    clip = _f4(window_clip(prep.clip, int(prep.width), int(prep.height), viewport))
    return {"in_clip": (np.take(clip, idx, axis=0), "4f"), "in_p": (p, "3f"), "in_n": (n, "3f"),
            "in_t": (t, "4f"), "in_uv": (uv, "2f"), "in_obj": per_face_int(prep.face_obj[prep.draw]),
            "in_mat": per_face_int(prep.face_mat[prep.draw]), "in_back": per_face_int(back)}


def _geometry_attributes(scene, prep) -> dict[str, tuple[np.ndarray, str]]:
    """Per-vertex data of the geometry AOVs' program, expanded to 3 vertices per drawn face (the
    order of _vertex_attributes; its in_clip buffer is shared): name -> (array, format).

    Each vertex's own data, whatever the shading mode: in_p the position carried into world space
    (transforms.world_from_frames, in float64), in_depth = -z_eye; in_n, in_t the normal and tangent in the
    lighting frame (w of the face's first vertex; the shader's normal goes to world space in
    render_gl_aovs); in_uv (reduced per face, for the normal map) and in_uv_aov (as given); per face
    in_face (its index in its object, as float), in_obj, in_mat, in_back."""
    from .. import transforms as tf
    faces = prep.faces[prep.draw]
    idx = faces.reshape(-1)
    V, O = len(prep.p), len(scene.objects)
    normal_maps = prep.shading == 2 and bool(np.any(prep.materials[:, 14] >= 0))   # PHONG, NORMAL_MAP
    p = np.empty((V, 3))
    mats = tf.world_from_frames(scene)
    same = all(m is mats[0] for m in mats)
    bounds = [(0, V)] if same else [tuple(np.searchsorted(prep.vert_obj, (o, o + 1))) for o in range(O)]
    for o, (lo, hi) in enumerate(bounds):
        m = mats[o]
        p[lo:hi] = prep.p[lo:hi] @ m[:3, :3].T + m[:3, 3]
    view = tf.view_from_world(scene.camera)
    depth = -(p @ view[2, :3] + view[2, 3])
    if normal_maps:
        tc = np.take(_f4(prep.tangents), idx, axis=0)
        tc[:, 3] = np.repeat(_f4(prep.tangents[faces[:, 0], 3]), 3)         # w from the face's first vertex
    else:
        tc = np.tile(np.array([0.0, 0.0, 0.0, 1.0], np.float32), (len(idx), 1))
    uv_faces = np.take(prep.uv, faces, axis=0)
    uv = _repeat_reduced(uv_faces).reshape(-1, 2) if normal_maps else np.zeros((3 * len(faces), 2), np.float32)
    face_obj = prep.face_obj[prep.draw]
    first = np.searchsorted(prep.face_obj, np.arange(O))          # each object's first face row
    local = (prep.draw - first[face_obj]).astype(np.float32)
    back = ~prep.face_front[prep.draw] if prep.two_sided else np.zeros(len(faces), bool)

    def per_face_int(a):
        return np.ascontiguousarray(np.repeat(a, 3), np.int32), "1i"

    return {"in_p": (np.take(_f4(p), idx, axis=0), "3f"), "in_n": (np.take(_f4(prep.n), idx, axis=0), "3f"),
            "in_t": (tc, "4f"), "in_uv": (uv, "2f"), "in_uv_aov": (_f4(uv_faces.reshape(-1, 2)), "2f"),
            "in_depth": (np.take(_f4(depth), idx), "1f"), "in_face": (np.repeat(local, 3), "1f"),
            "in_obj": per_face_int(face_obj), "in_mat": per_face_int(prep.face_mat[prep.draw]),
            "in_back": per_face_int(back)}


# RGBA texel layouts of a material / light row (the chunks material.glsl and light.glsl read them):
# each texel is 4 fields of the packed row, -1 = a zero pad.
def _texel_layout():
    from ..lighting import DIFFUSE_MAP, KA, KD, KE, KS, NORMAL_MAP, SHININESS
    from ..lights import AMB, ATT, COS_CUTOFF, DIF, DIR, POS, SPE, SPOT_EXP, TYPE
    mat = [KA, KA + 1, KA + 2, SHININESS, KD, KD + 1, KD + 2, DIFFUSE_MAP,
           KS, KS + 1, KS + 2, NORMAL_MAP, KE, KE + 1, KE + 2, -1]
    light = [POS, POS + 1, POS + 2, TYPE, DIR, DIR + 1, DIR + 2, COS_CUTOFF, AMB, AMB + 1, AMB + 2, SPOT_EXP,
             DIF, DIF + 1, DIF + 2, -1, SPE, SPE + 1, SPE + 2, -1, ATT, ATT + 1, ATT + 2, -1]
    return np.array(mat), np.array(light)


def _repack(rows: np.ndarray, layout: np.ndarray) -> np.ndarray:
    """rows (R, fields) -> (R, len(layout)): column k is field layout[k], or 0 where layout[k] < 0."""
    rows = np.asarray(rows, np.float64)
    out = rows[:, np.maximum(layout, 0)]
    out[:, layout < 0] = 0.0
    return out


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


def _max_viewport(ctx) -> tuple[int, int]:
    """GL_MAX_VIEWPORT_DIMS, kept within GL_VIEWPORT_BOUNDS_RANGE (a centred viewport of size s starts
    at -s/2): what guard_viewport may use."""
    info = ctx.info
    dims = info.get("GL_MAX_VIEWPORT_DIMS") or (4096, 4096)
    bounds = info.get("GL_VIEWPORT_BOUNDS_RANGE") or (-2 * dims[0], 2 * dims[0])
    reach = 2 * int(min(-bounds[0], bounds[1]))
    return min(int(dims[0]), reach), min(int(dims[1]), reach)


def check_raster(ctx, scene) -> None:
    """Refuse (naming the file and field) a raster, image size times samples, wider or taller than this
    OpenGL's framebuffers and viewports can be (GL_MAX_RENDERBUFFER_SIZE, GL_MAX_VIEWPORT_DIMS)."""
    rb = int(ctx.info.get("GL_MAX_RENDERBUFFER_SIZE") or 4096)
    im = scene.image
    for name, size, dim in zip(("width", "height"), (im.width, im.height), _max_viewport(ctx)):
        limit = min(rb, dim)
        if size * im.samples > limit:
            raise ShadelabError(f"{size} x {im.samples} samples = {size * im.samples} pixels, more than this OpenGL's "
                                f"largest framebuffer ({limit}); use fewer samples, a smaller image or the CPU "
                                "backend", file=scene.source, field=f"image.{name}")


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


def _pow2(n: int) -> int:
    return 1 << max(0, int(n) - 1).bit_length()


def _uniform_budget(ctx) -> int:
    """vec4s of uniform storage the tables may take in each stage (well under what GL guarantees)."""
    info = ctx.info
    have = min(int(info.get("GL_MAX_VERTEX_UNIFORM_VECTORS", 256)), int(info.get("GL_MAX_FRAGMENT_UNIFORM_VECTORS", 256)))
    return min(1024, have - 64)


def _tables(prep) -> dict[str, np.ndarray]:
    """The per-object / per-material lookup tables, float32, one row per record (texel layouts above)."""
    mat_layout, light_layout = _texel_layout()
    return {"lights": _f4(_repack(prep.lights.reshape(-1, prep.lights.shape[-1]), light_layout)),
            "materials": _f4(_repack(prep.materials, mat_layout)),
            "views": _f4(np.concatenate([prep.view, prep.dist_scale[:, None]], 1))}


def shading_key(prep, uniform_budget: int = 0) -> ShadingKey:
    """The program for prep.  uniform_budget: vec4s the tables may take as uniform arrays (0: textures)."""
    from ..kernels import MISTAKES
    from ..lighting import ATT_AMBIENT, BLINN, DIFFUSE_MAP, LOCAL_VIEWER, NORMAL_MAP, SHININESS
    from ..lights import TYPE
    from ..prepare import PHONG
    mats = prep.materials
    shin = mats[:, SHININESS].astype(np.float32)       # the exponent as the shaders see it
    n_obj, n_lights = int(prep.lights.shape[0]), int(prep.lights.shape[1])
    light_rows, mat_rows, view_rows = _pow2(6 * n_obj * n_lights), _pow2(4 * len(mats)), _pow2(n_obj)
    uniform = light_rows + mat_rows + view_rows <= uniform_budget
    return ShadingKey(
        shading=int(prep.shading), blinn=bool(prep.params[BLINN]), local_viewer=bool(prep.params[LOCAL_VIEWER]),
        att_ambient=bool(prep.params[ATT_AMBIENT]), two_sided=bool(prep.two_sided),
        tangent_space=bool(prep.tangent_space),
        normal_maps=bool(prep.shading == PHONG and np.any(mats[:, NORMAL_MAP] >= 0)),
        diffuse_maps=bool(np.any(mats[:, DIFFUSE_MAP] >= 0)),
        n_lights=n_lights, uniform_tables=uniform,
        light_rows=light_rows if uniform else 0, mat_rows=mat_rows if uniform else 0,
        view_rows=view_rows if uniform else 0, one_object=n_obj == 1, one_material=len(mats) == 1,
        light_types=tuple(int(t) for t in prep.lights[0, :, TYPE]) if n_obj else (0,) * n_lights,
        int_shininess=bool(np.all((shin >= 0) & (shin <= 4096) & (shin == np.floor(shin)))),
        mistakes=int(prep.params[MISTAKES]) != 0)


class _Resident:
    """What one prepared scene leaves on the GPU: its program, the vertex buffers and their vertex
    array, and the lookup tables (as textures, or as arrays written into the program's uniforms).
    Built once per prepared scene and reused for its later frames; release() frees it.  The geometry
    AOVs' program and vertex array (geometry_vao) are made on first use and kept with it."""

    UNITS = ("u_lights", "u_materials", "u_views", "u_tex_info", "u_tex_data")
    ARRAYS = {"u_light_rows": "lights", "u_material_rows": "materials", "u_view_rows": "views"}

    def __init__(self, ctx, programs, prep):
        self.ctx, self.programs = ctx, programs
        self.prep = prep
        self.key = shading_key(prep, _uniform_budget(ctx))
        self.owned = []
        self.vao = None
        self.geo = None             # (program, vertex array) of the geometry AOVs, made on first use
        self.units = {}             # sampler name -> (unit, texture), made for the first program that reads it
        self._box = None            # raster_box, made on first use
        self.n_vertices = 3 * len(prep.draw)
        self.viewport = guard_viewport(int(prep.width), int(prep.height), _max_viewport(ctx))
        if not self.n_vertices:
            return
        self.prog = prog = programs.get(self.key)
        self.tables = _tables(prep)
        from ..kernels import MISTAKES
        from ..lighting import GLOBAL_AMBIENT
        self.global_ambient = tuple(float(x) for x in prep.params[GLOBAL_AMBIENT:GLOBAL_AMBIENT + 3])
        self.mistakes = int(prep.params[MISTAKES])
        # non-indexed, 3 vertices per face: on llvmpipe an indexed draw of the same triangles was slower
        # (1M-triangle sphere: ~1.5x the draw time), and flat / two-sided need per-face data anyway
        self.buffers = {}           # attribute name -> (buffer, format), shared by the programs' variants
        for name, (arr, fmt) in _vertex_attributes(prep, self.viewport).items():
            if name in prog:
                buf = ctx.buffer(arr)
                self.owned.append(buf)
                self.buffers[name] = (buf, fmt)
        self.clip_buffer = self.buffers["in_clip"][0]
        self.vao = self._vertex_array(prog)
        self.uniforms = self._uniform_arrays(prog)
        self.variants = {}          # ShadingKey -> (program, vertex array, uniform arrays): the terms program

    def raster_box(self) -> tuple[int, int, int, int]:
        """(x, y, w, h): a rectangle of the raster (x = column, y = row, the GL window's) that holds every
        sample the drawn faces can cover, from their vertices' screen positions (conventions' x_s, y_s),
        one pixel wider on each side (snapping moves a vertex by at most half a sub-pixel); the whole
        raster when some drawn vertex has w <= 0 (clipped at the near plane, its triangle's extent is
        not its corners'); (0, 0, 0, 0) when nothing is drawn.  Made once per prepared scene."""
        if self._box is None:
            prep = self.prep
            W, H = int(prep.width), int(prep.height)
            idx = np.unique(prep.faces[prep.draw].reshape(-1))
            if not len(idx):
                self._box = (0, 0, 0, 0)
                return self._box
            clip = np.asarray(prep.clip, np.float64)[idx]
            w = clip[:, 3]
            if not np.all(w > 0) or not np.all(np.isfinite(clip)):
                self._box = (0, 0, W, H)
                return self._box
            xs = (clip[:, 0] / w + 1.0) * (0.5 * W)
            ys = (1.0 - clip[:, 1] / w) * (0.5 * H)
            x0 = int(min(max(np.floor(xs.min()) - 1, 0), W))
            x1 = int(min(max(np.ceil(xs.max()) + 1, 0), W))
            y0 = int(min(max(np.floor(ys.min()) - 1, 0), H))
            y1 = int(min(max(np.ceil(ys.max()) + 1, 0), H))
            self._box = (x0, y0, x1 - x0, y1 - y0)
        return self._box

    def _vertex_array(self, prog):
        vao = self.ctx.vertex_array(prog, [(buf, fmt, name) for name, (buf, fmt) in self.buffers.items()
                                           if name in prog])
        self.owned.append(vao)
        return vao

    def _variant(self, **changes):
        """(program, vertex array, uniform arrays) of the image's program with key fields changed
        (terms=True: the per-term images' program), made on first use."""
        import dataclasses
        key = dataclasses.replace(self.key, **changes)
        if key not in self.variants:
            prog = self.programs.get(key)
            self.variants[key] = (prog, self._vertex_array(prog), self._uniform_arrays(prog))
        return self.variants[key]

    def _uniform_arrays(self, prog) -> dict[str, bytes]:
        """The small tables as prog's uniform arrays: name -> float32 bytes (rewritten at every draw:
        programs are shared between scenes)."""
        out = {}
        if not self.key.uniform_tables:
            return out
        for name, table in self.ARRAYS.items():
            if name in prog:
                n = prog[name].array_length          # the active length (the compiler may trim unused tail)
                data = np.zeros((n, 4), np.float32)
                flat = self.tables[table].reshape(-1, 4)[:n]
                data[:len(flat)] = flat
                out[name] = data.tobytes()
        return out

    def _texture(self, name: str):
        """(unit, texture) of the table or atlas sampler `name`, made on first use."""
        if name not in self.units:
            prep = self.prep
            if name == "u_tex_data":
                tex = _atlas_texture(self.ctx, prep.tex_data)
            elif name == "u_tex_info":
                info = np.concatenate([prep.tex_info, np.zeros((len(prep.tex_info), 1))], 1).astype(np.int32)
                tex = _table_texture(self.ctx, info, 4, "i4")
            else:
                tex = _table_texture(self.ctx, self.tables[name[2:]], 4, "f4")
            self.owned.append(tex)
            self.units[name] = (self.UNITS.index(name), tex)
        return self.units[name]

    def _bind(self, prog, uniforms: dict[str, bytes]) -> None:
        for name in self.UNITS:
            if name in prog:
                unit, tex = self._texture(name)
                tex.use(location=unit)
                prog[name].value = unit
        for name, data in uniforms.items():
            prog[name].write(data)

    def draw(self, terms=(1.0, 1.0, 1.0, 1.0, 1.0), only_light: int = -1, clamp: bool = False,
             terms_out: bool = False, slots: tuple[int, int] | None = None):
        """Draw the image's program.  terms: the weights of emission, global ambient, ambient, diffuse
        and specular (kernels' params[TERMS:]); only_light: -1 every light, else that one alone (a
        light<i> image); clamp: the fragment shader clamps the colour to [0, 1] (one sample per pixel);
        terms_out: the per-term images' variant, which writes the five terms to targets 1-5 too and
        has the weights and the one light as uniforms (`weighted`: other weights or one light use it
        too); slots = (first, count): the slots variant (flat, Phong; term_slots.glsl), the image's
        program that writes the colour term slots first .. first + count - 1 packed into its targets."""
        import moderngl
        if self.vao is None:
            return
        if slots is not None:
            prog, vao, uniforms = self._variant(slot_first=int(slots[0]), slot_count=int(slots[1]))
        elif terms_out or tuple(terms) != (1, 1, 1, 1, 1) or only_light >= 0:
            # one variant for the per-term and the per-light images: fewer programs to compile
            prog, vao, uniforms = self._variant(terms=True, weighted=True)
        else:
            prog, vao, uniforms = self.prog, self.vao, self.uniforms
        self._bind(prog, uniforms)
        if "u_global_ambient" in prog:
            prog["u_global_ambient"].value = self.global_ambient
        if "u_terms" in prog:
            n = prog["u_terms"].array_length
            prog["u_terms"].value = tuple(float(w) for w in terms)[:n]
        if "u_only_light" in prog:
            prog["u_only_light"].value = int(only_light)
        if "u_mistakes" in prog:
            prog["u_mistakes"].value = self.mistakes
        if "u_clamp_output" in prog:
            prog["u_clamp_output"].value = 1 if clamp else 0
        vao.render(moderngl.TRIANGLES, vertices=self.n_vertices)

    def geometry_vao(self, scene):
        """(program, vertex array) of the geometry AOVs for this prepared scene (made on first use)."""
        if self.geo is None:
            import dataclasses
            prog = self.programs.get(dataclasses.replace(self.key, geometry=True))
            content = [(self.clip_buffer, "4f", "in_clip")]
            for name, (arr, fmt) in _geometry_attributes(scene, self.prep).items():
                if name in prog:
                    buf = self.ctx.buffer(arr)
                    self.owned.append(buf)
                    content.append((buf, fmt, name))
            vao = self.ctx.vertex_array(prog, content)
            self.owned.append(vao)
            self.geo = (prog, vao, self._uniform_arrays(prog))
        return self.geo[0], self.geo[1]

    def draw_geometry(self, scene):
        import moderngl
        if self.vao is None:
            return
        prog, vao = self.geometry_vao(scene)
        self._bind(prog, self.geo[2])
        vao.render(moderngl.TRIANGLES, vertices=self.n_vertices)

    def release(self):
        for obj in reversed(self.owned):
            obj.release()
        self.owned = []
        self.units = {}
        self.vao = None
        self.geo = None
        self.variants = {}


def _target(ctx, W: int, H: int):
    """The framebuffer (RGBA32F colour + depth) of size W x H and a read-back array for it, kept
    across frames of that size (a frame of another size replaces them)."""
    fb = _state.get("target")
    if fb is not None and fb[0] == (W, H):
        return fb[1]
    _release_target()
    color_rb = ctx.renderbuffer((W, H), components=4, dtype="f4")
    depth_rb = ctx.depth_renderbuffer((W, H))
    fbo = ctx.framebuffer(color_attachments=[color_rb], depth_attachment=depth_rb)
    _state["target"] = ((W, H), fbo, (fbo, depth_rb, color_rb), np.empty((H, W, 4), np.float32),
                        np.empty((H, W, 3), np.float32))
    return fbo


def _release_target():
    fb = _state.pop("target", None)
    if fb is not None:
        for obj in fb[2]:
            obj.release()


def _begin(ctx, fbo, resident: _Resident, clear, box=None) -> None:
    """Bind fbo with the contract's raster state (the guard band viewport, no culling or blending, the
    depth test keeping the earlier triangle at equal depth) and clear it to `clear` (rgba) and depth 1.
    box = (x, y, w, h): clear and draw that window rectangle only (fbo's scissor; y = image row)."""
    import moderngl
    fbo.scissor = box
    fbo.use()
    ctx.viewport = resident.viewport       # the guard band; GL window y = image row (window_clip)
    ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)   # culling: only prep.draw faces are drawn
    ctx.enable(moderngl.DEPTH_TEST)
    ctx.depth_func = "<"            # at equal depth the earlier triangle stays
    ctx.front_face = "ccw"
    # flat varyings come from a triangle's last vertex: flat's face data rides on all three, but
    # gouraud_geometry.glsl writes its flat outputs at the last vertex only
    ctx.provoking_vertex = moderngl.LAST_VERTEX_CONVENTION
    fbo.clear(*(float(c) for c in clear), depth=1.0, viewport=box)


def _draw(prep, resident: _Resident, clamp: bool) -> np.ndarray:
    """Clear, draw and read back: the raw samples (H, W, 4) float32, a view with row 0 at the top;
    rgb = the unclamped linear colour, alpha = 1 where a face covers the sample and -1 where none does
    (the sign test kernels.resolve makes on its face array).  With clamp (one sample per pixel) only
    (H, W, 3) rgb: the colour clamped to [0, 1], the clamped background where no face is, which is
    what kernels.resolve makes of one sample.  The returned view lives until the next frame of this
    size (it is the framebuffer's reused read-back buffer)."""
    ctx, _ = get_context()
    W, H = int(prep.width), int(prep.height)
    fbo = _target(ctx, W, H)
    bg = np.clip(prep.background, 0.0, 1.0).astype(np.float32)     # resolve's clamped background
    _begin(ctx, fbo, resident, (bg[0], bg[1], bg[2], -1.0))
    resident.draw(clamp=clamp)
    if clamp:       # the colour target is the image: rgb only
        raw = _state["target"][4]
        fbo.read_into(raw, components=3, dtype="f4")
        return raw
    raw = _state["target"][3]
    fbo.read_into(raw, components=4, dtype="f4")
    return raw


# ---------------------------------------------------------------- the scene cache
def _file_stamp(path) -> tuple:
    import os
    try:
        st = os.stat(path)
        return (path, st.st_size, st.st_mtime_ns)
    except (OSError, ValueError, TypeError):
        return (path, None)


def _cache_token(scene):
    """A key under which the scene's prepared arrays and GPU data may be reused, or None (never reuse).

    Reused only while the Scene compares equal (a frozen dataclass: every field; meshes given as
    shadelab.Mesh objects by identity) and every map file it names has the same size and mtime.
    Scenes with meshes read from files or given as trimesh objects (mutable) are never reused.
    A Mesh is taken to be unchanged while it is the same object (as Mesh's own caches assume:
    its arrays are not edited in place)."""
    from ..mesh import Mesh
    stamps = []
    for obj in scene.objects:
        mats = [obj.material]
        if obj.primitive is None:
            if not isinstance(obj.mesh, Mesh):
                return None
            if obj.material is None:
                mats += list(obj.mesh.materials)
        for m in mats:
            if m is not None:
                for p in (m.diffuse_map, m.normal_map):
                    if p:
                        stamps.append(_file_stamp(p))
    try:
        hash(scene)
    except TypeError:
        return None
    return (scene, tuple(stamps))


def _resident_for(scene):
    """(prep, _Resident) for scene: the previous frame's when its cache token matches, else new
    (the previous scene's GPU data is released first: one scene is kept at a time)."""
    from ..prepare import prepare
    ctx, programs = get_context()
    token = _cache_token(scene)
    cached = _state.get("scene")
    if cached is not None and token is not None and cached[0] == token:
        return cached[1].prep, cached[1]
    _drop_scene()
    prep = prepare(scene)
    resident = _Resident(ctx, programs, prep)
    if token is None:
        return prep, resident
    _state["scene"] = (token, resident)
    return prep, resident


def _drop_scene():
    cached = _state.pop("scene", None)
    if cached is not None:
        cached[1].release()


def render_gl(scene) -> np.ndarray:
    """The scene rendered on the GPU: float32 (height, width, 3) linear in [0, 1], like the CPU path.

    The last scene rendered stays resident (prepared arrays, vertex buffers, tables; see _cache_token
    for when it is reused), and so does the framebuffer of the last size; every frame still clears,
    draws and reads back, and resolves the supersamples (with one sample per pixel the fragment shader
    clamps, the clear colour is the clamped background, and the read-back rgb is the image)."""
    from .. import kernels, threads
    ctx, _ = get_context()      # fail early, before the CPU work, when there is no context
    check_raster(ctx, scene)
    prep, resident = _resident_for(scene)
    clamp = prep.samples == 1
    try:
        raw = _draw(prep, resident, clamp)
    finally:
        if _state.get("scene", (None, None))[1] is not resident:
            resident.release()
    out = np.empty((scene.image.height, scene.image.width, 3), np.float32)
    if clamp:
        np.copyto(out, raw)             # one sample per pixel, clamped on the GPU: already the image
    else:
        # straight from the read-back samples: alpha < 0 marks the uncovered ones (resolve's face < 0)
        # (as the CPU's arrays: resolve is compiled for those types once)
        color = np.ascontiguousarray(raw[..., :3])
        face = np.where(raw[..., 3] < 0, -1, 0).astype(np.int32)
        threads.run(kernels.resolve, (color, face, prep.background, prep.samples, out),
                    threads.workers_for(out.shape[0], 16))
    return out


# ---------------------------------------------------------------- per-term images (AOVs)
#: the colour terms' weights of emission, global ambient, ambient, diffuse, specular (kernels' params[TERMS:])
TERM_WEIGHTS = {"emission": (1, 0, 0, 0, 0), "global_ambient": (0, 1, 0, 0, 0), "ambient": (0, 0, 1, 0, 0),
                "diffuse": (0, 0, 0, 1, 0), "specular": (0, 0, 0, 0, 1), "color": (1, 1, 1, 1, 1)}
LIGHT_WEIGHTS = (0, 0, 1, 1, 1)
#: the terms the terms program writes to its targets 1-5, in order (fragment_main.glsl, TERMS_OUT)
TERMS_OUT = ("emission", "global_ambient", "ambient", "diffuse", "specular")


def _box_mean(a: np.ndarray, n: int) -> np.ndarray:
    """(H n, W n, C) samples -> (H, W, C) float32: the plain mean of each n x n block."""
    if n == 1:
        return np.array(a, np.float32)
    H, W, C = a.shape[0] // n, a.shape[1] // n, a.shape[2]
    return a.reshape(H, n, W, n, C).mean(axis=(1, 3), dtype=np.float64).astype(np.float32)


def _float_target(ctx, W: int, H: int, count: int):
    """A framebuffer of `count` RGBA32F colour targets and depth, W x H, and what to release."""
    rbs = [ctx.renderbuffer((W, H), components=4, dtype="f4") for _ in range(count)]
    depth = ctx.depth_renderbuffer((W, H))
    fbo = ctx.framebuffer(color_attachments=rbs, depth_attachment=depth)
    return fbo, [fbo, depth] + rbs


#: the slots of the slots variant (term_slots.glsl): 0 color, 1-5 TERMS_OUT, then 6 + i light i
SLOT_TERMS = ("color",) + TERMS_OUT


def slot_of(name: str) -> int:
    """The slot of a colour term in the slots variant (term_slots.glsl)."""
    from ..terms import light_index
    i = light_index(name)
    return len(SLOT_TERMS) + i if i is not None else SLOT_TERMS.index(name)


def slots_per_draw(ctx) -> int:
    """vec3 slots one draw of the slots variant writes: 4 floats a target, in at most 8 targets (what
    fragment_main.glsl declares) and GL_MAX_DRAW_BUFFERS / GL_MAX_COLOR_ATTACHMENTS (GL guarantees 8)."""
    info = ctx.info
    targets = min(8, int(info.get("GL_MAX_DRAW_BUFFERS") or 8), int(info.get("GL_MAX_COLOR_ATTACHMENTS") or 8))
    return 4 * targets // 3


def slot_draws(slots, per_draw: int) -> list[tuple[int, int]]:
    """The draws (first, count) that write the asked slots: each starts at the lowest asked slot not yet
    written and runs to the last asked one within per_draw slots of it (so a draw writes no slot past
    the last one asked, and as few draws as the packing allows)."""
    draws = []
    todo = sorted(set(int(k) for k in slots))
    while todo:
        first = todo[0]
        inside = [k for k in todo if k < first + per_draw]
        draws.append((first, inside[-1] - first + 1))
        todo = todo[len(inside):]
    return draws


def _slot_target(ctx, W: int, H: int, targets: int):
    """(framebuffer with `targets` RGBA32F colour targets and depth, read-back arrays) of size W x H.
    Kept for the last size: the renderbuffers (as many as a frame has needed), a framebuffer per target
    count over them, and the read-back arrays, (H, W, 4) float32 each, made on first use by
    _read_array (only the targets whose w holds a slot are read through them)."""
    st = _state.get("slots")
    if st is None or st["size"] != (W, H):
        _release_slot_target()
        st = _state["slots"] = {"size": (W, H), "rbs": [], "depth": ctx.depth_renderbuffer((W, H)),
                                "fbos": {}, "reads": {}}
    while len(st["rbs"]) < targets:
        st["rbs"].append(ctx.renderbuffer((W, H), components=4, dtype="f4"))
    fbo = st["fbos"].get(targets)
    if fbo is None:
        fbo = st["fbos"][targets] = ctx.framebuffer(color_attachments=st["rbs"][:targets],
                                                    depth_attachment=st["depth"])
    return fbo, st["reads"]


def _read_array(reads: dict, t: int, rows: int, W: int, H: int) -> np.ndarray:
    """Target t's read-back array (H, W, 4) float32 (made on first use), as (rows, W, 4) contiguous."""
    if t not in reads:
        reads[t] = np.empty((H, W, 4), np.float32)
    return reads[t].reshape(-1)[:rows * W * 4].reshape(rows, W, 4)


def _release_slot_target():
    st = _state.pop("slots", None)
    if st is not None:
        for obj in list(st["fbos"].values()) + st["rbs"] + [st["depth"]]:
            obj.release()


def _derived_terms(resident: _Resident, names) -> dict[str, tuple[str, ...]]:
    """The asked colour terms _slot_frames adds up in float32 from other asked terms instead of drawing
    them (each a slot fewer to write and read): {name: the terms, in the order they are added}.

    light0 of a scene with one light, when ambient, diffuse and specular are asked: that light's
    ambient + diffuse + specular is theirs (within float32 rounding, as the slot's own value is).
    `color` is never derived: adding the five terms in the order the shaders' source adds them did not
    give the image's float32 bits on every flat conformance scene (tests/test_aov.py), so the compiled
    code's additions are not the source's, and `color` must clamp to the image exactly."""
    out = {}
    asked = set(names)
    if resident.key.n_lights == 1 and "light0" in asked and {"ambient", "diffuse", "specular"} <= asked:
        out["light0"] = ("ambient", "diffuse", "specular")
    return out


def _slot_frames(ctx, resident: _Resident, names, W: int, H: int, n: int) -> dict[str, np.ndarray]:
    """The colour terms `names` of a flat or Phong scene from draws of the slots variant: every asked
    term of a draw as one of its packed slots (term_slots.glsl), as few draws as slots_per_draw allows
    (one for every colour term of up to 4 lights with 8 targets), reading back only the targets that
    hold an asked slot.  The arrays returned are views of one block (H, W per term).  Slot 0, `color`,
    is e + t ad + s as the image's program makes it (the same expression on the same values),
    unclamped."""
    from .program import slot_targets
    names = list(names)
    derived = _derived_terms(resident, names)
    want = {name: slot_of(name) for name in names if name not in derived}
    out = {}
    # the terms as views of one block: an allocation this large is given huge pages (numpy's madvise),
    # and faulting in a fresh 3 MB array per term page by page cost more here than the copies did
    block = np.zeros((len(names), H, W, 3), np.float32)
    row = {name: k for k, name in enumerate(names)}
    # only the rows the faces can cover are cleared, drawn and read back (outside them every colour
    # term is 0, the block's zeros); whole rows, so a term's rows are one contiguous run of the block
    _, y0, _, bh = resident.raster_box()
    box = (0, y0, W, bh)
    if bh:
        for first, count in slot_draws(want.values(), slots_per_draw(ctx)):
            T = slot_targets(count)
            fbo, reads = _slot_target(ctx, W, H, T)
            _begin(ctx, fbo, resident, (0.0, 0.0, 0.0, 0.0), box=box)
            resident.draw(slots=(first, count))
            mine = {name: k - first for name, k in want.items() if first <= k < first + count}
            later = {}              # slot >= T: its floats in the w of targets 3 (j - T) ..
            for name, j in mine.items():
                if j < T:           # target j's xyz, read as RGB straight into the term's rows
                    fbo.read_into(block[row[name], y0:y0 + bh], viewport=box, components=3, attachment=j,
                                  dtype="f4")
                else:
                    later[name] = j
            sub = {}
            for t in sorted({3 * (j - T) + c for j in later.values() for c in range(3)}):
                sub[t] = _read_array(reads, t, bh, W, H)
                fbo.read_into(sub[t], viewport=box, components=4, attachment=t, dtype="f4")
            for name, j in later.items():
                a = block[row[name], y0:y0 + bh]
                for c in range(3):
                    a[..., c] = sub[3 * (j - T) + c][..., 3]
    for name, parts in derived.items():
        a = block[row[name]]
        np.add(block[row[parts[0]]], block[row[parts[1]]], out=a)
        for part in parts[2:]:
            a += block[row[part]]
    for name in names:
        a = block[row[name]]
        out[name] = a if n == 1 else _box_mean(a, n)
    return out


def _term_frames(ctx, resident: _Resident, names, W: int, H: int, n: int, targets: list) -> dict[str, np.ndarray]:
    """The colour terms `names` of a Gouraud scene (whose per-corner terms leave too few varyings for the
    slots variant): the five terms one frame of the terms variant (TERMS_OUT, targets 1-5), each
    light<i> a frame of it with the weights 0, 0, 1, 1, 1 and only light i as uniforms (WEIGHTED),
    `color` a frame of the image's own program."""
    from ..terms import light_index
    out = {}
    parts = [name for name in names if name in TERMS_OUT]
    if parts:               # the five terms in one frame of the terms program (targets 1-5)
        fbo, owned = _float_target(ctx, W, H, 6)
        targets.append(owned)
        _begin(ctx, fbo, resident, (0.0, 0.0, 0.0, 0.0))
        resident.draw(terms_out=True)
        raw = np.empty((H, W, 4), np.float32)
        for name in parts:
            fbo.read_into(raw, components=4, attachment=TERMS_OUT.index(name) + 1, dtype="f4")
            out[name] = _box_mean(raw[..., :3], n)
    for name in names:      # color, and light<i>: frames of the image's program
        if name in TERMS_OUT:
            continue
        i = light_index(name)
        terms, only = (LIGHT_WEIGHTS, i) if i is not None else (TERM_WEIGHTS[name], -1)
        fbo = _target(ctx, W, H)
        _begin(ctx, fbo, resident, (0.0, 0.0, 0.0, 0.0))
        resident.draw(terms, only, clamp=False)
        raw = _state["target"][3]
        fbo.read_into(raw, components=4, dtype="f4")
        out[name] = _box_mean(raw[..., :3], n)
    return out


def render_gl_aovs(scene, names) -> dict[str, np.ndarray]:
    """The per-term images (AOVs) of ../shared/spec/teaching.md on the GPU: {name: float32 (height,
    width, C)} for the checked names (terms.check_aovs).

    Colour terms (C = 3, linear, unclamped), into RGBA32F targets cleared to 0 (the background is not a
    term), without the output clamp, each lit, held or interpolated exactly as the colour is in the
    scene's shading mode.  Flat and Phong: draws of the image program's slots variant, every asked
    term of a draw one of its packed slots, `color` included (the image's colour expression, so with
    one sample per pixel clamping it gives render_gl's image bit for bit where covered); one draw holds
    every colour term of a scene of up to 4 lights (_slot_frames).  Gouraud: a frame of the terms
    variant, one per light<i> and one of the image's own program for `color` (_term_frames).
    Geometry terms (normal, position, depth, uv, face,
    object, coverage): one frame of the geometry program (fragment_geometry.glsl) into three targets,
    per sample at its surface point, in world space (the shading normal is made in the lighting frame,
    as the lighting makes it, and carried to world space here by its object's matrix).  With samples =
    N the raster is N times the image per axis and every AOV is the plain mean of its N x N samples
    (uncovered ones 0); face and object take the first covered sample in row order (-1 where none is)."""
    from .. import transforms as tf
    from ..prepare import GOURAUD
    from ..terms import first_covered, is_color_term
    ctx, _ = get_context()
    check_raster(ctx, scene)
    names = tuple(names)
    prep, resident = _resident_for(scene)
    n = int(prep.samples)
    W, H = int(prep.width), int(prep.height)
    out: dict[str, np.ndarray] = {}
    targets = []
    try:
        colour = [name for name in dict.fromkeys(names) if is_color_term(name)]
        if colour and prep.shading == GOURAUD:
            out.update(_term_frames(ctx, resident, colour, W, H, n, targets))
        elif colour:
            out.update(_slot_frames(ctx, resident, colour, W, H, n))
        geometry = [name for name in names if not is_color_term(name)]
        if geometry:
            fbo, owned = _float_target(ctx, W, H, 3)
            targets.append(owned)
            _begin(ctx, fbo, resident, (0.0, 0.0, 0.0, 0.0))
            resident.draw_geometry(scene)
            t = [np.empty((H, W, 4), np.float32) for _ in range(3)]
            for k in range(3):
                fbo.read_into(t[k], components=4, attachment=k, dtype="f4")
            covered = t[0][..., 3] > 0.0
            parts = {"position": (t[1], 0, 3), "depth": (t[1], 3, 4), "uv": (t[2], 0, 2)}
            for name in geometry:
                if name == "normal":
                    obj = np.where(covered, t[2][..., 3], -1).astype(np.int64)
                    out[name] = _box_mean(tf.normals_to_world(scene, t[0][..., :3], obj), n)
                elif name in parts:
                    a, lo, hi = parts[name]
                    out[name] = _box_mean(a[..., lo:hi], n)
                elif name == "face":
                    out[name] = first_covered(t[2][..., 2], covered, n)
                elif name == "object":
                    out[name] = first_covered(t[2][..., 3], covered, n)
                else:               # coverage
                    out[name] = _box_mean(covered.astype(np.float32)[..., None], n)
    finally:
        for owned in targets:
            for obj in owned:
                obj.release()
        if _state.get("scene", (None, None))[1] is not resident:
            resident.release()
    return {name: out[name] for name in names}
