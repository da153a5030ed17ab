"""The viewer's state (a JSON tree the page sends whole) -> Scene, and its export.

A state is the part of a scene the page can change, in the contract's schema and units
(world space, degrees, linear colours):

    {"image":  {"width": 512, "height": 512, "samples": 1},
     "render": {every [render] field: shading, lighting, ..., mistakes: [names]},
     "camera": {every [camera] field},
     "lights": [{every [[lights]] field; position/direction/spot_cutoff may be null}],
     "materials": [one per object of the scene: null (the object's own) or
                   {"ambient", "diffuse", "specular", "emission": [r, g, b], "shininess": s}],
     "term": "color" | an AOV name (terms.py),
     "b": null | {"render": {...}, "term": ...},     # the B side of the split view
     "wire": false, "gizmo": true}                  # overlays wanted (wireframe, light handles)

Meshes, transforms, maps, background and transfer stay those of the scene the server was started
with: the page cannot name a file.  A state is turned into the list of changes it makes to that
scene, as overrides paths and values (state_changes: only what differs), and applied by
overrides.apply_many, so every check and message of the scene format applies and the export is
exact: the scene file (overrides.scene_to_tree / tree_to_toml) and the command
``shadelab render SCENE --set PATH=VALUE ...``, which applies the same changes to the same file.
"""
from __future__ import annotations

import dataclasses
import os
import shlex
from typing import Any

from .. import overrides as ov
from ..errors import ShadelabError
from ..scene import Camera, Light, Material, RenderSettings, Scene

#: largest image side, and the most samples (width * height * samples^2) one frame may have
MAX_SIDE = 4096
MAX_SAMPLES_TOTAL = 1 << 23
MAX_LIGHTS = 32

_RENDER_FIELDS = tuple(f.name for f in dataclasses.fields(RenderSettings))
_CAMERA_FIELDS = tuple(f.name for f in dataclasses.fields(Camera))
_LIGHT_FIELDS = tuple(f.name for f in dataclasses.fields(Light))
_MATERIAL_COLOURS = ("ambient", "diffuse", "specular", "emission")
_MATERIAL_FIELDS = _MATERIAL_COLOURS + ("shininess",)
_TOP = ("image", "render", "camera", "lights", "materials", "term", "b", "wire", "gizmo")
#: keys of the state that only the overlays read (they do not change the pixels)
OVERLAY_KEYS = ("wire", "gizmo")


def _jsonable(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_jsonable(x) for x in v]
    return v


def material_fields(m: Material) -> dict:
    return {k: _jsonable(getattr(m, k)) for k in _MATERIAL_FIELDS}


def shown_material(scene: Scene, i: int) -> Material:
    """The material object i renders with: the scene's, else its mesh's own (the first face's, as
    overrides starts from), else the defaults."""
    obj = scene.objects[i]
    if obj.material is not None:
        return obj.material
    if obj.primitive is None:
        try:
            from ..prepare import resolve_mesh
            mesh = resolve_mesh(obj, scene.base_dir)
            if mesh.materials and len(mesh.faces):
                m = mesh.materials[int(mesh.face_material[0])]
                if m is not None:
                    return m
        except ShadelabError:
            pass
    return Material()


def initial_state(scene: Scene) -> dict:
    """The state that gives `scene` itself."""
    return {
        "image": {"width": scene.image.width, "height": scene.image.height, "samples": scene.image.samples},
        "render": {k: _jsonable(getattr(scene.render, k)) for k in _RENDER_FIELDS},
        "camera": {k: _jsonable(getattr(scene.camera, k)) for k in _CAMERA_FIELDS},
        "lights": [{k: _jsonable(getattr(lt, k)) for k in _LIGHT_FIELDS} for lt in scene.lights],
        "materials": [material_fields(o.material) if o.material is not None else None for o in scene.objects],
        "term": "color",
        "b": None,
        "wire": False,
        "gizmo": True,
    }


def _table(value: Any, allowed: tuple[str, ...], where: str) -> dict:
    if not isinstance(value, dict):
        raise ShadelabError(f"expected an object, got {type(value).__name__}", field=where)
    for k in value:
        if k not in allowed:
            raise ShadelabError(f"unknown key {str(k)[:40]!r}", field=f"{where}.{str(k)[:40]}")
    return value


def _whole(v: Any, where: str, hi: int) -> int:
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
        raise ShadelabError(f"expected a whole number in [1, {hi}], got {str(v)[:40]}", field=where)
    return v


def check_state(state: Any) -> dict:
    """The top level of a state checked (unknown keys, kinds); the fields are checked as they are applied."""
    return _table(state, _TOP, "state")


def _plain(v: Any) -> Any:
    """A state value as the scene tree holds it (tuples as lists, ints in float fields kept: the
    reader converts)."""
    return _jsonable(v)


def _canon(v: Any) -> Any:
    """A value to compare by: numbers as floats (the page's 2 is the scene's 2.0), sequences as lists."""
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return v
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, (list, tuple)):
        return [_canon(x) for x in v]
    if isinstance(v, dict):
        return {k: _canon(x) for k, x in v.items()}
    return v


def _differs(a: Any, b: Any) -> bool:
    return _canon(a) != _canon(b)


