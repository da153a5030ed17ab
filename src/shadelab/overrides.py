"""One way to name and set any field of a scene: dotted paths over the scene tree.

A path names a field of the contract's schema (../shared/spec/scene-format.md), tables by name and
arrays by index:

    render.shading                      objects.0.material.shininess     lights.1.position
    camera.fov_y                        image.width                      objects.*.material.specular
    lights+        (appends a table)    render.mistakes+  (appends to an array)

``*`` stands for every element of an array; ``NAME+`` appends the value to the array NAME; a table
value replaces the whole table.  Values are TOML values (``64``, ``[2, 3, 1]``, ``"flat"``,
``{type = "point", position = [0, 3, 0]}``); a bare word is a string (``flat``).

The change is made on the scene's tree (scene_to_tree), and the Scene is built again from it by the
scene file's own reader (scenefile.parse_tree), so every check and message of the file format applies;
errors are ShadelabError naming the path.  Relative paths in values (mesh, maps) are relative to the
scene file's folder, as in the file.

Special cases: ``objects.N.material.X`` on an object without a material of its own in the scene starts
from the mesh's own material (MTL/glTF: the first face's) if it has one, else the defaults;
``camera.X`` on a scene whose camera frames the objects (Scene.framed) starts from that framed camera
(which is then kept as written: the scene has a [camera] table now).  An object whose mesh is held in
memory (a Mesh or trimesh.Trimesh) keeps it: the tree holds the object where a path would be.
"""
from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import os
import re
from typing import Any

from .errors import ShadelabError
from .scene import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene

__all__ = ["apply", "apply_text", "apply_many", "parse_value", "scene_to_tree", "tree_to_toml", "paths"]

_BARE = re.compile(r"^[^\[\]{}\"'=\n\r]+$")


