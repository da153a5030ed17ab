"""The viewer's state (a JSON tree the page sends whole) <-> Scene, and its export.

A state is the part of a scene the page can change, in the contract's schema and units
(world space, degrees, linear colours):

    {"image":  {"width": 512, "height": 512, "samples": 1},
     "render": {every [render] field: shading, lighting, ..., mistakes: [names]},
     "camera": {every [camera] field},
     "lights": [{every [[lights]] field; position/direction/spot_cutoff may be null}],
     "materials": [one per object of the scene: null (the object's own) or
                   {"ambient", "diffuse", "specular", "emission": [r, g, b], "shininess": s}],
     "term": "color" | an AOV name (terms.py),
     "b": null | {"render": {...}, "term": ...}      # the B side of the split view
     "wire": false, "gizmo": true}                   # overlays wanted (wireframe, light handles)

Meshes, transforms, maps, background and transfer stay those of the scene the server
was started with: the page cannot name a file.  scene_from_state() applies a state to
that scene with dataclasses.replace; errors are ShadelabError naming the state's field.
export_toml() writes the scene a state gives as a scene file that ``shadelab render``
reads back to the same image.
"""
from __future__ import annotations

import dataclasses
import json
import os
import shlex
from typing import Any

from ..errors import ShadelabError
from ..scene import Camera, Light, Material, Object, RenderSettings, Scene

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
#: the [render]/[image] fields `shadelab render` has options for
_CLI_RENDER = ("shading", "lighting", "viewer", "space", "flat_normal")


def _jsonable(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_jsonable(x) for x in v]
    return v


def material_fields(m: Material) -> dict:
    return {k: _jsonable(getattr(m, k)) for k in _MATERIAL_FIELDS}


def shown_material(obj: Object) -> Material:
    """The material the page shows for an object: its own, else its mesh's first, else the default."""
    if obj.material is not None:
        return obj.material
    mats = getattr(obj.mesh, "materials", ()) if obj.mesh is not None and not isinstance(obj.mesh, str) else ()
    if isinstance(obj.mesh, str):
        try:
            from ..io.meshes import load_mesh
            mats = load_mesh(obj.mesh).materials
        except ShadelabError:
            mats = ()
    for m in mats or ():
        if m is not None:
            return m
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


def _relabel(e: ShadelabError, where: str) -> ShadelabError:
    """A dataclass's error ("lights.position") with the state's path ("lights[1].position")."""
    last = (e.field or "").split(".")[-1]
    return ShadelabError(e.reason, field=f"{where}.{last}" if last else where)


def _render_settings(base: RenderSettings, table: Any, where: str) -> RenderSettings:
    table = dict(_table(table, _RENDER_FIELDS, where))
    if "mistakes" in table and isinstance(table["mistakes"], list):
        table["mistakes"] = tuple(table["mistakes"])
    try:
        return dataclasses.replace(base, **table)
    except ShadelabError as e:
        raise _relabel(e, where) from None


def _whole(v: Any, where: str, hi: int) -> int:
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= hi:
        raise ShadelabError(f"expected a whole number in [1, {hi}], got {str(v)[:40]}", field=where)
    return v


def check_state(state: Any) -> dict:
    """The top level of a state checked (unknown keys, kinds); the fields are checked as they are applied."""
    return _table(state, _TOP, "state")


