"""Wavefront OBJ and MTL, read exactly as the contract says.

trimesh's OBJ loader (5.x) regroups faces by material, triangulates quads as
(0,1,2),(2,3,0) rather than a fan from the first vertex, forgets which split
vertices shared one ``v`` index, and in some files drops ``vn``; each of those
changes images under this contract, so OBJ/MTL are read here.  Other formats
go through trimesh (io.meshes).
"""
from __future__ import annotations

import os

import numpy as np

from ..errors import ShadelabError
from ..scene import Material


def _floats(rows: list[list[str]], n: int, path: str, what: str) -> np.ndarray:
    try:
        arr = np.array([r[:n] if len(r) >= n else r + ["0"] * (n - len(r)) for r in rows], dtype=np.float64)
    except ValueError:
        raise ShadelabError(f"a '{what}' line holds something that is not a number", file=path, field=what) from None
    return arr.reshape(-1, n)


def read_obj(path: str):
    """Parse an OBJ file.

    Returns (positions (V,3), faces (F,3) into the split vertices, normals (V,3) or None,
    uvs (V,2) or None, position_id (V,), face_material (F,), materials (tuple of Material|None)).
    Polygons become fans from their first vertex; negative (relative) indices are honoured.
    """
    try:
        with open(path, "rb") as f:
            text = f.read().decode("utf-8", errors="replace")
    except OSError as e:
        raise ShadelabError(f"cannot read mesh: {e.strerror or e}", file=path) from None
    v_rows, vt_rows, vn_rows = [], [], []
    corners: list[tuple[int, int, int]] = []   # (v, vt, vn) per triangle corner, 0-based, -1 = none
    face_mtl: list[int] = []
    mtl_names: list[str] = []
    mtllibs: list[str] = []
    current = -1
    for lineno, line in enumerate(text.replace("\\\n", " ").splitlines(), 1):
        parts = line.split()
        if not parts:
            continue
        key = parts[0]
        if key == "v":
            v_rows.append(parts[1:4])
        elif key == "vt":
            vt_rows.append(parts[1:3])
        elif key == "vn":
            vn_rows.append(parts[1:4])
        elif key == "f":
            refs = []
            for tok in parts[1:]:
                idx = tok.split("/")
                try:
                    vi = _index(idx[0], len(v_rows))
                    ti = _index(idx[1], len(vt_rows)) if len(idx) > 1 and idx[1] else -1
                    ni = _index(idx[2], len(vn_rows)) if len(idx) > 2 and idx[2] else -1
                except ValueError:
                    raise ShadelabError(f"line {lineno}: bad face index {tok!r}", file=path, field="f") from None
                refs.append((vi, ti, ni))
            if len(refs) < 3:
                raise ShadelabError(f"line {lineno}: a face needs at least 3 vertices", file=path, field="f")
            for k in range(1, len(refs) - 1):        # fan from the first vertex
                corners += [refs[0], refs[k], refs[k + 1]]
                face_mtl.append(current)
        elif key == "usemtl":
            name = line.strip()[6:].strip()
            if name not in mtl_names:
                mtl_names.append(name)
            current = mtl_names.index(name)
        elif key == "mtllib":
            mtllibs.append(line.strip()[6:].strip())
    if not corners:
        raise ShadelabError("no faces", file=path, field="f")
    v = _floats(v_rows, 3, path, "v")
    c = np.array(corners, dtype=np.int64).reshape(-1, 3)
    for col, (arr_len, what) in enumerate(((len(v_rows), "v"), (len(vt_rows), "vt"), (len(vn_rows), "vn"))):
        bad = (c[:, col] >= arr_len) | (c[:, col] < -1)
        if np.any(bad):
            raise ShadelabError(f"a face refers to {what} number {int(c[bad, col][0]) + 1}, "
                                f"but the file has {arr_len}", file=path, field="f")
    # split vertices by (v, vt, vn), numbered in order of first use
    uniq, first, inverse = np.unique(c, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    keys = uniq[order]
    faces = rank[inverse.reshape(-1)].reshape(-1, 3)
    positions = v[keys[:, 0]]
    uvs = None
    if vt_rows:
        vt = _floats(vt_rows, 2, path, "vt")
        uvs = np.where(keys[:, 1:2] >= 0, vt[np.maximum(keys[:, 1], 0)], 0.0)
    normals = None
    if vn_rows and np.any(keys[:, 2] >= 0):
        vn = _floats(vn_rows, 3, path, "vn")
        normals = vn[np.maximum(keys[:, 2], 0)]
        missing = keys[:, 2] < 0
        if np.any(missing):
            from ..mesh import area_weighted_normals
            normals[missing] = area_weighted_normals(positions, faces, keys[:, 0])[missing]
    materials = _materials(path, mtllibs, mtl_names)
    fm = np.array(face_mtl, dtype=np.int32)
    return positions, faces, normals, uvs, keys[:, 0].copy(), fm, materials


def _index(tok: str, count: int) -> int:
    i = int(tok)
    if i == 0:
        raise ValueError
    return i - 1 if i > 0 else count + i


def _materials(obj_path: str, mtllibs: list[str], names: list[str]) -> tuple:
    """Materials in usemtl order; a name not found in any MTL (or no MTL) gets None = default."""
    found: dict[str, Material] = {}
    base = os.path.dirname(os.path.abspath(obj_path))
    for lib in mtllibs:
        mtl_path = os.path.normpath(os.path.join(base, lib))
        if not os.path.exists(mtl_path):
            continue   # a missing MTL leaves the default material, as in most viewers
        found.update(read_mtl(mtl_path))
    return tuple(found.get(n) for n in names)


_COLOR_KEYS = {"ka": "ambient", "kd": "diffuse", "ks": "specular", "ke": "emission"}
_MAP_KEYS = {"map_kd": "diffuse_map", "map_bump": "normal_map", "bump": "normal_map", "norm": "normal_map"}


def read_mtl(path: str) -> dict[str, Material]:
    """Parse an MTL file: Ka Kd Ks Ns Ke map_Kd map_Bump/bump/norm (map options ignored, last wins)."""
    try:
        with open(path, "rb") as f:
            text = f.read().decode("utf-8", errors="replace")
    except OSError as e:
        raise ShadelabError(f"cannot read material library: {e.strerror or e}", file=path) from None
    base = os.path.dirname(os.path.abspath(path))
    out: dict[str, Material] = {}
    name, fields = None, {}

    def flush():
        if name is not None:
            try:
                out[name] = Material(**fields, source=path)
            except ShadelabError as e:
                raise ShadelabError(e.reason, file=path, field=f"{name}.{e.field.split('.')[-1]}") from None

    for lineno, line in enumerate(text.splitlines(), 1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        key = parts[0].lower()
        if key == "newmtl":
            flush()
            name, fields = line.strip()[6:].strip(), {}
        elif name is None:
            continue
        elif key in _COLOR_KEYS:
            try:
                vals = [float(x) for x in parts[1:4]]
            except ValueError:
                raise ShadelabError(f"line {lineno}: not a number", file=path, field=f"{name}.{parts[0]}") from None
            if len(vals) == 1:
                vals = vals * 3
            fields[_COLOR_KEYS[key]] = tuple(vals)
        elif key == "ns":
            try:
                fields["shininess"] = float(parts[1])
            except (ValueError, IndexError):
                raise ShadelabError(f"line {lineno}: not a number", file=path, field=f"{name}.Ns") from None
        elif key in _MAP_KEYS:
            fields[_MAP_KEYS[key]] = os.path.normpath(os.path.join(base, _map_file(parts[1:])))
    flush()
    return out


# options of MTL map statements and how many values each takes
_MAP_OPTIONS = {"-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1, "-imfchan": 1,
                "-mm": 2, "-o": 3, "-s": 3, "-t": 3, "-texres": 1, "-type": 1}


def _is_number(tok: str) -> bool:
    try:
        float(tok)
        return True
    except ValueError:
        return False


def _map_file(args: list[str]) -> str:
    """The file name of a map statement, after its options (``-bm 0.5``, ``-s 1 1 1`` ...)."""
    i = 0
    while i < len(args) - 1 and args[i].lower() in _MAP_OPTIONS:
        opt = args[i].lower()
        i += 1
        if opt in ("-o", "-s", "-t", "-mm"):   # up to n numbers
            taken = 0
            while taken < _MAP_OPTIONS[opt] and i < len(args) - 1 and _is_number(args[i]):
                i, taken = i + 1, taken + 1
        else:                                   # exactly one value
            i += 1
    return " ".join(args[i:])
