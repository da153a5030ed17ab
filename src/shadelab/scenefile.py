"""Scene files (TOML or JSON, one schema) -> Scene.  Errors name the file and the key.

This layer only converts values: defaults and checks live in the dataclasses of
``scene.py``.  Relative paths (meshes, maps) are resolved against the scene
file's folder here, so the Scene holds absolute paths.
"""
from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

from .errors import ShadelabError
from .scene import (PRIMITIVE_PARAMS, Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene)

MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf")
SCENE_EXTENSIONS = (".toml", ".json")

_TOP = ("image", "render", "camera", "lights", "objects")
_IMAGE = ("width", "height", "background", "samples", "transfer")
_RENDER = ("shading", "lighting", "viewer", "space", "flat_normal", "global_ambient",
           "attenuate_ambient", "blinn_exponent", "two_sided", "cull", "mistakes")
_CAMERA = ("eye", "target", "up", "projection", "fov_y", "height", "near", "far")
_LIGHT = ("type", "position", "direction", "ambient", "diffuse", "specular", "attenuation",
          "spot_cutoff", "spot_exponent")
_MATERIAL = ("ambient", "diffuse", "specular", "shininess", "emission", "diffuse_map", "normal_map")
_OBJECT = ("mesh", "primitive", "translate", "rotate", "scale", "matrix", "weld", "crease_angle", "material") \
    + PRIMITIVE_PARAMS
#: the tables and their keys, for "it belongs in [...]" hints
TABLES = {"": _TOP, "image": _IMAGE, "render": _RENDER, "camera": _CAMERA, "lights": _LIGHT,
          "objects": _OBJECT, "objects.material": _MATERIAL}


def _check_keys(table: Any, allowed: tuple[str, ...], where: str, file: str) -> dict:
    if not isinstance(table, dict):
        raise ShadelabError(f"expected a table, got {type(table).__name__}", file=file, field=where or "scene")
    for key in table:
        if key not in allowed:
            import difflib
            near = difflib.get_close_matches(str(key), allowed, n=1)
            table = _table_name(where)
            homes = [f"[{t}]" if t not in ("lights", "objects") else f"[[{t}]]"
                     for t, keys in TABLES.items() if t and t != table and key in keys]
            if homes and not near:
                hint = f"; it belongs in {' or '.join(homes)}"
            else:
                hint = f"; did you mean {near[0]!r}?" if near else f"; valid keys: {', '.join(allowed)}"
            raise ShadelabError(f"unknown key{hint}", file=file, field=f"{where}.{key}" if where else str(key))
    return table


def _table_name(where: str) -> str:
    """'objects[2].material' -> 'objects.material'; 'lights[0]' -> 'lights'."""
    import re
    return re.sub(r"\[\d+\]", "", where)


def _build(cls: Any, table: dict, where: str, file: str, **extra: Any) -> Any:
    """Construct a dataclass, re-labelling its errors with this file and the full field path."""
    _reject_nonfinite(table, where, file)
    try:
        return cls(**table, **extra)
    except ShadelabError as e:
        field = e.field or where
        if field and "." in field and where:
            field = where + "." + field.split(".", 1)[1]
        raise ShadelabError(e.reason, file=file, field=field) from None
    except TypeError as e:
        raise ShadelabError(str(e), file=file, field=where) from None


def _reject_nonfinite(value: Any, where: str, file: str) -> None:
    if isinstance(value, float) and not math.isfinite(value):
        raise ShadelabError(f"must be finite, got {value}", file=file, field=where)
    if isinstance(value, dict):
        for k, v in value.items():
            _reject_nonfinite(v, f"{where}.{k}" if where else str(k), file)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _reject_nonfinite(v, f"{where}[{i}]", file)


def _integer(table: dict, key: str, where: str, file: str) -> None:
    if key in table:
        v = table[key]
        if isinstance(v, float) and v.is_integer():
            table[key] = int(v)
        elif isinstance(v, bool) or not isinstance(v, int):
            raise ShadelabError(f"expected a whole number, got {v!r}", file=file, field=f"{where}.{key}")


def _path(value: Any, base: str, field: str, file: str, must_exist: bool = False) -> str:
    if not isinstance(value, str) or not value or "\0" in value:
        raise ShadelabError(f"expected a file path, got {value!r}", file=file, field=field)
    path = os.path.normpath(os.path.join(base, value))
    if must_exist and not os.path.isfile(path):
        why = "is a folder" if os.path.isdir(path) else "no such file"
        raise ShadelabError(f"{why}: {path}", file=file, field=field)
    return path


