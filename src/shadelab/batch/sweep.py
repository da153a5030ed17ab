"""Sweep files -> jobs: the axes, their Cartesian product, each job's name, scene tree and key.

The contract is ../shared/spec/batch.md.  A sweep file (TOML or JSON) holds

    base = "scene.toml"        # a scene or mesh file relative to the sweep file, or an inline [base]
    name = "{index:04d}"       # the output name template
    [axes]                     # each key a dotted path as overrides.apply takes it, in file order
    "render.shading" = ["flat", "phong"]                  # a list of values
    "objects.0.mesh" = { glob = "meshes/*.obj" }          # files, sorted by name ({mesh}: the stem)
    "camera.orbit" = { frames = 8 }                       # shadelab turntable's frames (degrees)
    "lights" = [[{type = "point", position = [2, 2, 2]}], [...]]   # light sets (each replaces all lights)

Jobs are the product of the axes in file order, the last axis fastest, ``index`` from 0.  Every
value is applied to the base scene, and every job's scene built, before anything renders: a bad
value is a ShadelabError naming the sweep file, the axis and the value.
"""
from __future__ import annotations

import glob as globmod
import hashlib
import itertools
import json
import math
import os
import string
from dataclasses import dataclass
from typing import Any

from ..errors import ShadelabError
from ..scene import Scene

#: the keys a sweep file may have
SWEEP_KEYS = ("base", "name", "axes")
DEFAULT_NAME = "{index:04d}"
#: the axis kinds read here: the orbit (not a field of the scene) and light sets (a list of lists)
ORBIT, LIGHT_SETS = "camera.orbit", "lights"
#: path parts that hold a file name: a value is a path relative to the sweep file ({part}: its stem)
FILE_PARTS = ("mesh", "diffuse_map", "normal_map")
#: PNG options: the same as `shadelab render` writes (io.images.write_png fast=True); part of the key
PNG = {"format": "png", "compress_level": 1}