def state_changes(base: Scene, state: Any, side: str = "a") -> list[tuple[str, Any]]:
    """The (overrides path, value) changes the state makes to `base` (side "b": with the B side's
    render settings), only what differs, in an order in which each can be applied alone (what
    ``shadelab render --set`` does).  Raises ShadelabError for a state that is not one."""
    state = check_state(state)
    out: list[tuple[str, Any]] = []
    im = _table(state.get("image", {}), ("width", "height", "samples"), "image")
    w = _whole(im.get("width", base.image.width), "image.width", MAX_SIDE)
    h = _whole(im.get("height", base.image.height), "image.height", MAX_SIDE)
    n = _whole(im.get("samples", base.image.samples), "image.samples", 16)
    if w * h * n * n > MAX_SAMPLES_TOTAL:
        raise ShadelabError(f"{w}x{h} with {n}x{n} samples is {w * h * n * n} samples; the viewer renders at "
                            f"most {MAX_SAMPLES_TOTAL}", field="image")
    for k, v in (("width", w), ("height", h), ("samples", n)):
        if v != getattr(base.image, k):
            out.append((f"image.{k}", v))
    renders = [("render", state.get("render", {}))]
    if side == "b":
        b = state.get("b")
        if not isinstance(b, dict):
            raise ShadelabError("no B side in this state", field="b")
        renders.append(("b.render", _table(b, ("render", "term"), "b").get("render", {})))
    wanted = {}
    for where, table in renders:
        wanted.update(_table(table, _RENDER_FIELDS, where))
    for k, v in wanted.items():
        if _differs(v, getattr(base.render, k)):
            out.append((f"render.{k}", _plain(v)))
    if "camera" in state:
        cam = _table(state["camera"], _CAMERA_FIELDS, "camera")
        if any(_differs(v, getattr(base.camera, k)) for k, v in cam.items()):
            # the whole table: a framed camera (Scene.framed) becomes this one, whatever the size
            out.append(("camera", {**{k: _plain(getattr(base.camera, k)) for k in _CAMERA_FIELDS}, **cam}))
    if "lights" in state:
        lights = state["lights"]
        if not isinstance(lights, list) or len(lights) > MAX_LIGHTS:
            raise ShadelabError(f"expected a list of at most {MAX_LIGHTS} lights", field="lights")
        tables, cleared = [], []
        for i, lt in enumerate(lights):
            lt = _table(lt, _LIGHT_FIELDS, f"lights.{i}")
            tables.append({k: _plain(v) for k, v in lt.items() if v is not None})
            cleared.append({k for k, v in lt.items() if v is None})
        if len(tables) != len(base.lights):
            out.append(("lights", tables))
        else:
            for i, (t, old) in enumerate(zip(tables, base.lights)):
                if t.get("type", old.type) != old.type or any(getattr(old, k) is not None for k in cleared[i]):
                    out.append((f"lights.{i}", t))       # another type, or a field taken away: the whole table
                    continue
                for k in _LIGHT_FIELDS:
                    if k in t and _differs(t[k], getattr(old, k)):
                        out.append((f"lights.{i}.{k}", t[k]))
    if "materials" in state:
        mats = state["materials"]
        if not isinstance(mats, list) or len(mats) != len(base.objects):
            raise ShadelabError(f"expected a list of {len(base.objects)} materials (one per object, or null)",
                                field="materials")
        for i, m in enumerate(mats):
            if m is None:
                continue
            m = _table(m, _MATERIAL_FIELDS, f"objects.{i}.material")
            shown = shown_material(base, i)
            for k in _MATERIAL_FIELDS:
                if k in m and _differs(m[k], getattr(shown, k)):
                    out.append((f"objects.{i}.material.{k}", _plain(m[k])))
    return out


def scene_from_state(base: Scene, state: Any, side: str = "a") -> Scene:
    """`base` with the state's changes (side "b": with its B render settings).  Raises ShadelabError
    naming the field (as an overrides path)."""
    changes = state_changes(base, state, side)
    return ov.apply_many(base, changes) if changes else base


def term_of(state: dict, side: str = "a") -> str:
    term = state.get("term", "color") if side == "a" else (state.get("b") or {}).get("term", state.get("term", "color"))
    if not isinstance(term, str) or len(term) > 40:
        raise ShadelabError("expected a term name", field="term" if side == "a" else "b.term")
    return term


# ---------------------------------------------------------------------------------------- export

def export_toml(scene: Scene) -> str:
    """The scene file of a scene: Scene.load reads it back to an equal Scene (mesh and map paths
    absolute).  ShadelabError for a mesh held in memory with no file."""
    return "# written by shadelab view\n" + ov.tree_to_toml(ov.scene_to_tree(scene))


def render_command(base: Scene, state: dict, side: str = "a", backend: str = "cpu",
                   export_name: str = "shadelab-view.toml") -> str:
    """The `shadelab render` command for a state: the scene's own file with one ``--set`` per change
    (the same changes, applied by the same code, so the same PNG), or, for a scene given in memory,
    the exported scene file."""
    args = ["shadelab", "render"]
    if base.source is not None and os.path.isfile(base.source):
        args.append(base.source)
        for path, value in state_changes(base, state, side):
            args += ["--set", f"{path}={ov._toml_value(value, path)}"]
    else:
        args.append(export_name)
    if backend != "cpu":
        args += ["--backend", backend]
    return " ".join(shlex.quote(a) for a in args)