def parse_value(text: str) -> Any:
    """A TOML value (``64``, ``2.5``, ``true``, ``[2, 3, 1]``, ``"flat"``, ``{type = "point"}``); a bare
    word that is not one (``flat``, ``meshes/bunny.obj``) is that string."""
    import tomllib
    if not isinstance(text, str):
        raise ShadelabError(f"expected text, got {type(text).__name__}", field="value")
    stripped = text.strip()
    try:
        return tomllib.loads(f"v = {stripped}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        pass
    if stripped and _BARE.match(stripped):
        return stripped
    raise ShadelabError(f"not a TOML value: {text!r} (write strings in quotes, arrays as [1, 2, 3], "
                        "tables as {key = value})", field="value")


# --- scene -> tree -----------------------------------------------------------------------------------

def _floats(v) -> list[float]:
    return [float(x) for x in v]


def _abspath(path: str, base_dir: str) -> str:
    return os.path.normpath(os.path.join(os.path.abspath(base_dir), path))


def _material_tree(m: Material, base_dir: str) -> dict:
    t = {"ambient": _floats(m.ambient), "diffuse": _floats(m.diffuse), "specular": _floats(m.specular),
         "shininess": float(m.shininess), "emission": _floats(m.emission)}
    for key in ("diffuse_map", "normal_map"):
        v = getattr(m, key)
        if v is not None:
            t[key] = _abspath(v, base_dir)
    return t


def _camera_tree(c: Camera) -> dict:
    return {"eye": _floats(c.eye), "target": _floats(c.target), "up": _floats(c.up), "projection": c.projection,
            "fov_y": float(c.fov_y), "height": float(c.height), "near": float(c.near), "far": float(c.far)}


def _light_tree(lt: Light) -> dict:
    t: dict[str, Any] = {"type": lt.type}
    if lt.position is not None:
        t["position"] = _floats(lt.position)
    if lt.direction is not None:
        t["direction"] = _floats(lt.direction)
    t.update(ambient=_floats(lt.ambient), diffuse=_floats(lt.diffuse), specular=_floats(lt.specular),
             attenuation=_floats(lt.attenuation))
    if lt.spot_cutoff is not None:
        t["spot_cutoff"] = float(lt.spot_cutoff)
    t["spot_exponent"] = float(lt.spot_exponent)
    return t


def _object_tree(o: Object, base_dir: str) -> dict:
    t: dict[str, Any] = {}
    if o.primitive is not None:
        t["primitive"] = o.primitive
        for k, v in o.params:
            t[k] = float(v)
    elif isinstance(o.mesh, str):
        t["mesh"] = _abspath(o.mesh, base_dir)
    else:
        t["mesh"] = o.mesh              # a Mesh or trimesh.Trimesh held in memory
    t.update(translate=_floats(o.translate), rotate=_floats(o.rotate), scale=_floats(o.scale))
    if o.matrix is not None:
        t["matrix"] = [_floats(r) for r in o.matrix]
    t["weld"] = bool(o.weld)
    t["crease_angle"] = float(o.crease_angle)
    if o.material is not None:
        t["material"] = _material_tree(o.material, base_dir)
    return t


def scene_to_tree(scene: Scene) -> dict:
    """The scene as the contract's tree (what a scene file parses to), canonical: every default filled in,
    keys in the schema's order, numbers as floats (image width, height and samples as ints), mesh and map
    paths absolute, mistakes as a list.  A framed scene (Scene.framed) has no "camera" table, as its file
    had none.  Objects whose mesh is in memory hold the Mesh object under "mesh"."""
    if not isinstance(scene, Scene):
        raise ShadelabError(f"expected a Scene, got {type(scene).__name__}", field="scene")
    im, r = scene.image, scene.render
    tree: dict[str, Any] = {
        "image": {"width": int(im.width), "height": int(im.height), "background": _floats(im.background),
                  "samples": int(im.samples), "transfer": im.transfer},
        "render": {"shading": r.shading, "lighting": r.lighting, "viewer": r.viewer, "space": r.space,
                   "flat_normal": r.flat_normal, "global_ambient": _floats(r.global_ambient),
                   "attenuate_ambient": bool(r.attenuate_ambient), "blinn_exponent": r.blinn_exponent,
                   "two_sided": bool(r.two_sided), "cull": r.cull, "mistakes": list(r.mistakes)},
    }
    if not scene.framed:
        tree["camera"] = _camera_tree(scene.camera)
    tree["lights"] = [_light_tree(lt) for lt in scene.lights]
    tree["objects"] = [_object_tree(o, scene.base_dir) for o in scene.objects]
    return tree


def _tree_to_scene(tree: dict, scene: Scene) -> Scene:
    from .scenefile import parse_tree
    base_dir = os.path.abspath(scene.base_dir)
    return parse_tree(tree, scene.source, base_dir)


# --- tree -> TOML --------------------------------------------------------------------------------------

def _toml_string(s: str) -> str:
    out = ['"']
    for ch in s:
        o = ord(ch)
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif o < 0x20 or o == 0x7F:
            out.append(f"\\u{o:04x}")
        elif 0xD800 <= o <= 0xDFFF:
            raise ShadelabError(f"cannot write the string {s!r} as TOML (it holds an undecodable byte)",
                                field="value")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _toml_value(v: Any, where: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ShadelabError(f"must be finite, got {v}", field=where)
        return repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x, f"{where}.{i}") for i, x in enumerate(v)) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x, f'{where}.{k}')}" for k, x in v.items()) + "}"
    source = getattr(v, "source", None)
    if hasattr(v, "faces") and isinstance(source, str) and os.path.isfile(source):
        return _toml_string(os.path.abspath(source))      # a Mesh read from a file: that file
    raise ShadelabError(f"cannot be written to a scene file: a {type(v).__name__} held in memory "
                        "(save the mesh to a file and name it)", field=where)


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_string(k)


def _toml_table(lines: list[str], header: str, table: dict, where: str) -> None:
    subtables = {k: v for k, v in table.items() if isinstance(v, dict)}
    lines.append(header)
    for k, v in table.items():
        if k not in subtables:
            lines.append(f"{_toml_key(k)} = {_toml_value(v, f'{where}.{k}')}")
    for k, v in subtables.items():
        name = header.strip("[]")
        _toml_table(lines, f"[{name}.{_toml_key(k)}]", v, f"{where}.{k}")


