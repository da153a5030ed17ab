"""The vertex stage: a Scene -> flat arrays the rasterizer and the shading kernels read.

Every object's vertices are carried into the lighting frame chosen by
``render.space`` (object, world or eye; tangent space starts from eye space and
is entered per point in shading.py) and into clip space; lights and the viewer
are carried into each object's frame.  All objects are concatenated: faces index
the global vertex arrays and know their object and material.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from . import kernels as K
from . import threads
from . import transforms as tf
from .errors import ShadelabError
from .kernels import (ATT_AMBIENT, BLINN, DIFFUSE_MAP, FLAT, GLOBAL_AMBIENT, GOURAUD, KA, KD, KE, KS,
                      LIGHT_FIELDS, LOCAL_VIEWER, MAT_FIELDS, NORMAL_MAP, PARAM_FIELDS, PHONG, SHININESS)
from .lights import lights_to_frame, pack_lights_world
from .mesh import Mesh
from .scene import Material, Scene

_SHADING = {"flat": FLAT, "gouraud": GOURAUD, "phong": PHONG}
#: the classic mistakes (../shared/spec/teaching.md) that the kernels make, as params[MISTAKES] bits
_KERNEL_MISTAKES = {"no-renormalize": K.NO_RENORMALIZE, "no-specular-guard": K.NO_SPECULAR_GUARD,
                    "unclamped-diffuse": K.UNCLAMPED_DIFFUSE, "reflect-sign": K.REFLECT_SIGN,
                    "unnormalized-half": K.UNNORMALIZED_HALF, "clamp-after-pow": K.CLAMP_AFTER_POW,
                    "no-attenuation": K.NO_ATTENUATION, "viewer-at-origin": K.VIEWER_AT_ORIGIN,
                    "gl-vertex-clamp": K.GL_VERTEX_CLAMP}
#: those made here, on the data (_object_frames); no-srgb is made at the output (output_transfer)
_DATA_MISTAKES = frozenset(("normals-by-model-matrix", "light-in-world"))
#: vertices and faces are transformed on several threads from this many a thread
PARALLEL_VERTICES = 20000


@dataclass
class Prepared:
    """Arrays in the lighting frame (eye space when space = "tangent").

    width, height: the raster size (image size times samples).
    clip (V, 4): clip-space positions.  p, n (V, 3): positions and unit normals in the frame.
    (p, n, tangents, uv, faces, face_obj, face_mat, face_front, view and dist_scale are views or
    copies of geometry's and look's packed arrays, for the OpenGL backend and for tests.)
    tangents (V, 4): unit tangent xyz in the frame and handedness w.  uv (V, 2).
    vert_obj, vert_mat (V,): object and material of each vertex.
    faces (F, 3), face_obj, face_mat (F,), face_front (F,) bool: CCW as seen by the camera (all
    True when neither culling nor two-sided lighting asks: then nothing reads it).
    draw (D,): the faces to rasterize (after culling); read-only (shared) without culling.
    lights (O, L, LIGHT_FIELDS), view (O, 3): eye position (local) or unit v (infinite),
    dist_scale (O,): frame length -> world length.  materials (M, MAT_FIELDS).
    tex_data (N, 3) float32, tex_info (K, 3) int64 [offset, width, height].
    params (PARAM_FIELDS,).
    geometry and look are the same arrays as kernels.Geometry and kernels.Look.
    """
    width: int
    height: int
    samples: int
    shading: int
    provoking: bool
    two_sided: bool
    tangent_space: bool
    background: np.ndarray
    clip: np.ndarray
    p: np.ndarray
    n: np.ndarray
    tangents: np.ndarray
    uv: np.ndarray
    vert_obj: np.ndarray
    vert_mat: np.ndarray
    faces: np.ndarray
    draw: np.ndarray
    lights: np.ndarray
    view: np.ndarray
    dist_scale: np.ndarray
    materials: np.ndarray
    tex_data: np.ndarray
    tex_info: np.ndarray
    params: np.ndarray

    geometry: K.Geometry       # the same vertices and faces, packed, as the kernels read them
    look: K.Look

    # made when asked for (the OpenGL backend, tests), not at every CPU frame: copies of fc's columns
    @functools.cached_property
    def face_obj(self) -> np.ndarray:
        return self.geometry.fc[:, K.FOBJ].astype(np.int32)

    @functools.cached_property
    def face_mat(self) -> np.ndarray:
        return self.geometry.fc[:, K.FMAT].astype(np.int32)

    @functools.cached_property
    def face_front(self) -> np.ndarray:
        return self.geometry.fc[:, K.FFRONT] != 0


def resolve_mesh(obj, base_dir: str) -> Mesh:
    """The object's Mesh: a file, a primitive, a Mesh or a trimesh.Trimesh; in fetch order
    (Mesh.in_fetch_order), except a trimesh.Trimesh, which is converted anew at every render (so
    would be reordered at every render too)."""
    from .mesh import primitive
    m = obj.mesh
    if obj.primitive is not None:
        mesh = primitive(obj.primitive, dict(obj.params))
    elif isinstance(m, Mesh):
        mesh = m
    elif isinstance(m, str):
        from .io.meshes import load_mesh
        import os
        mesh = load_mesh(os.path.join(base_dir, m))
    elif type(m).__name__ == "Trimesh":
        mesh = from_trimesh(m)
        return mesh.shaded(obj.weld, obj.crease_angle)
    else:
        raise ShadelabError(f"expected a path, a primitive, a Mesh or a trimesh.Trimesh, got {type(m).__name__}",
                            field="objects.mesh")
    return mesh.shaded(obj.weld, obj.crease_angle).in_fetch_order()


def from_trimesh(tm) -> Mesh:
    """A trimesh.Trimesh as a Mesh: its normals if it has them cached, its uvs if any."""
    normals = np.asarray(tm.vertex_normals) if "vertex_normals" in tm._cache.cache else None
    uv = getattr(getattr(tm, "visual", None), "uv", None)
    uv = np.asarray(uv) if uv is not None and len(uv) == len(tm.vertices) else None
    return Mesh(np.asarray(tm.vertices), np.asarray(tm.faces), normals, uv)


class _Textures:
    """Collects maps into one flat float32 atlas the kernels index by id."""

    def __init__(self, transfer: str):
        self.transfer = transfer
        self.ids: dict[tuple, int] = {}
        self.chunks: list[np.ndarray] = []
        self.info: list[tuple[int, int, int]] = []
        self.size = 0

    def add(self, path: str, kind: str, material: Material) -> int:
        key = (path, kind)
        if key not in self.ids:
            from .conventions import decode_transfer
            from .io.images import image_channels, read_texture
            field = "diffuse_map" if kind == "diffuse" else "normal_map"
            t = read_texture(path, material.source, field)
            if kind == "normal":
                if image_channels(path) == 1:
                    raise ShadelabError(f"{path!r} is a single-channel height map; shadelab reads only "
                                        "tangent-space RGB normal maps", file=material.source, field=field)
            else:
                t = decode_transfer(t, self.transfer).astype(np.float32)
            h, w = t.shape[:2]
            self.ids[key] = len(self.info)
            self.info.append((self.size, w, h))
            self.chunks.append(t.reshape(-1, 3))
            self.size += w * h
        return self.ids[key]

    def arrays(self):
        data = np.concatenate(self.chunks) if self.chunks else np.zeros((1, 3), np.float32)
        info = np.array(self.info, np.int64).reshape(-1, 3)
        return np.ascontiguousarray(data, np.float32), info


def _material_row(m: Material, exponent_scale: float, textures: _Textures, phong: bool) -> np.ndarray:
    row = np.zeros(MAT_FIELDS)
    row[KA:KA + 3], row[KD:KD + 3], row[KS:KS + 3], row[KE:KE + 3] = m.ambient, m.diffuse, m.specular, m.emission
    row[SHININESS] = m.shininess * exponent_scale
    row[DIFFUSE_MAP] = textures.add(m.diffuse_map, "diffuse", m) if m.diffuse_map else -1
    # normal maps act only where lighting is per pixel
    row[NORMAL_MAP] = textures.add(m.normal_map, "normal", m) if (m.normal_map and phong) else -1
    return row


def _read_only(*arrays: np.ndarray) -> tuple:
    """The arrays, each marked read-only."""
    for a in arrays:
        a.flags.writeable = False
    return arrays


# The camera's matrices and the packed world-space lights are pure functions of frozen (hashable)
# scene parts; frames of one camera and one set of lights (a benchmark, a sweep of materials or
# shading modes) reuse them: ~80 us less per frame (2-3 % at 10k triangles 512x512).  Read-only, as
# they are shared; they only ever meet NumPy here (a read-only array would be a new Numba type).
@functools.lru_cache(maxsize=64)
def _camera_matrices(cam, aspect: float) -> tuple:
    """(view_from_world, clip_from_view, world_from_view), each (4, 4), read-only."""
    view_from_world = tf.view_from_world(cam)
    return _read_only(view_from_world, tf.clip_from_view(cam, aspect), np.linalg.inv(view_from_world))


@functools.lru_cache(maxsize=64)
def _lights_world(lights: tuple) -> np.ndarray:
    """pack_lights_world(lights), read-only."""
    return _read_only(pack_lights_world(lights))[0]


@functools.lru_cache(maxsize=256)
def _object_frames(translate, rotate, scale, matrix, cam, aspect: float, space: str, viewer: str, lights: tuple,
                   mistakes: tuple = ()):
    """An object's matrices and what is carried into its lighting frame, from the frozen scene parts
    they depend on (the object's transform fields, the camera, render.space and render.viewer, the
    lights, the data-side mistakes: normals-by-model-matrix carries normals by frame_from_object's
    3x3 itself; light-in-world takes the lights' world rows as the frame's): (view_from_object,
    frame_from_object, normals_to_frame (the inverse transpose),
    clip_from_object, each (4, 4) but normals_to_frame (3, 3); the lights' rows in the frame
    (L, LIGHT_FIELDS); the viewer (its position, or the unit direction towards an infinite one);
    dist_scale), read-only; None when space is "object" and the model transform is singular.
    Cached: a frame of one object spent ~25 of its ~60 us of prepare's Python on them."""
    view_from_world, clip_from_view, world_from_view = _camera_matrices(cam, aspect)
    world_from_object = tf.world_from_object(SimpleNamespace(translate=translate, rotate=rotate, scale=scale,
                                                             matrix=matrix))
    view_from_object = view_from_world @ world_from_object
    if space == "object":
        frame_from_object, frame_from_world = np.eye(4), _inverse(world_from_object)
        if frame_from_world is None:
            return None
    elif space == "world":
        frame_from_object, frame_from_world = world_from_object, np.eye(4)
    else:
        frame_from_object, frame_from_world = view_from_object, view_from_world
    if viewer == "local":
        view = tf.apply_point(frame_from_world, np.array([cam.eye]))[0]
    else:
        v = frame_from_world[:3, :3] @ world_from_view[:3, 2]
        view = v / np.linalg.norm(v)
    det = abs(np.linalg.det(frame_from_world[:3, :3]))
    scale_ = 1.0 / det ** (1.0 / 3.0) if det > 0 else 1.0
    normals_to_frame = (np.array(frame_from_object[:3, :3]) if "normals-by-model-matrix" in mistakes
                        else tf.normal_matrix(frame_from_object))
    lights_from_world = np.eye(4) if "light-in-world" in mistakes else frame_from_world
    return _read_only(view_from_object, np.array(frame_from_object), normals_to_frame,
                      clip_from_view @ view_from_object, lights_to_frame(_lights_world(lights), lights_from_world),
                      view) + (scale_,)