def scene_from_state(base: Scene, state: Any, side: str = "a") -> Scene:
    """`base` with the state's values (side "b": with its B render settings).  Raises ShadelabError."""
    state = check_state(state)
    scene = base
    if "image" in state:
        im = _table(state["image"], ("width", "height", "samples"), "image")
        w = _whole(im.get("width", base.image.width), "image.width", MAX_SIDE)
        h = _whole(im.get("height", base.image.height), "image.height", MAX_SIDE)
        s = _whole(im.get("samples", base.image.samples), "image.samples", 16)
        if w * h * s * s > MAX_SAMPLES_TOTAL:
            raise ShadelabError(f"{w}x{h} with {s}x{s} samples is {w * h * s * s} samples; the viewer renders at "
                                f"most {MAX_SAMPLES_TOTAL}", field="image")
        scene = dataclasses.replace(scene, image=dataclasses.replace(base.image, width=w, height=h, samples=s))
    if "render" in state:
        scene = dataclasses.replace(scene, render=_render_settings(base.render, state["render"], "render"))
    if side == "b":
        b = state.get("b")
        if not isinstance(b, dict):
            raise ShadelabError("no B side in this state", field="b")
        _table(b, ("render", "term"), "b")
        if "render" in b:
            scene = dataclasses.replace(scene, render=_render_settings(scene.render, b["render"], "b.render"))
    if "camera" in state:
        cam = _table(state["camera"], _CAMERA_FIELDS, "camera")
        try:
            camera = dataclasses.replace(base.camera, **cam)
        except ShadelabError as e:
            raise _relabel(e, "camera") from None
        scene = dataclasses.replace(scene, camera=camera)
    if "lights" in state:
        lights_in = state["lights"]
        if not isinstance(lights_in, list) or len(lights_in) > MAX_LIGHTS:
            raise ShadelabError(f"expected a list of at most {MAX_LIGHTS} lights", field="lights")
        lights = []
        for i, lt in enumerate(lights_in):
            lt = _table(lt, _LIGHT_FIELDS, f"lights[{i}]")
            lt = {k: v for k, v in lt.items() if v is not None}
            if "type" not in lt:
                raise ShadelabError("required: one of directional, point, spot", field=f"lights[{i}].type")
            try:
                lights.append(Light(**lt))
            except ShadelabError as e:
                raise _relabel(e, f"lights[{i}]") from None
        scene = dataclasses.replace(scene, lights=tuple(lights))
    if "materials" in state:
        mats = state["materials"]
        if not isinstance(mats, list) or len(mats) != len(base.objects):
            raise ShadelabError(f"expected a list of {len(base.objects)} materials (one per object, or null)",
                                field="materials")
        objects = []
        for i, (obj, m) in enumerate(zip(base.objects, mats)):
            if m is None:
                objects.append(obj)
                continue
            m = _table(m, _MATERIAL_FIELDS, f"objects[{i}].material")
            keep = shown_material(obj)       # the maps stay those of the material it replaces
            try:
                mat = Material(**{**material_fields(keep), **m}, diffuse_map=keep.diffuse_map,
                               normal_map=keep.normal_map, source=keep.source)
            except ShadelabError as e:
                raise _relabel(e, f"objects[{i}].material") from None
            objects.append(obj if mat == obj.material else dataclasses.replace(obj, material=mat))
        scene = dataclasses.replace(scene, objects=tuple(objects))
    return scene


def term_of(state: dict, side: str = "a") -> str:
    term = state.get("term", "color") if side == "a" else (state.get("b") or {}).get("term", state.get("term", "color"))
    if not isinstance(term, str) or len(term) > 40:
        raise ShadelabError("expected a term name", field="term" if side == "a" else "b.term")
    return term


# ---------------------------------------------------------------------------------------- export