def parse_tree(tree: Any, file: str, base_dir: str) -> Scene:
    """Turn a parsed TOML/JSON tree into a Scene; ``file`` names the source in errors."""
    _check_keys(tree, _TOP, "", file)
    image = dict(_check_keys(tree.get("image", {}), _IMAGE, "image", file))
    for k in ("width", "height", "samples"):
        _integer(image, k, "image", file)
    render = _check_keys(tree.get("render", {}), _RENDER, "render", file)
    camera = _check_keys(tree.get("camera", {}), _CAMERA, "camera", file)
    lights_in = tree.get("lights", [])
    if not isinstance(lights_in, list):
        raise ShadelabError("expected an array of tables ([[lights]])", file=file, field="lights")
    objects_in = tree.get("objects", [])
    if not isinstance(objects_in, list):
        raise ShadelabError("expected an array of tables ([[objects]])", file=file, field="objects")

    lights = []
    for i, lt in enumerate(lights_in):
        where = f"lights[{i}]"
        _check_keys(lt, _LIGHT, where, file)
        if "type" not in lt:
            raise ShadelabError("required: one of directional, point, spot", file=file, field=f"{where}.type")
        lights.append(_build(Light, lt, where, file))

    objects = []
    for i, ot in enumerate(objects_in):
        where = f"objects[{i}]"
        ot = dict(_check_keys(ot, _OBJECT, where, file))
        material = None
        if "material" in ot:
            mt = dict(_check_keys(ot.pop("material"), _MATERIAL, f"{where}.material", file))
            for key in ("diffuse_map", "normal_map"):
                if key in mt:
                    mt[key] = _path(mt[key], base_dir, f"{where}.material.{key}", file)
            material = _build(Material, mt, f"{where}.material", file, source=file)
        if "mesh" in ot and (isinstance(ot["mesh"], str) or not hasattr(ot["mesh"], "faces")):
            # (a Mesh or trimesh.Trimesh held by the tree, from overrides.scene_to_tree, stays as it is)
            ot["mesh"] = _path(ot["mesh"], base_dir, f"{where}.mesh", file, must_exist=True)
        params = {k: ot.pop(k) for k in PRIMITIVE_PARAMS if k in ot}
        if params and "primitive" not in ot:
            raise ShadelabError("size parameters need a primitive", file=file,
                                field=f"{where}.{next(iter(params))}")
        for k, v in params.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ShadelabError(f"expected a number, got {v!r}", file=file, field=f"{where}.{k}")
        objects.append(_build(Object, ot, where, file, material=material, params=tuple(params.items())))

    # no [camera] table at all: the camera frames the objects for the image's aspect (Scene.framed)
    framed = "camera" not in tree
    image_settings = _build(ImageSettings, image, "image", file)
    render_settings = _build(RenderSettings, render, "render", file)
    camera_settings = _build(Camera, camera, "camera", file)
    try:
        return Scene(objects=tuple(objects), lights=tuple(lights), camera=camera_settings, image=image_settings,
                     render=render_settings, source=file, base_dir=base_dir, framed=framed)
    except ShadelabError as e:
        raise ShadelabError(e.reason, file=e.file or file, field=e.field) from None


def read_tree(path: str) -> Any:
    """Read a TOML or JSON file into a tree; syntax errors name the file and the line."""
    ext = os.path.splitext(path)[1].lower()
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise ShadelabError(f"cannot read scene: {e.strerror or e}", file=path) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ShadelabError("not UTF-8 text", file=path) from None
    if ext == ".json":
        import json
        try:
            return json.loads(text, parse_constant=lambda c: float(c))
        except (json.JSONDecodeError, RecursionError, ValueError) as e:
            raise ShadelabError(f"invalid JSON: {e}", file=path) from None
    try:
        import tomllib
    except ImportError:  # Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError, ValueError) as e:
        raise ShadelabError(f"invalid TOML: {e}", file=path) from None


def load_scene(path: str) -> Scene:
    """A scene file, or a mesh file wrapped in a default scene that frames it."""
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext in MESH_EXTENSIONS:
        return scene_for_mesh(path)
    if ext not in SCENE_EXTENSIONS:
        raise ShadelabError(f"unknown file type {ext or '(none)'!r}; expected a scene "
                            f"({', '.join(SCENE_EXTENSIONS)}) or a mesh ({', '.join(MESH_EXTENSIONS)})",
                            file=path)
    tree = read_tree(path)
    return parse_tree(tree, path, os.path.dirname(os.path.abspath(path)))


def scene_for_mesh(path: str) -> Scene:
    """A mesh alone (the contract's "Command line"): a camera that frames it (Scene.framed), its own
    MTL/glTF material or else a white one with a visible highlight (k_s 0.5, shininess 32), one
    directional light from over the viewer's right shoulder and a little global ambient (0.2)."""
    from .io.meshes import load_mesh
    from .framing import MESH_GLOBAL_AMBIENT, MESH_SHININESS, MESH_SPECULAR, default_lights
    path = os.path.abspath(path)
    mesh = load_mesh(path)
    if len(mesh.faces) == 0 or len(mesh.positions) == 0:
        raise ShadelabError("no triangles in the file", file=path, field="faces")
    own = any(m is not None for m in mesh.materials)
    material = None if own else Material(specular=(MESH_SPECULAR,) * 3, shininess=MESH_SHININESS)
    obj = Object(mesh=path, material=material)
    try:
        scene = Scene(objects=(obj,), source=path, base_dir=os.path.dirname(path), framed=True,
                      render=RenderSettings(global_ambient=MESH_GLOBAL_AMBIENT))
    except ShadelabError as e:      # a camera that frames it would sit beyond the supported range
        raise ShadelabError(e.reason, file=path, field="vertices") from None
    return dataclasses.replace(scene, lights=default_lights(scene.camera))