def tree_to_toml(tree: dict) -> str:
    """A scene tree (scene_to_tree's) as TOML text that Scene.load reads back to an equal Scene (mesh and
    map paths as in the tree: absolute from scene_to_tree).  A mesh held in memory is written as the file
    it was read from, if any; else ShadelabError naming the object."""
    if not isinstance(tree, dict):
        raise ShadelabError(f"expected a table, got {type(tree).__name__}", field="scene")
    lines: list[str] = []
    for key, value in tree.items():
        if isinstance(value, dict):
            _toml_table(lines, f"[{_toml_key(key)}]", value, key)
            lines.append("")
        elif isinstance(value, list) and value and all(isinstance(x, dict) for x in value):
            for i, item in enumerate(value):
                plain = {k: v for k, v in item.items() if not isinstance(v, dict)}
                lines.append(f"[[{_toml_key(key)}]]")
                for k, v in plain.items():
                    lines.append(f"{_toml_key(k)} = {_toml_value(v, f'{key}.{i}.{k}')}")
                for k, v in item.items():
                    if isinstance(v, dict):
                        _toml_table(lines, f"[{_toml_key(key)}.{_toml_key(k)}]", v, f"{key}.{i}.{k}")
                lines.append("")
        elif isinstance(value, list) and not value:
            continue                    # an empty array of tables: no entries
        else:
            lines.insert(0, f"{_toml_key(key)} = {_toml_value(value, key)}")
    return "\n".join(lines).rstrip() + "\n"


# --- setting a path ------------------------------------------------------------------------------------

#: every path's tables and their keys (for did-you-mean); arrays of tables as "NAME.*"
def _schema() -> dict[str, tuple[str, ...]]:
    from .scenefile import TABLES
    return {"": TABLES[""], "image": TABLES["image"], "render": TABLES["render"], "camera": TABLES["camera"],
            "lights.*": TABLES["lights"], "objects.*": TABLES["objects"],
            "objects.*.material": TABLES["objects.material"]}


def paths() -> list[str]:
    """Every settable field's path (arrays by ``*``), in the schema's order."""
    out = []
    for table, keys in _schema().items():
        for k in keys:
            full = f"{table}.{k}" if table else k
            if full not in ("lights", "objects", "image", "render", "camera", "objects.*.material"):
                out.append(full)
    return out


def _split(path: str) -> list[str]:
    if not isinstance(path, str) or not path.strip():
        raise ShadelabError("expected a dotted path such as render.shading or objects.0.material.shininess",
                            field=repr(path) if not isinstance(path, str) else "path")
    parts = [p.strip() for p in path.strip().split(".")]
    if any(not p for p in parts):
        raise ShadelabError("empty part in the path (two dots, or a dot at an end)", field=path)
    return parts


def _own_material(scene: Scene, obj: Object) -> dict:
    """The tree of the material an object without a scene material renders with: the mesh's own (the
    first face's), else the defaults."""
    mesh = None
    try:
        if obj.primitive is None:
            from .prepare import resolve_mesh
            mesh = resolve_mesh(obj, scene.base_dir)
    except ShadelabError:
        mesh = None
    if mesh is not None and mesh.materials and len(mesh.faces):
        m = mesh.materials[int(mesh.face_material[0])]
        if m is not None:
            return _material_tree(m, scene.base_dir)
    return _material_tree(Material(), scene.base_dir)


def _dotted(field: str | None) -> str:
    """'objects[0].material.shininess' -> 'objects.0.material.shininess'."""
    return re.sub(r"\[(\d+)\]", r".\1", field or "")


def _matches(pattern: list[str], field: str) -> bool:
    parts = field.split(".")
    if pattern and pattern[-1].endswith("+"):
        pattern = pattern[:-1] + [pattern[-1][:-1]]
        if len(parts) >= len(pattern):
            parts = parts[:len(pattern)]
    if len(parts) != len(pattern):
        return False
    return all(p == "*" or p == q for p, q in zip(pattern, parts))