@dataclass(frozen=True)
class Axis:
    """One axis of a sweep: its path as written, and per value what the sidecar records (``values``,
    JSON), what the name template gets (``labels``) and what is applied to the scene (``applied``)."""

    path: str
    values: tuple
    labels: tuple
    applied: tuple

    @property
    def field(self) -> str:
        """The name-template field of this axis: the last part of its path."""
        return self.path.rstrip("+").split(".")[-1]


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file: the base scene, the name template and the axes in file order."""

    file: str
    base: Scene
    name: str = DEFAULT_NAME
    axes: tuple[Axis, ...] = ()


@dataclass(frozen=True)
class Job:
    """One image of a sweep.  ``scene`` is the job's canonical scene tree (the contract's schema,
    absolute file paths, keys sorted): what a worker renders and what the sidecar holds."""

    index: int
    name: str
    values: dict
    scene: dict
    key: str


# ---------------------------------------------------------------------------------------- loading

def load_sweep(path: str) -> Sweep:
    """Read and check a sweep file (every axis value applied to the base scene once)."""
    from ..scenefile import read_tree
    path = os.fspath(path)
    tree = read_tree(path)
    if not isinstance(tree, dict):
        raise ShadelabError("expected a table", file=path)
    for key in tree:
        if key not in SWEEP_KEYS:
            import difflib
            near = difflib.get_close_matches(str(key), SWEEP_KEYS, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else f"; valid keys: {', '.join(SWEEP_KEYS)}"
            raise ShadelabError(f"unknown key{hint}", file=path, field=str(key))
    folder = os.path.dirname(os.path.abspath(path))
    base = _base_scene(tree.get("base"), path, folder)
    name = tree.get("name", DEFAULT_NAME)
    if not isinstance(name, str) or not name:
        raise ShadelabError(f"expected a name template such as {DEFAULT_NAME!r}, got {name!r}", file=path,
                            field="name")
    axes_in = tree.get("axes", {})
    if not isinstance(axes_in, dict):
        raise ShadelabError("expected a table of axes ([axes])", file=path, field="axes")
    axes = tuple(_axis(p, v, base, path, folder) for p, v in axes_in.items())
    sweep = Sweep(file=path, base=base, name=name, axes=axes)
    _check_template(sweep)
    return sweep


def _base_scene(value: Any, file: str, folder: str) -> Scene:
    from ..scenefile import parse_tree
    if value is None:
        raise ShadelabError("required: a scene or mesh file (base = \"scene.toml\") or an inline [base] table",
                            file=file, field="base")
    if isinstance(value, str):
        scene_path = os.path.normpath(os.path.join(folder, value))
        if not os.path.isfile(scene_path):
            raise ShadelabError(f"no such file: {scene_path}", file=file, field="base")
        return Scene.load(scene_path)
    if isinstance(value, dict):
        try:
            return parse_tree(value, file, folder)
        except ShadelabError as e:
            raise ShadelabError(e.reason, file=file, field="base." + e.field if e.field else "base") from None
    raise ShadelabError(f"expected a file path or a table, got {_short(value)}", file=file, field="base")


def _axis(path: Any, spec: Any, base: Scene, file: str, folder: str) -> Axis:
    """The values of one axis, each checked by applying it to the base scene."""
    field = f"axes.{path}"
    if not isinstance(path, str) or not path:
        raise ShadelabError("expected a dotted path", file=file, field=field)
    if path == ORBIT:
        values, lights = _orbit_angles(spec, file, field)
        labels = values
        applied = tuple((a, lights) for a in values)
    elif path == LIGHT_SETS:
        values, labels = _light_sets(spec, file, field)
        applied = values
    elif isinstance(spec, dict):
        if set(spec) != {"glob"} or not isinstance(spec["glob"], str):
            raise ShadelabError("expected a list of values or {glob = \"PATTERN\"}", file=file, field=field)
        matches = sorted(globmod.glob(os.path.join(folder, spec["glob"]), recursive=True))
        matches = [m for m in matches if os.path.isfile(m)]
        if not matches:
            raise ShadelabError(f"glob {spec['glob']!r} matches no files (relative to {folder})", file=file,
                                field=field)
        values = tuple(os.path.relpath(m, folder).replace(os.sep, "/") for m in matches)
        applied = tuple(os.path.abspath(m) for m in matches)
        labels = tuple(_stem(v) for v in values)
    elif isinstance(spec, list):
        if not spec:
            raise ShadelabError("expected at least one value", file=file, field=field)
        values = tuple(spec)
        if path.split(".")[-1] in FILE_PARTS:
            applied = tuple(_file_value(v, folder, file, field) for v in values)
            labels = tuple(_stem(v) for v in values)
        else:
            applied = labels = values
    else:
        raise ShadelabError(f"expected a list of values or a table, got {_short(spec)}", file=file, field=field)
    axis = Axis(path=path, values=values, labels=labels, applied=applied)
    for value, given in zip(axis.applied, axis.values):
        try:
            apply_value(base, path, value)
        except ShadelabError as e:
            raise ShadelabError(f"value {_short(given)}: {e}", file=file, field=field) from None
    return axis


def _orbit_angles(spec: Any, file: str, field: str) -> tuple[tuple[float, ...], str]:
    """camera.orbit: {frames = N} (the angles k * degrees / N, k = 0 .. N-1, degrees = 360 by
    default: shadelab turntable's frames), {angles = [...]} or a plain list of angles (degrees);
    lights = "camera" (default: they turn with the camera) or "world".  Returns (angles, lights)."""
    from ..turntable import LIGHT_MODES
    lights = "camera"
    if isinstance(spec, list):
        angles = spec
    elif isinstance(spec, dict):
        unknown = set(spec) - {"frames", "degrees", "angles", "lights"}
        if unknown or ("frames" in spec) == ("angles" in spec) or ("degrees" in spec and "frames" not in spec):
            raise ShadelabError("expected {frames = N} (with degrees = D, lights = \"world\" if wanted), "
                                "{angles = [...]} or a list of angles", file=file, field=field)
        lights = spec.get("lights", "camera")
        if lights not in LIGHT_MODES:
            raise ShadelabError(f"lights: must be one of {', '.join(LIGHT_MODES)}; got {lights!r}", file=file,
                                field=field)
        if "angles" in spec:
            angles = spec["angles"]
            if not isinstance(angles, list):
                raise ShadelabError(f"angles: expected a list of angles, got {_short(angles)}", file=file,
                                    field=field)
        else:
            frames, total = spec["frames"], spec.get("degrees", 360.0)
            if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
                raise ShadelabError(f"frames: expected a whole number >= 1, got {frames!r}", file=file,
                                    field=field)
            if isinstance(total, bool) or not isinstance(total, (int, float)) or not math.isfinite(total):
                raise ShadelabError(f"degrees: expected a number, got {total!r}", file=file, field=field)
            angles = [k * total / frames for k in range(frames)]
    else:
        raise ShadelabError(f"expected {{frames = N}} or a list of angles, got {_short(spec)}", file=file,
                            field=field)
    out = []
    for a in angles:
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a):
            raise ShadelabError(f"value {_short(a)}: expected an angle in degrees", file=file, field=field)
        out.append(float(a))
    if not out:
        raise ShadelabError("expected at least one angle", file=file, field=field)
    return tuple(out), lights


def _light_sets(spec: Any, file: str, field: str) -> tuple[tuple, tuple]:
    """lights: a list of light sets (each a list of light tables), or {sets = [...], names = [...]};
    {lights} in the name is the set's name, else its position on the axis."""
    names = None
    if isinstance(spec, dict):
        if set(spec) - {"sets", "names"} or "sets" not in spec:
            raise ShadelabError("expected a list of light sets or {sets = [...], names = [...]}", file=file,
                                field=field)
        names, spec = spec.get("names"), spec["sets"]
    if not isinstance(spec, list) or not spec:
        raise ShadelabError("expected a list of light sets (each a list of light tables)", file=file, field=field)
    for i, s in enumerate(spec):
        if not isinstance(s, list) or not all(isinstance(t, dict) for t in s):
            raise ShadelabError(f"set {i}: expected a list of light tables, got {_short(s)}", file=file,
                                field=field)
    if names is None:
        names = list(range(len(spec)))
    elif not isinstance(names, list) or len(names) != len(spec) or not all(isinstance(n, str) for n in names):
        raise ShadelabError(f"names: expected {len(spec)} strings, one per set", file=file, field=field)
    return tuple(spec), tuple(names)


def _file_value(value: Any, folder: str, file: str, field: str) -> str:
    if not isinstance(value, str) or not value or "\0" in value:
        raise ShadelabError(f"value {_short(value)}: expected a file path", file=file, field=field)
    path = os.path.normpath(os.path.join(folder, value))
    if not os.path.isfile(path):
        raise ShadelabError(f"value {_short(value)}: no such file: {path}", file=file, field=field)
    return path


def _stem(value: Any) -> str:
    return os.path.splitext(os.path.basename(str(value)))[0]


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


# ---------------------------------------------------------------------------------- applying values

def apply_value(scene: Scene, path: str, value: Any) -> Scene:
    """The scene with one axis value set: the one place where a sweep meets the scene
    (overrides.apply, the grammar of --set; `lights` with a light set replaces every light)."""
    return apply_values(scene, [(path, value)])


def apply_values(scene: Scene, changes: list[tuple[str, Any]]) -> Scene:
    """The scene with a job's axis values set: every path but camera.orbit by overrides.apply_many
    (one rebuild of the scene), then the orbit (value: (degrees, lights)) by turntable.orbit, so
    that it turns the camera of the job's scene (with a framed camera, the one that frames the
    job's objects) exactly as `shadelab turntable` turns it."""
    from ..overrides import apply_many
    from ..turntable import orbit
    plain = [(p, v) for p, v in changes if p != ORBIT]
    if plain:
        scene = apply_many(scene, plain)
    for p, v in changes:
        if p == ORBIT:
            angle, lights = v
            scene = orbit(scene, angle, lights=lights)
    return scene


# ----------------------------------------------------------------------------------------- expanding

def expand(sweep: "Sweep | str | os.PathLike", backend: str = "cpu", aovs=(), aov_format: str = "exr") -> list[Job]:
    """Every job of a sweep (a Sweep or a sweep file), in the contract's order, each job's scene
    built (and so checked) and named; duplicate names are an error before anything renders.
    backend, aovs (per-term image names, `--aov`), aov_format: the output options, in the key."""
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    from .. import __version__
    from ..terms import check_aovs
    aovs = aov_names(aovs, aov_format)
    output = dict(PNG, aovs=list(aovs), aov_format=aov_format) if aovs else dict(PNG)
    hashes: dict = {}
    jobs, seen = [], {}
    for index, combo in enumerate(itertools.product(*(range(len(a.values)) for a in sweep.axes))):
        values = {axis.path: axis.values[k] for axis, k in zip(sweep.axes, combo)}
        name = _name(sweep, index, combo)
        if name in seen:
            raise ShadelabError(f"jobs {seen[name]} and {index} are both named {name!r}; use more axes "
                                "(or {index}) in the template", file=sweep.file, field="name")
        seen[name] = index
        try:
            scene = apply_values(sweep.base, [(axis.path, axis.applied[k]) for axis, k in zip(sweep.axes, combo)])
            tree = canonical(scene_tree(scene))
            if aovs:
                check_aovs(list(aovs), len(scene.lights), field="--aov")
        except ShadelabError as e:
            raise ShadelabError(f"job {index} {_short(values)}: {e}", file=sweep.file, field="axes") from None
        jobs.append(Job(index=index, name=name, values=values, scene=tree,
                        key=job_key(tree, __version__, backend, hashes, output)))
    return jobs


def aov_names(aovs, aov_format: str = "exr") -> tuple[str, ...]:
    """The per-term image names asked for (a list of names or of comma-separated names, as
    `--aov` takes them), and a check that `aov_format` can be written here."""
    from ..io.aovs import FORMATS
    names = tuple(n.strip() for a in ([aovs] if isinstance(aovs, str) else aovs or ()) for n in str(a).split(",")
                  if n.strip())
    if names and aov_format not in FORMATS:
        raise ShadelabError(f"must be one of {', '.join(FORMATS)}, got {aov_format!r}", field="--aov-format")
    if names and aov_format == "exr":
        try:
            import OpenEXR  # noqa: F401
        except ImportError:
            raise ShadelabError("writing .exr needs the openexr package (pip install openexr), or use "
                                "--aov-format npy", field="--aov-format") from None
    return names


def _name(sweep: Sweep, index: int, combo: tuple) -> str:
    fields = {"index": index}
    for axis, k in zip(sweep.axes, combo):
        fields[axis.field] = axis.labels[k]
    try:
        name = sweep.name.format_map(fields)
    except (ValueError, TypeError, IndexError, KeyError, AttributeError) as e:
        raise ShadelabError(f"{sweep.name!r} for job {index}: {type(e).__name__}: {e}", file=sweep.file,
                            field="name") from None
    bad = (not name or name in (".", "..") or name.startswith(".") or any(c in name for c in "/\\\0")
           or name == "manifest" or not name.isprintable())
    if bad:
        raise ShadelabError(f"job {index} is named {name!r}: a name must be a plain file name (no slash, not "
                            "starting with a dot, not 'manifest')", file=sweep.file, field="name")
    return name


def _check_template(sweep: Sweep) -> None:
    """The template's fields are index and the axes' last path parts (each of one axis only)."""
    counts: dict[str, int] = {}
    for axis in sweep.axes:
        counts[axis.field] = counts.get(axis.field, 0) + 1
    try:
        parsed = list(string.Formatter().parse(sweep.name))
    except ValueError as e:
        raise ShadelabError(f"{sweep.name!r}: {e}", file=sweep.file, field="name") from None
    known = ["index", *counts]
    for _, field, _, _ in parsed:
        if field is None:
            continue
        head = field.split(".")[0].split("[")[0]
        if head == "index":
            continue
        if head not in counts:
            raise ShadelabError(f"unknown field {{{head}}}; the fields are {', '.join(known)}",
                                file=sweep.file, field="name")
        if counts[head] > 1:
            raise ShadelabError(f"{{{head}}} is the last part of {counts[head]} axes; it names none of them",
                                file=sweep.file, field="name")


# ------------------------------------------------------------------------------------ trees and keys

def scene_tree(scene: Scene) -> dict:
    """The scene as a tree of the contract's schema (overrides.scene_to_tree: defaults filled in,
    file paths absolute; no camera table when the camera frames the objects)."""
    from ..overrides import scene_to_tree
    tree = scene_to_tree(scene)
    for i, obj in enumerate(tree.get("objects", [])):
        if "mesh" in obj and not isinstance(obj["mesh"], str):
            raise ShadelabError("a mesh held in memory; a batch needs mesh files", field=f"objects.{i}.mesh")
    return tree


def canonical(tree: Any) -> Any:
    """A JSON-able copy with every table's keys sorted (tuples as lists)."""
    if isinstance(tree, dict):
        return {str(k): canonical(tree[k]) for k in sorted(tree, key=str)}
    if isinstance(tree, (list, tuple)):
        return [canonical(v) for v in tree]
    return tree


def job_key(tree: dict, version: str, backend: str, hashes: dict | None = None, output: dict = PNG) -> str:
    """sha256 hex of the canonical JSON of the job's scene (mesh and map files by their content's
    sha256, not their paths), shadelab's version, the backend and the output options."""
    hashes = {} if hashes is None else hashes
    scene = json.loads(json.dumps(tree))
    for obj in scene.get("objects", []):
        if isinstance(obj.get("mesh"), str):
            obj["mesh"] = {"sha256": file_hash(obj["mesh"], hashes)}
        material = obj.get("material") or {}
        for k in ("diffuse_map", "normal_map"):
            if isinstance(material.get(k), str):
                material[k] = {"sha256": file_hash(material[k], hashes)}
    blob = json.dumps({"scene": scene, "shadelab": version, "backend": backend, "output": output},
                      sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(blob.encode()).hexdigest()


def file_hash(path: str, cache: dict) -> str:
    """sha256 hex of a file's bytes, remembered in `cache` by (path, size, mtime)."""
    try:
        st = os.stat(path)
    except OSError as e:
        raise ShadelabError(f"cannot read: {e.strerror or e}", file=path) from None
    k = (path, st.st_size, st.st_mtime_ns)
    if k not in cache:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        cache[k] = h.hexdigest()
    return cache[k]
