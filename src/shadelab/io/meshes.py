"""Mesh files -> Mesh.  OBJ/MTL by io.obj; PLY, STL, OFF, glTF/GLB through trimesh
(simple binary PLY files by io.ply's NumPy fast path, which needs no trimesh import).

Normals: a file's own normals are used as given; otherwise area-weighted over
faces sharing a position (OBJ ``v`` index, PLY/OFF vertex index, STL welded position).
"""
from __future__ import annotations

import os
from collections import OrderedDict

import numpy as np

from ..errors import ShadelabError
from ..mesh import Mesh

#: how many meshes load_mesh keeps (least recently used first out): enough for the objects of a scene
#: re-rendered frame after frame, without holding every file a long-lived process ever read
CACHE_SIZE = 16
_cache: "OrderedDict[tuple, Mesh]" = OrderedDict()


def load_mesh(path: str) -> Mesh:
    """Load a mesh file, cached by (absolute path, size, mtime): the CACHE_SIZE most recently used are
    kept, so a file rewritten in place is read again and the cache stays bounded."""
    try:
        st = os.stat(path)
    except (OSError, ValueError) as e:       # ValueError: a path with a NUL byte
        raise ShadelabError(f"cannot read mesh: {getattr(e, 'strerror', None) or e}", file=path) from None
    key = (os.path.abspath(path), st.st_size, st.st_mtime_ns)
    mesh = _cache.get(key)
    if mesh is None:
        from ..scene import check_positions
        mesh = _load_uncached(path)
        check_positions(mesh.positions, path, "vertices")
        _cache[key] = mesh
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    else:
        _cache.move_to_end(key)
    return mesh


def _load_uncached(path: str) -> Mesh:
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".obj":
            from .obj import read_obj
            pos, faces, nrm, uvs, pid, fm, mats = read_obj(path)
            if np.any(fm < 0):          # faces before any usemtl: the default material
                fm = np.where(fm < 0, len(mats), fm).astype(np.int32)
                mats = mats + (None,)
            return Mesh(pos, faces, nrm, uvs, None, fm, mats, pid, path)
        if ext in (".ply", ".stl", ".off"):
            return _load_trimesh_single(path, ext)
        if ext in (".glb", ".gltf"):
            from .gltf import load_gltf
            return load_gltf(path)
    except ShadelabError:
        raise
    except MemoryError:
        raise ShadelabError("cannot read mesh: not enough memory (does the file declare a huge count?)",
                            file=path) from None
    except Exception as e:  # noqa: BLE001 - the parsers (ours, trimesh's) fail in many ways on broken files
        raise ShadelabError(f"cannot read mesh: {_describe(e)}", file=path) from None
    raise ShadelabError(f"unknown mesh type {ext!r}", file=path)


def _describe(e: BaseException) -> str:
    """One short line for a parser's exception."""
    text = " ".join(str(e).split())
    if len(text) > 160:
        text = text[:157] + "..."
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _load_trimesh_single(path: str, ext: str) -> Mesh:
    with open(path, "rb") as f:
        data = f.read()
    if not data:
        raise ShadelabError("empty file", file=path)
    if ext == ".ply":
        from .ply import read_binary_ply
        fast = read_binary_ply(data)
        if fast is not None:
            positions, faces, normals, uvs = fast
            if len(faces) == 0:
                raise ShadelabError("no triangles in the file", file=path, field="faces")
            return Mesh(positions, faces, normals, uvs, None, None, (), None, path)
    import io
    import trimesh
    loaded = trimesh.load(io.BytesIO(data), file_type=ext[1:], process=False, force="mesh")
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise ShadelabError("no triangles in the file", file=path, field="faces")
    positions = np.asarray(loaded.vertices, np.float64)
    faces = np.asarray(loaded.faces, np.int64)
    normals = None
    uvs = None
    pid = None
    if ext == ".ply":
        raw = loaded.metadata.get("_ply_raw", {}).get("vertex", {}).get("data")
        if isinstance(raw, dict):                      # ASCII PLY: a dict of columns
            names = tuple(raw)
        else:                                          # binary PLY: a structured array
            names = raw.dtype.names if raw is not None and hasattr(raw, "dtype") and raw.dtype.names else ()
        if {"nx", "ny", "nz"} <= set(names):
            normals = np.stack([raw[k] for k in ("nx", "ny", "nz")], -1).astype(np.float64).reshape(-1, 3)
        for u, v in (("s", "t"), ("u", "v"), ("texture_u", "texture_v"), ("texture_s", "texture_t")):
            if {u, v} <= set(names):
                uvs = np.stack([raw[u], raw[v]], -1).astype(np.float64).reshape(-1, 2)
                break
    elif ext == ".stl":
        _, pid = np.unique(positions, axis=0, return_inverse=True)
        pid = pid.reshape(-1)
    if normals is not None and len(normals) != len(positions):
        normals = None
    if uvs is not None and len(uvs) != len(positions):
        uvs = None
    return Mesh(positions, faces, normals, uvs, None, None, (), pid, path)
