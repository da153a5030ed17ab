"""Warnings about scenes that render, but not as meant: black images, empty views, 0-255 colours.

``check(scene)`` returns one line per problem (the command line prints each on stderr as
``shadelab: warning: ...``, exit status 0 still; ``-q`` silences them).  Nothing here changes the image.
"""
from __future__ import annotations

import numpy as np

from .errors import ShadelabError
from .scene import Scene

#: a colour whose components are whole numbers, the largest above this (materials) ... looks like 0-255
BYTE_LIKE_MATERIAL = 1.0
#: ... and for lights, whose colours may be > 1 on purpose (a bright light): above this
BYTE_LIKE_LIGHT = 10.0


def _byte_like(rgb, above: float) -> bool:
    v = np.asarray(rgb, np.float64)
    return bool(v.max() > above and v.max() <= 255.0 and np.all(v == np.round(v)) and np.all(v >= 0))


def _fmt(v) -> str:
    return "[" + ", ".join(f"{x:g}" for x in v) + "]"


def _meshes(scene: Scene):
    """(index, object, resolved Mesh or None) for each object."""
    from .prepare import resolve_mesh
    for i, obj in enumerate(scene.objects):
        try:
            mesh = resolve_mesh(obj, scene.base_dir)
        except ShadelabError:
            mesh = None          # the render names the error
        yield i, obj, mesh


def _materials(obj, mesh):
    """(label, Material) the object renders with."""
    if obj.material is not None:
        return [("material", obj.material)]
    if mesh is not None and any(m is not None for m in mesh.materials):
        return [(f"mesh material {k}", m) for k, m in enumerate(mesh.materials) if m is not None]
    return []


def check(scene: Scene) -> list[str]:
    """One line per likely mistake in the scene (see the module docstring)."""
    out: list[str] = []
    objects = list(_meshes(scene))
    if not objects:
        out.append("the scene has no objects: the image is the background only")
    # no light at all: only emission and global ambient can light anything
    emits = any(np.any(np.asarray(m.emission) > 0) for _, o, mesh in objects for _, m in _materials(o, mesh))
    if objects and not scene.lights and not emits and not np.any(np.asarray(scene.render.global_ambient) > 0):
        out.append("no lights, no emission and no global ambient: every object is black "
                   "(add one: --light 2,3,1 or --set 'lights+={type=\"point\", position=[2, 3, 1]}', "
                   "or --set render.global_ambient=[0.2, 0.2, 0.2])")
    # colours given as bytes
    for i, o, mesh in objects:
        for label, m in _materials(o, mesh):
            for name in ("ambient", "diffuse", "specular", "emission"):
                v = getattr(m, name)
                if _byte_like(v, BYTE_LIKE_MATERIAL):
                    where = f"objects[{i}].{label}.{name}" if label == "material" else \
                        f"objects[{i}] ({label}, {m.source or 'the mesh file'}) {name}"
                    out.append(f"{where} = {_fmt(v)} looks like 0-255 values; colours are linear 0-1 "
                               f"(divide by 255: {_fmt(np.asarray(v) / 255)})")
    for i, lt in enumerate(scene.lights):
        for name in ("ambient", "diffuse", "specular"):
            v = getattr(lt, name)
            if _byte_like(v, BYTE_LIKE_LIGHT):
                out.append(f"lights[{i}].{name} = {_fmt(v)} looks like 0-255 values; colours are linear 0-1 "
                           f"(divide by 255)")
    if _byte_like(scene.image.background, BYTE_LIKE_MATERIAL):
        out.append(f"image.background = {_fmt(scene.image.background)} looks like 0-255 values; colours are "
                   "linear 0-1 (divide by 255)")
    # normal maps under per-vertex or per-face lighting
    if scene.render.shading != "phong":
        for i, o, mesh in objects:
            if any(m.normal_map for _, m in _materials(o, mesh)):
                out.append(f"objects[{i}] has a normal map, which acts only with per-pixel lighting "
                           f"(--shading phong); under {scene.render.shading} it is ignored")
    # nothing in view
    if objects and not _anything_in_view(scene, objects):
        out.append("no object is inside the camera's view (behind it, beside it, or outside near/far): the "
                   "image is the background only (leave out [camera] to frame the objects, or try --view iso)")
    # unwelded seams
    from .mesh import duplicate_seams
    for i, o, mesh in objects:
        if mesh is None or o.weld or o.primitive is not None:
            continue
        if "seams" not in mesh._cache:
            mesh._cache["seams"] = duplicate_seams(mesh)
        n = mesh._cache["seams"]
        if n:
            out.append(f"objects[{i}]: {n} vertices at duplicated positions get different normals, so the "
                       "shading creases along those seams; --weld (weld = true) shares them "
                       "(with --crease-angle to keep sharp edges)")
    return out


def _anything_in_view(scene: Scene, objects) -> bool:
    from .framing import box_corners, object_box
    from .transforms import clip_from_view, view_from_world
    m = clip_from_view(scene.camera, scene.image.width / scene.image.height) @ view_from_world(scene.camera)
    for _, o, mesh in objects:
        if mesh is None:
            return True                  # unknown: say nothing
        try:
            box = object_box(o, scene.base_dir)
        except ShadelabError:
            return True
        if box is None:
            continue
        lo, hi = box
        clip = box_corners(lo, hi) @ m[:, :3].T + m[:, 3]
        x, y, z, w = clip.T
        outside = (np.all(w <= 0), np.all(x > w), np.all(x < -w), np.all(y > w), np.all(y < -w), np.all(z > w), np.all(z < -w))
        if not any(outside):
            return True
    return False
