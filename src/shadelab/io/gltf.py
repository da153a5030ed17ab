"""glTF / GLB through trimesh: node transforms applied, NORMAL/TANGENT/TEXCOORD_0 used as given,
pbrMetallicRoughness baseColor (factor, texture), normalTexture and emissiveFactor as the material.

glTF has no ambient or specular colours: k_a and k_s keep the contract's defaults
(0.2 grey, black), k_d = baseColorFactor.rgb, emission = emissiveFactor.
"""
from __future__ import annotations

import os
import tempfile

import numpy as np

from ..errors import ShadelabError
from ..mesh import Mesh
from ..scene import Material


def load_gltf(path: str) -> Mesh:
    import trimesh
    scene = trimesh.load(path, process=False, force="scene")
    parts = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geom = scene.geometry[name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        parts.append((np.asarray(transform, np.float64), geom))
    if not parts:
        raise ShadelabError("no triangle meshes in the file", file=path, field="meshes")
    pos, fcs, nrm, uvs, tan, fmat, mats = [], [], [], [], [], [], []
    offset = 0
    any_uv = any(getattr(g.visual, "uv", None) is not None for _, g in parts)
    any_tan = all("tangent" in _attrs(g) for _, g in parts)
    for M, g in parts:
        v = np.asarray(g.vertices, np.float64)
        lin = M[:3, :3]
        pos.append(v @ lin.T + M[:3, 3])
        own_n = "vertex_normals" in g._cache.cache
        n = np.asarray(g.vertex_normals, np.float64) if own_n else None
        if n is None:
            from ..mesh import area_weighted_normals
            n = area_weighted_normals(v, np.asarray(g.faces), np.arange(len(v)))
        nrm.append(n @ np.linalg.inv(lin))           # inverse transpose, row vectors
        uv = getattr(g.visual, "uv", None)
        uvs.append(np.asarray(uv, np.float64) if uv is not None and len(uv) == len(v) else np.zeros((len(v), 2)))
        if any_tan:
            t = np.asarray(_attrs(g)["tangent"], np.float64).reshape(len(v), 4)
            tan.append(np.concatenate([t[:, :3] @ lin.T, t[:, 3:4]], 1))
        fcs.append(np.asarray(g.faces, np.int64) + offset)
        fmat.append(np.full(len(g.faces), len(mats), np.int32))
        mats.append(_material(path, getattr(g.visual, "material", None)))
        offset += len(v)
    return Mesh(np.concatenate(pos), np.concatenate(fcs), np.concatenate(nrm),
                np.concatenate(uvs) if any_uv else None, np.concatenate(tan) if any_tan else None,
                np.concatenate(fmat), tuple(mats), None, path)


def _attrs(g) -> dict:
    return {k.lower(): v for k, v in getattr(g, "vertex_attributes", {}).items()}


_tex_dir: str | None = None


def _save_image(img, stem: str) -> str:
    """Embedded glTF images are written once to a temporary folder so maps are paths like any other."""
    global _tex_dir
    if _tex_dir is None:
        _tex_dir = tempfile.mkdtemp(prefix="shadelab-gltf-")
    out = os.path.join(_tex_dir, f"{stem}_{id(img)}.png")
    if not os.path.exists(out):
        img.save(out)
    return out


def _material(path: str, m) -> Material | None:
    if m is None:
        return None
    fields = {}
    base = getattr(m, "baseColorFactor", None)
    if base is not None:
        b = np.asarray(base, np.float64).reshape(-1)
        if b.max() > 1.0:
            b = b / 255.0
        fields["diffuse"] = tuple(b[:3])
    emissive = getattr(m, "emissiveFactor", None)
    if emissive is not None:
        fields["emission"] = tuple(np.asarray(emissive, np.float64).reshape(-1)[:3])
    tex = getattr(m, "baseColorTexture", None)
    if tex is not None:
        fields["diffuse_map"] = _save_image(tex, "base")
    nt = getattr(m, "normalTexture", None)
    if nt is not None:
        fields["normal_map"] = _save_image(nt, "normal")
    return Material(**fields, source=path)