@functools.lru_cache(maxsize=8)
def _every_face(count: int) -> np.ndarray:
    """arange(count) as int64: the draw list without culling (8 MB at 1M faces, written each frame
    before this was cached).  Writable, as the kernels' other draw lists are (a read-only array is
    another Numba type, so another compile); nothing writes it."""
    return np.arange(count, dtype=np.int64)


def prepare(scene: Scene, ws=None) -> Prepared:
    """The vertex stage for a scene.  ws: a workspace.Workspace to take the big arrays from
    (they then live until its next frame); default: fresh arrays."""
    from .workspace import fresh
    ws = ws or fresh()
    rs, im, cam = scene.render, scene.image, scene.camera
    width, height = im.width * im.samples, im.height * im.samples
    exponent_scale = 4.0 if (rs.lighting == "blinn-phong" and rs.blinn_exponent == "matched") else 1.0
    textures = _Textures(im.transfer)
    phong = rs.shading == "phong"
    mat_index: dict[Material, int] = {}
    mat_rows: list[np.ndarray] = []

    def material_id(m: Material | None) -> int:
        m = m if m is not None else Material()
        if m not in mat_index:
            mat_index[m] = len(mat_rows)
            mat_rows.append(_material_row(m, exponent_scale, textures, phong))
        return mat_index[m]

    need_tangents = rs.space == "tangent"
    parts = []      # per object: (mesh arrays, face materials, vertex materials, matrices)
    lights, views, scales = [], [], []
    for oi, obj in enumerate(scene.objects):
        mesh = _object_mesh(obj, scene, oi)
        fmat, used = _face_materials(obj, mesh, material_id, scene, oi)
        uses_normal_map = phong and any(mat_rows[i][NORMAL_MAP] >= 0 for i in used)
        tangents = mesh.vertex_tangents() if (need_tangents or uses_normal_map) else None
        positions, faces, normals, uvs, tangents, vmat = _split_by_material(mesh, fmat, used, tangents)
        frames = _object_frames(obj.translate, obj.rotate, obj.scale, obj.matrix, cam, im.width / im.height,
                                rs.space, rs.viewer, scene.lights, _DATA_MISTAKES.intersection(rs.mistakes))
        if frames is None:
            raise ShadelabError("the model transform is singular, so object-space lighting is undefined",
                                file=scene.source, field=f"objects[{oi}].scale")
        view_from_object, frame_from_object, normals_to_frame, clip_from_object, lights_frame, view, scale = frames
        parts.append((positions, faces, normals, uvs, tangents, fmat, vmat, view_from_object, frame_from_object,
                      normals_to_frame, clip_from_object))
        lights.append(lights_frame)
        views.append(view)
        scales.append(scale)

    V = sum(len(p[0]) for p in parts)
    F = sum(len(p[1]) for p in parts)
    clip = ws.get("prep.clip", (V, 4), np.float64)
    geom = K.Geometry(vtx=ws.get("prep.vtx", (V, K.VTX_FIELDS), np.float64),
                      vert_obj=ws.get("prep.vobj", (V,), np.int32), vert_mat=ws.get("prep.vmat", (V,), np.int32),
                      fc=ws.get("prep.fc", (F, K.FC_FIELDS), np.int32))
    # the facing test matters only for culling and two-sided lighting
    facing = rs.cull != "none" or rs.two_sided
    # view-space positions for the facing test: none when the frame is view space (the frame's own)
    view_p = ws.get("prep.view_p", (V if facing and rs.space not in ("eye", "tangent") else 0, 3), np.float64)
    if not mat_rows:
        material_id(None)
    materials = np.ascontiguousarray(np.array(mat_rows))
    vo = fo = 0
    for oi, (positions, faces, normals, uvs, tangents, fmat, vmat, view_from_object, frame_from_object,
             normals_to_frame, clip_from_object) in enumerate(parts):
        src = (np.ascontiguousarray(positions, np.float64), np.ascontiguousarray(normals, np.float64),
               _NO_TANGENTS if tangents is None else np.ascontiguousarray(tangents, np.float64),
               _NO_UVS if uvs is None else np.ascontiguousarray(uvs, np.float64), np.ascontiguousarray(vmat, np.int32))
        matrices = np.zeros((4, 4, 4))
        matrices[0], matrices[1], matrices[3] = clip_from_object, frame_from_object, view_from_object
        matrices[2, :3, :3] = normals_to_frame
        threads.run(K.transform_vertices, (src, matrices, oi, vo, (clip, geom, view_p)),
                    threads.workers_for(len(positions), PARALLEL_VERTICES))
        threads.run(K.prepare_faces, (np.ascontiguousarray(faces, np.int64), np.ascontiguousarray(fmat, np.int32),
                                      oi, (vo, fo), (facing, cam.projection == "perspective", view_p), geom),
                    threads.workers_for(len(faces), PARALLEL_VERTICES))
        vo, fo = vo + len(positions), fo + len(faces)
    vtx, fc = geom.vtx, geom.fc
    if rs.cull == "back":
        draw = np.nonzero(fc[:, K.FFRONT])[0]
    elif rs.cull == "front":
        draw = np.nonzero(fc[:, K.FFRONT] == 0)[0]
    else:
        draw = _every_face(F)
    tex_data, tex_info = textures.arrays()
    n_lights = len(scene.lights)
    lights = np.ascontiguousarray(np.array(lights).reshape(len(lights), n_lights, LIGHT_FIELDS)
                                  if lights else np.zeros((0, n_lights, LIGHT_FIELDS)))
    objs = np.zeros((len(views), K.OBJ_FIELDS))
    objs[:, K.OV:K.OV + 3] = np.array(views, np.float64).reshape(-1, 3)
    objs[:, K.OSCALE] = scales
    params = render_params(scene)
    return Prepared(
        width=width, height=height, samples=im.samples, shading=_SHADING[rs.shading],
        provoking=rs.flat_normal == "provoking", two_sided=rs.two_sided, tangent_space=rs.space == "tangent",
        background=np.asarray(im.background, np.float64),
        clip=clip, p=vtx[:, K.VP:K.VP + 3], n=vtx[:, K.VN:K.VN + 3], tangents=vtx[:, K.VT:K.VT + 4],
        uv=vtx[:, K.VUV:K.VUV + 2], vert_obj=geom.vert_obj, vert_mat=geom.vert_mat,
        faces=fc[:, :3], draw=draw.astype(np.int64, copy=False),
        lights=lights, view=objs[:, K.OV:K.OV + 3], dist_scale=objs[:, K.OSCALE],
        materials=materials, tex_data=tex_data, tex_info=tex_info, params=params,
        geometry=geom, look=K.Look(materials, lights, objs, params, tex_data, tex_info))


