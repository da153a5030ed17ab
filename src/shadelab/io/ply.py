"""A NumPy fast path for the common binary PLY: one vertex element of scalar properties,
then one face element whose only property is a list of exactly 3 indices per face.

It exists for start-up time: importing trimesh costs about 0.6 s, more than a whole
warm ``shadelab render``.  Anything else (ASCII, polygons, extra elements or
properties) returns None, and io.meshes reads the file through trimesh instead.
"""
from __future__ import annotations

import numpy as np

_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
          "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
          "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}
_UV_NAMES = (("s", "t"), ("u", "v"), ("texture_u", "texture_v"), ("texture_s", "texture_t"))


def read_binary_ply(data: bytes):
    """(positions (V,3), faces (F,3), normals or None, uvs or None), or None when not the simple case."""
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        return None
    nl = data.find(b"\n", end)
    if nl < 0:
        return None
    try:
        lines = data[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        return None
    fmt, elements = None, []
    for line in lines[1:]:
        parts = line.split()
        if not parts or parts[0] in ("comment", "obj_info"):
            continue
        if parts[0] == "format" and len(parts) >= 2:
            fmt = parts[1]
        elif parts[0] == "element" and len(parts) == 3:
            elements.append((parts[1], int(parts[2]), []))
        elif parts[0] == "property" and elements:
            elements[-1][2].append(parts[1:])
        else:
            return None
    order = {"binary_little_endian": "<", "binary_big_endian": ">"}.get(fmt)
    if order is None or [e[0] for e in elements] != ["vertex", "face"]:
        return None
    (_, n_vert, vprops), (_, n_face, fprops) = elements
    if any(len(p) != 2 or p[0] not in _TYPES for p in vprops):
        return None
    if len(fprops) != 1 or len(fprops[0]) != 4 or fprops[0][0] != "list" \
            or fprops[0][1] not in _TYPES or fprops[0][2] not in _TYPES:
        return None
    names = [p[1] for p in vprops]
    if not {"x", "y", "z"} <= set(names) or len(set(names)) != len(names) or n_vert < 0 or n_face < 0:
        return None
    vdtype = np.dtype([(name, order + _TYPES[t]) for t, name in vprops])
    fdtype = np.dtype([("n", order + _TYPES[fprops[0][1]]), ("i", order + _TYPES[fprops[0][2]], (3,))])
    body = memoryview(data)[nl + 1:]
    need = vdtype.itemsize * n_vert + fdtype.itemsize * n_face
    if len(body) < need:
        return None
    verts = np.frombuffer(body, vdtype, n_vert)
    faces = np.frombuffer(body, fdtype, n_face, offset=vdtype.itemsize * n_vert)
    if n_face and not np.all(faces["n"] == 3):
        return None
    positions = np.stack([verts["x"], verts["y"], verts["z"]], -1).astype(np.float64)
    normals = None
    if {"nx", "ny", "nz"} <= set(names):
        normals = np.stack([verts["nx"], verts["ny"], verts["nz"]], -1).astype(np.float64)
    uvs = None
    for u, v in _UV_NAMES:
        if {u, v} <= set(names):
            uvs = np.stack([verts[u], verts[v]], -1).astype(np.float64)
            break
    return positions, faces["i"].astype(np.int64), normals, uvs