def _set(node: Any, parts: list[str], value: Any, done: list[str], scene: Scene, obj_index: int | None) -> None:
    """Set parts (relative to node, a dict or list) to value; done: the parts walked so far (for messages)."""
    key, rest = parts[0], parts[1:]
    here = ".".join(done + [key])
    if isinstance(node, list):
        if key == "*":
            if not node:
                raise ShadelabError(f"{'.'.join(done)} is empty: no element for *", field=here)
            for i in range(len(node)):
                _set(node, [str(i)] + rest, value, done, scene, obj_index)
            return
        if key.endswith("+") and not rest and key == "+":
            node.append(copy.deepcopy(value))
            return
        try:
            i = int(key)
        except ValueError:
            raise ShadelabError(f"{'.'.join(done)} is an array: expected an index (0, 1, ...), * or +, got "
                                f"{key!r}", field=here) from None
        if not 0 <= i < len(node):
            raise ShadelabError(f"{'.'.join(done)} has {len(node)} entr{'y' if len(node) == 1 else 'ies'}: no "
                                f"index {i}" + (f" (append with {'.'.join(done)}+)" if done else ""), field=here)
        if done == ["objects"]:
            obj_index = i
        if not rest:
            node[i] = copy.deepcopy(value)
            return
        _set(node[i], rest, value, done + [key], scene, obj_index)
        return
    if not isinstance(node, dict):
        raise ShadelabError(f"{'.'.join(done)} is a value, not a table or an array", field=here)
    append = key.endswith("+") and not rest
    name = key[:-1] if append else key
    if name not in node:
        if done == [] and name == "camera":
            node["camera"] = _camera_tree(scene.camera)           # a framed camera, as it is now
        elif name == "material" and len(done) == 2 and done[0] == "objects" and obj_index is not None:
            node["material"] = _own_material(scene, scene.objects[obj_index])
        elif append:
            node[name] = []
        elif rest:
            _unknown(done, name, here)
    if append:
        target = node.get(name)
        if not isinstance(target, list):
            raise ShadelabError(f"{'.'.join(done + [name])} is not an array: nothing to append to", field=here)
        if name in ("lights", "objects") and not isinstance(value, dict):
            raise ShadelabError(f"expected a table such as {{type = \"point\", position = [0, 3, 0]}}, got "
                                f"{value!r}" if name == "lights" else
                                f"expected a table such as {{primitive = \"sphere\"}}, got {value!r}", field=here)
        target.append(copy.deepcopy(value))
        return
    if not rest:
        node[name] = copy.deepcopy(value)
        return
    _set(node[name], rest, value, done + [name], scene, obj_index)


def _unknown(done: list[str], name: str, here: str) -> None:
    table = ".".join("*" if p.isdigit() else p for p in done)
    keys = _schema().get(table, ())
    near = difflib.get_close_matches(name, keys, n=1)
    hint = f"did you mean {near[0]!r}?" if near else (f"valid keys: {', '.join(keys)}" if keys else "")
    where = ".".join(done) or "the scene"
    raise ShadelabError(f"{where} has no key {name!r}{'; ' + hint if hint else ''}", field=here)


def apply(scene: Scene, path: str, value: Any) -> Scene:
    """A copy of scene with the field at the dotted path set to value (see the module docstring).

    Raises ShadelabError with field=path (the reason names the actual field when it is another, e.g. a
    light made a spot light that lacks its spot_cutoff)."""
    return apply_many(scene, [(path, value)])


def apply_many(scene: Scene, changes) -> Scene:
    """apply() for several (path, value) pairs in order, rebuilding the Scene once (each path's errors
    name that path)."""
    if not isinstance(scene, Scene):
        raise ShadelabError(f"expected a Scene, got {type(scene).__name__}", field="scene")
    changes = list(changes)
    tree = scene_to_tree(scene)
    for path, value in changes:
        parts = _split(path)
        try:
            _set(tree, parts, value, [], scene, None)
        except ShadelabError as e:
            raise ShadelabError(e.reason, field=path) from None
    try:
        out = _tree_to_scene(tree, scene)
    except ShadelabError as e:
        field = _dotted(e.field)
        for path, _ in reversed(changes):
            if field and _matches(_split(path), field):
                raise ShadelabError(e.reason, field=path) from None
        if len(changes) == 1:
            reason = f"{field}: {e.reason}" if field else e.reason
            raise ShadelabError(reason, field=changes[0][0]) from None
        raise ShadelabError(e.reason, field=field or None) from None
    if out.base_dir == scene.base_dir:      # (a replace builds the Scene again: a framed one re-frames)
        return out
    return dataclasses.replace(out, base_dir=scene.base_dir)


def split_text(text: str) -> tuple[str, str]:
    """'PATH=VALUE' -> (PATH, VALUE text)."""
    if not isinstance(text, str) or "=" not in text:
        raise ShadelabError(f"expected PATH=VALUE (e.g. objects.0.material.shininess=64), got {text!r}",
                            field="--set")
    path, _, value = text.partition("=")
    return path.strip(), value


def apply_text(scene: Scene, text: str) -> Scene:
    """apply() with 'PATH=VALUE' text, VALUE in TOML syntax or a bare word (``render.shading=flat``)."""
    path, value = split_text(text)
    _split(path)
    try:
        parsed = parse_value(value)
    except ShadelabError as e:
        raise ShadelabError(e.reason, field=path) from None
    return apply(scene, path, parsed)