_NO_TANGENTS, _NO_UVS = np.zeros((0, 4)), np.zeros((0, 2))


def render_params(scene: Scene) -> np.ndarray:
    """The render settings the kernels read, (PARAM_FIELDS,) float64 (kernels.py: params)."""
    rs = scene.render
    params = np.zeros(PARAM_FIELDS)
    params[BLINN] = rs.lighting == "blinn-phong"
    params[LOCAL_VIEWER] = rs.viewer == "local"
    params[ATT_AMBIENT] = rs.attenuate_ambient
    params[GLOBAL_AMBIENT:GLOBAL_AMBIENT + 3] = rs.global_ambient
    params[K.SHADING] = _SHADING[rs.shading]
    params[K.TWO_SIDED] = rs.two_sided
    params[K.TANGENT_SPACE] = rs.space == "tangent"
    params[K.PROVOKING] = rs.flat_normal == "provoking"
    params[K.MISTAKES] = sum(_KERNEL_MISTAKES.get(name, 0) for name in rs.mistakes)
    params[K.TERMS:K.TERMS + 5] = 1.0
    params[K.ONLY_LIGHT] = -1
    return params


def _object_mesh(obj, scene: Scene, oi: int) -> Mesh:
    try:
        return resolve_mesh(obj, scene.base_dir)
    except ShadelabError as e:
        if e.file is None:
            raise ShadelabError(e.reason, file=scene.source, field=(e.field or "mesh").replace(
                "objects.", f"objects[{oi}].")) from None
        raise


