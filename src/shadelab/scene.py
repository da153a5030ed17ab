"""Scene description: frozen dataclasses, defaults in one place, checks in __post_init__.

Everything here is plain data (tuples of floats, strings), so a Scene is cheap to
copy (``dataclasses.replace``) and hashable.  Meshes are referenced by path or
primitive name, or held as a ``Mesh``/``trimesh.Trimesh`` object (compared by identity).
Positions and directions of lights are in world space; angles in degrees.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from .errors import ShadelabError

Vec3 = tuple[float, float, float]

SHADINGS = ("flat", "gouraud", "phong")
LIGHTINGS = ("phong", "blinn-phong")
VIEWERS = ("local", "infinite")
SPACES = ("object", "world", "eye", "tangent")
FLAT_NORMALS = ("face", "provoking")
BLINN_EXPONENTS = ("same", "matched")
CULLS = ("none", "back", "front")
TRANSFERS = ("linear", "srgb")
PROJECTIONS = ("perspective", "orthographic")
LIGHT_TYPES = ("directional", "point", "spot")
PRIMITIVES = ("sphere", "cube", "plane", "torus")
#: the classic mistakes of ../shared/spec/teaching.md, in its table's order ([render] mistakes)
MISTAKES = ("normals-by-model-matrix", "no-renormalize", "no-specular-guard", "unclamped-diffuse",
            "reflect-sign", "unnormalized-half", "clamp-after-pow", "light-in-world", "no-attenuation",
            "viewer-at-origin", "gl-vertex-clamp", "no-srgb")


#: the largest magnitude a number in a scene may have: beyond it, squares and products in the
#: lighting and the transforms could overflow float64 to infinity (and then to NaN pixels)
MAX_MAGNITUDE = 1e30


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _vec(value: Any, name: str, n: int = 3) -> tuple[float, ...]:
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__iter__"):
        raise ShadelabError(f"expected {n} numbers, got {_short(value)}", field=name)
    try:
        out = tuple(_num(x, name) for x in value)
    except ShadelabError:
        raise ShadelabError(f"expected {n} finite numbers, got {_short(value)}", field=name) from None
    if len(out) != n:
        raise ShadelabError(f"expected {n} numbers, got {len(out)}", field=name)
    return out


def _num(value: Any, name: str) -> float:
    if isinstance(value, (bool, str, bytes)):
        raise ShadelabError(f"expected a number, got {_short(value)}", field=name)
    try:
        out = float(value)
    except (TypeError, ValueError, OverflowError):
        raise ShadelabError(f"expected a number, got {_short(value)}", field=name) from None
    if not math.isfinite(out):
        raise ShadelabError(f"must be finite, got {out}", field=name)
    if abs(out) > MAX_MAGNITUDE:
        raise ShadelabError(f"must be at most {MAX_MAGNITUDE:g} in magnitude, got {out:g}", field=name)
    return out


def check_positions(positions: Any, file: str | None, field: str) -> None:
    """Vertex coordinates must be finite and at most MAX_MAGNITUDE: with every other number of a scene
    bounded the same way, no square or product on the way to a pixel can overflow (no NaN pixels)."""
    import numpy as np
    try:
        p = np.asarray(positions, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ShadelabError(f"expected an (N, 3) array of numbers: {e}", file=file, field=field) from None
    if p.size == 0:
        return
    with np.errstate(invalid="ignore"):
        worst = float(np.max(np.abs(p)))
    if not worst <= MAX_MAGNITUDE:     # NaN fails too
        raise ShadelabError(f"vertex coordinates reach {worst:.3g}; at most {MAX_MAGNITUDE:g} in magnitude "
                            "is supported (scale the mesh down)", file=file, field=field)


def _choice(value: Any, name: str, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise ShadelabError(f"must be one of {', '.join(choices)}; got {value!r}", field=name)
    return value


def _setv(obj: Any, attr: str, value: Any) -> None:
    object.__setattr__(obj, attr, value)


@dataclass(frozen=True)
class ImageSettings:
    width: int = 512
    height: int = 512
    background: Vec3 = (0.0, 0.0, 0.0)
    samples: int = 1
    transfer: str = "linear"

    def __post_init__(self) -> None:
        for name in ("width", "height", "samples"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ShadelabError(f"must be a whole number >= 1, got {v!r}", field=f"image.{name}")
        if self.samples > 16:
            raise ShadelabError(f"at most 16 samples per axis, got {self.samples}", field="image.samples")
        _setv(self, "background", _vec(self.background, "image.background"))
        _choice(self.transfer, "image.transfer", TRANSFERS)


@dataclass(frozen=True)
class RenderSettings:
    shading: str = "phong"
    lighting: str = "blinn-phong"
    viewer: str = "local"
    space: str = "eye"
    flat_normal: str = "face"
    global_ambient: Vec3 = (0.0, 0.0, 0.0)
    attenuate_ambient: bool = False
    blinn_exponent: str = "same"
    two_sided: bool = False
    cull: str = "none"
    #: deliberate classic mistakes (names of MISTAKES), sorted and without repeats
    mistakes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        _choice(self.shading, "render.shading", SHADINGS)
        _choice(self.lighting, "render.lighting", LIGHTINGS)
        _choice(self.viewer, "render.viewer", VIEWERS)
        _choice(self.space, "render.space", SPACES)
        _choice(self.flat_normal, "render.flat_normal", FLAT_NORMALS)
        _choice(self.blinn_exponent, "render.blinn_exponent", BLINN_EXPONENTS)
        _choice(self.cull, "render.cull", CULLS)
        _setv(self, "global_ambient", _vec(self.global_ambient, "render.global_ambient"))
        for name in ("attenuate_ambient", "two_sided"):
            if not isinstance(getattr(self, name), bool):
                raise ShadelabError(f"expected true or false, got {getattr(self, name)!r}", field=f"render.{name}")
        mistakes = self.mistakes
        if isinstance(mistakes, str):
            mistakes = (mistakes,)
        if not isinstance(mistakes, (list, tuple)):
            raise ShadelabError(f"expected a list of mistake names, got {_short(mistakes)}", field="render.mistakes")
        for name in mistakes:
            if name not in MISTAKES:
                import difflib
                near = difflib.get_close_matches(str(name), MISTAKES, n=1)
                hint = f"did you mean {near[0]!r}?" if near else f"known: {', '.join(MISTAKES)}"
                raise ShadelabError(f"unknown mistake {name!r}; {hint}", field="render.mistakes")
        _setv(self, "mistakes", tuple(sorted(set(mistakes), key=MISTAKES.index)))


@dataclass(frozen=True)
class Camera:
    """A look-at camera; eye, target, up in world space."""

    eye: Vec3 = (0.0, 0.0, 3.0)
    target: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    projection: str = "perspective"
    fov_y: float = 45.0
    height: float = 2.0
    near: float = 0.1
    far: float = 100.0

    def __post_init__(self) -> None:
        for name in ("eye", "target", "up"):
            _setv(self, name, _vec(getattr(self, name), f"camera.{name}"))
        _choice(self.projection, "camera.projection", PROJECTIONS)
        for name in ("fov_y", "height", "near", "far"):
            _setv(self, name, _num(getattr(self, name), f"camera.{name}"))
        if not 0.0 < self.fov_y < 180.0:
            raise ShadelabError(f"must be in (0, 180) degrees, got {self.fov_y}", field="camera.fov_y")
        if self.height <= 0.0:
            raise ShadelabError(f"must be > 0, got {self.height}", field="camera.height")
        if self.near <= 0.0:
            raise ShadelabError(f"must be > 0, got {self.near}", field="camera.near")
        if self.far <= self.near:
            raise ShadelabError(f"must be greater than near ({self.near}), got {self.far}", field="camera.far")
        fwd = [t - e for t, e in zip(self.target, self.eye)]
        if math.sqrt(sum(x * x for x in fwd)) < 1e-12:
            raise ShadelabError("eye and target are the same point", field="camera.target")
        cx = (fwd[1] * self.up[2] - fwd[2] * self.up[1], fwd[2] * self.up[0] - fwd[0] * self.up[2],
              fwd[0] * self.up[1] - fwd[1] * self.up[0])
        if math.sqrt(sum(x * x for x in cx)) < 1e-12 * max(1.0, math.sqrt(sum(x * x for x in fwd))):
            raise ShadelabError("up is zero or parallel to the view direction", field="camera.up")


@dataclass(frozen=True)
class Light:
    """One light; position and direction in world space (direction = the way the light travels)."""

    type: str
    position: Vec3 | None = None
    direction: Vec3 | None = None
    ambient: Vec3 = (0.0, 0.0, 0.0)
    diffuse: Vec3 = (1.0, 1.0, 1.0)
    specular: Vec3 = (1.0, 1.0, 1.0)
    attenuation: Vec3 = (1.0, 0.0, 0.0)
    spot_cutoff: float | None = None
    spot_exponent: float = 0.0

    def __post_init__(self) -> None:
        _choice(self.type, "lights.type", LIGHT_TYPES)
        for name in ("ambient", "diffuse", "specular", "attenuation"):
            _setv(self, name, _vec(getattr(self, name), f"lights.{name}"))
        if self.type in ("point", "spot"):
            if self.position is None:
                raise ShadelabError(f"required for a {self.type} light", field="lights.position")
            _setv(self, "position", _vec(self.position, "lights.position"))
        elif self.position is not None:
            _setv(self, "position", _vec(self.position, "lights.position"))
        if self.type in ("directional", "spot"):
            if self.direction is None:
                raise ShadelabError(f"required for a {self.type} light", field="lights.direction")
        if self.direction is not None:
            _setv(self, "direction", _vec(self.direction, "lights.direction"))
            if math.sqrt(sum(x * x for x in self.direction)) == 0.0:
                raise ShadelabError("must not be the zero vector", field="lights.direction")
        if self.type == "spot":
            if self.spot_cutoff is None:
                raise ShadelabError("required for a spot light", field="lights.spot_cutoff")
        if self.spot_cutoff is not None:
            _setv(self, "spot_cutoff", _num(self.spot_cutoff, "lights.spot_cutoff"))
            if not 0.0 < self.spot_cutoff <= 180.0:
                raise ShadelabError(f"must be in (0, 180] degrees, got {self.spot_cutoff}", field="lights.spot_cutoff")
        _setv(self, "spot_exponent", _num(self.spot_exponent, "lights.spot_exponent"))
        if self.spot_exponent < 0:
            raise ShadelabError(f"must be >= 0, got {self.spot_exponent}", field="lights.spot_exponent")
        a, b, c = self.attenuation
        if min(a, b, c) < 0 or a + b + c <= 0:
            raise ShadelabError(f"[a, b, c] must be >= 0 and not all zero, got {list(self.attenuation)}",
                                field="lights.attenuation")


@dataclass(frozen=True)
class Material:
    """Phong material; texture paths are absolute or relative to the current folder."""

    ambient: Vec3 = (0.2, 0.2, 0.2)
    diffuse: Vec3 = (0.8, 0.8, 0.8)
    specular: Vec3 = (0.0, 0.0, 0.0)
    shininess: float = 0.0
    emission: Vec3 = (0.0, 0.0, 0.0)
    diffuse_map: str | None = None
    normal_map: str | None = None
    #: where the material came from (scene or MTL file), for error messages
    source: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        for name in ("ambient", "diffuse", "specular", "emission"):
            _setv(self, name, _vec(getattr(self, name), f"material.{name}"))
        _setv(self, "shininess", _num(self.shininess, "material.shininess"))
        if self.shininess < 0:
            raise ShadelabError(f"must be >= 0, got {self.shininess}", field="material.shininess")
        for name in ("diffuse_map", "normal_map"):
            v = getattr(self, name)
            if v is not None and not isinstance(v, str):
                raise ShadelabError(f"expected a file path, got {v!r}", field=f"material.{name}")


def _singular3(a: tuple[tuple[float, ...], ...]) -> bool:
    """Whether the 3x3 matrix a (rows) is singular to float64 precision: its determinant is 0, or
    tiny next to the product of its column lengths (so it does not refuse a merely small scale, as
    diag(1e-20, 1, 1), but does refuse columns that are parallel to within rounding)."""
    import numpy as np
    m = np.array(a, np.float64)
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        lengths = np.linalg.norm(m, axis=0)
        if not np.all(lengths > 0):
            return True
        det = np.linalg.det(m / lengths)          # columns scaled to unit length: |det| <= 1
    return not abs(det) > 1e-12


@dataclass(frozen=True)
class Object:
    """One object: a mesh (path, primitive name, Mesh or trimesh.Trimesh) and its model transform.

    The model matrix (world_from_object) is ``matrix`` when given, else
    T * Rz * Ry * Rx * S with rotations in degrees.
    """

    mesh: Any = None
    primitive: str | None = None
    params: tuple[tuple[str, float], ...] = ()
    translate: Vec3 = (0.0, 0.0, 0.0)
    rotate: Vec3 = (0.0, 0.0, 0.0)
    scale: Vec3 = (1.0, 1.0, 1.0)
    matrix: tuple[tuple[float, ...], ...] | None = None
    weld: bool = False
    material: Material | None = None

    def __post_init__(self) -> None:
        if (self.mesh is None) == (self.primitive is None):
            raise ShadelabError("give exactly one of mesh or primitive", field="objects.mesh")
        if self.primitive is not None:
            _choice(self.primitive, "objects.primitive", PRIMITIVES)
        if not isinstance(self.mesh, (str, type(None))) and hasattr(self.mesh, "faces"):
            # a Mesh or trimesh.Trimesh given in code (files are checked when they are read)
            source = getattr(self.mesh, "source", None)
            check_positions(self.mesh.positions if hasattr(self.mesh, "positions") else self.mesh.vertices,
                            source if isinstance(source, str) else None, "objects.mesh")
        for name in ("translate", "rotate", "scale"):
            _setv(self, name, _vec(getattr(self, name), f"objects.{name}"))
        if self.matrix is not None:
            try:
                rows = tuple(_vec(r, "objects.matrix", 4) for r in self.matrix)
            except ShadelabError:
                raise ShadelabError("expected 4 rows of 4 finite numbers", field="objects.matrix") from None
            if len(rows) != 4:
                raise ShadelabError(f"expected 4 rows, got {len(rows)}", field="objects.matrix")
            if _singular3(tuple(r[:3] for r in rows[:3])):
                raise ShadelabError("the 3x3 part is singular (it flattens the object), so the model matrix "
                                    "has no inverse and the normals no normal matrix", field="objects.matrix")
            _setv(self, "matrix", rows)
        elif any(s == 0.0 for s in self.scale):
            raise ShadelabError(f"a zero scale flattens the object, so the model matrix has no inverse and "
                                f"the normals no normal matrix; got {list(self.scale)}", field="objects.scale")
        if not isinstance(self.weld, bool):
            raise ShadelabError(f"expected true or false, got {self.weld!r}", field="objects.weld")
        _setv(self, "params", tuple(sorted((str(k), _num(v, f"objects.{k}")) for k, v in dict(self.params).items())))

    def __hash__(self) -> int:  # meshes given as objects hash by identity
        mesh_key = self.mesh if isinstance(self.mesh, (str, type(None))) else id(self.mesh)
        return hash((mesh_key, self.primitive, self.params, self.translate, self.rotate, self.scale,
                     self.matrix, self.weld, self.material))


@dataclass(frozen=True)
class Scene:
    """A whole scene.  ``base_dir`` resolves relative mesh paths (the scene file's folder)."""

    objects: tuple[Object, ...] = ()
    lights: tuple[Light, ...] = ()
    camera: Camera = Camera()
    image: ImageSettings = ImageSettings()
    render: RenderSettings = RenderSettings()
    source: str | None = field(default=None, compare=False)
    base_dir: str = field(default=".", compare=False)

    def __post_init__(self) -> None:
        _setv(self, "objects", tuple(self.objects))
        _setv(self, "lights", tuple(self.lights))

    def _repr_png_(self) -> bytes | None:
        """Jupyter's inline view: a preview render (CPU, 256 px on the long side), as PNG bytes."""
        from .notebook import scene_png
        return scene_png(self)

    @classmethod
    def load(cls, path: str) -> "Scene":
        """Parse a .toml/.json scene file, or wrap a mesh file in a default scene."""
        from .scenefile import load_scene
        return load_scene(path)

    def with_overrides(self, **overrides: Any) -> "Scene":
        """Return a copy with [render]/[image] fields replaced (the command-line options)."""
        render_fields = {f.name for f in dataclasses.fields(RenderSettings)}
        image_fields = {f.name for f in dataclasses.fields(ImageSettings)}
        r, i = {}, {}
        for k, v in overrides.items():
            if v is None:
                continue
            if k in render_fields:
                r[k] = v
            elif k in image_fields:
                i[k] = v
            elif k == "size":
                i["width"], i["height"] = v
            else:
                raise ShadelabError(f"unknown override {k!r}", field=k)
        return dataclasses.replace(self, render=dataclasses.replace(self.render, **r),
                                   image=dataclasses.replace(self.image, **i))