def scene_tree(scene: Scene) -> dict:
    """A scene as a tree in the contract's schema, every field written (mesh and map paths absolute)."""
    im, rs, cam = scene.image, scene.render, scene.camera
    tree: dict[str, Any] = {
        "image": {k: _jsonable(getattr(im, k)) for k in ("width", "height", "background", "samples", "transfer")},
        "render": {k: _jsonable(getattr(rs, k)) for k in _RENDER_FIELDS},
        "camera": {k: _jsonable(getattr(cam, k)) for k in _CAMERA_FIELDS},
        "lights": [{k: _jsonable(getattr(lt, k)) for k in _LIGHT_FIELDS if getattr(lt, k) is not None}
                   for lt in scene.lights],
        "objects": [],
    }
    for i, obj in enumerate(scene.objects):
        o: dict[str, Any] = {}
        if obj.primitive is not None:
            o["primitive"] = obj.primitive
            for k, v in obj.params:
                o[k] = int(v) if k in ("rings", "segments") else v
        else:
            path = obj.mesh if isinstance(obj.mesh, str) else getattr(obj.mesh, "source", None)
            if not isinstance(path, str):
                raise ShadelabError("an in-memory mesh (no file) cannot be written to a scene file; save it as "
                                    "a mesh file and view that", field=f"objects[{i}].mesh")
            o["mesh"] = os.path.abspath(path)
        if obj.matrix is not None:
            o["matrix"] = _jsonable(obj.matrix)
        else:
            o.update(translate=list(obj.translate), rotate=list(obj.rotate), scale=list(obj.scale))
        o["weld"] = obj.weld
        if obj.material is not None:
            m = material_fields(obj.material)
            for k in ("diffuse_map", "normal_map"):
                if getattr(obj.material, k):
                    m[k] = os.path.abspath(getattr(obj.material, k))
            o["material"] = m
        tree["objects"].append(o)
    return tree


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)          # shortest text that reads back to the same double
    if isinstance(v, str):
        return json.dumps(v)    # a TOML basic string (\uXXXX escapes are TOML too)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"no TOML for {type(v).__name__}")


def tree_toml(tree: dict) -> str:
    """The tree of scene_tree() as TOML text."""
    out: list[str] = []

    def table(header: str, t: dict) -> None:
        out.append(header)
        out.extend(f"{k} = {_toml_value(v)}" for k, v in t.items() if not isinstance(v, dict))
        out.append("")

    for name in ("image", "render", "camera"):
        table(f"[{name}]", tree[name])
    for lt in tree["lights"]:
        table("[[lights]]", lt)
    for o in tree["objects"]:
        table("[[objects]]", o)
        if "material" in o:
            table("[objects.material]", o["material"])
    return "\n".join(out)


def export_toml(scene: Scene) -> str:
    """The scene file of a scene (try overrides.scene_to_tree/tree_to_toml first when they exist)."""
    try:
        from .. import overrides as ov       # issue 25's shared writer, once it is on main
        return ov.tree_to_toml(ov.scene_to_tree(scene))
    except ImportError:
        pass
    return "# written by shadelab view\n" + tree_toml(scene_tree(scene))


def render_command(base: Scene, scene: Scene, backend: str = "cpu", export_name: str = "shadelab-view.toml") -> str:
    """The `shadelab render` command for `scene`: the original file with options when the options
    say everything that changed, else the exported scene file."""
    args = ["shadelab", "render"]
    scene_file = base.source is not None and os.path.splitext(base.source)[1].lower() in (".toml", ".json")
    mesh_file = base.source is not None and not scene_file
    size_changed = (scene.image.width, scene.image.height) != (base.image.width, base.image.height)
    same_rest = (scene_file or (mesh_file and not size_changed)) \
        and scene.camera == base.camera and scene.lights == base.lights \
        and len(scene.objects) == len(base.objects) \
        and all(a is b or a.material == b.material for a, b in zip(scene.objects, base.objects)) \
        and scene.image.background == base.image.background and scene.image.transfer == base.image.transfer \
        and all(getattr(scene.render, k) == getattr(base.render, k) for k in _RENDER_FIELDS if k not in _CLI_RENDER)
    if same_rest:
        args.append(base.source)
        for k in _CLI_RENDER:
            if getattr(scene.render, k) != getattr(base.render, k):
                args += ["--" + k.replace("_", "-"), getattr(scene.render, k)]
        if size_changed:
            args += ["--size", f"{scene.image.width}x{scene.image.height}"]
        if scene.image.samples != base.image.samples:
            args += ["--samples", str(scene.image.samples)]
    else:
        args.append(export_name)
    if backend != "cpu":
        args += ["--backend", backend]
    return " ".join(shlex.quote(a) for a in args)