def _face_materials(obj, mesh: Mesh, material_id, scene: Scene, oi: int):
    """((F,) material row of each face, or (1,) one row for all faces; the rows used): the object's
    material replaces the mesh's own."""
    try:
        if obj.material is not None or not mesh.materials:
            m = np.array([material_id(obj.material)], np.int32)
            return m, m
        ids = np.array([material_id(m) for m in mesh.materials], np.int32)
        if "used_materials" not in mesh._cache:
            mesh._cache["used_materials"] = np.unique(mesh.face_material)
        return ids[mesh.face_material], np.unique(ids[mesh._cache["used_materials"]])
    except ShadelabError as e:
        raise ShadelabError(e.reason, file=e.file or scene.source,
                            field=f"objects[{oi}].material.{(e.field or '').split('.')[-1]}") from None


def _split_by_material(mesh: Mesh, fmat: np.ndarray, used: np.ndarray, tangents):
    """Vertices shared by faces of different materials are split, so each vertex has one material.

    Returns positions, faces, normals, uvs, tangents, vertex materials (V,) (or (1,): one for all).
    """
    if len(used) <= 1:
        vmat = np.array([used[0] if len(used) else 0], np.int32)
        return mesh.positions, mesh.faces, mesh.normals, mesh.uvs, tangents, vmat
    keys = np.stack([mesh.faces.reshape(-1), np.repeat(fmat, 3)], 1)
    uniq, inv = np.unique(keys, axis=0, return_inverse=True)
    sel = uniq[:, 0]
    return (mesh.positions[sel], inv.reshape(-1, 3), mesh.normals[sel],
            mesh.uvs[sel] if mesh.uvs is not None else None,
            tangents[sel] if tangents is not None else None, uniq[:, 1].astype(np.int32))


def _inverse(m: np.ndarray) -> np.ndarray | None:
    """The inverse of an affine 4x4, or None when it is singular."""
    try:
        inv = np.linalg.inv(m)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(inv)) or abs(np.linalg.det(m[:3, :3])) < 1e-300:
        return None
    return inv

