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
        import difflib
        near = difflib.get_close_matches(str(value).lower(), choices, n=1) if isinstance(value, str) else []
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ShadelabError(f"must be one of {', '.join(choices)}; got {value!r}{hint}", field=name)
    return value


def _setv(obj: Any, attr: str, value: Any) -> None:
    object.__setattr__(obj, attr, value)


@dataclass(frozen=True)
class ImageSettings:
    """The ``[image]`` table: the output raster.

    width, height: pixels (whole numbers >= 1; default 512 x 512).
    background: linear RGB where nothing is drawn (default black).
    samples: supersampling per axis, 1..16 (N x N samples per pixel, box-filtered; 1 = off).
    transfer: "linear" (bytes = linear values) or "srgb" (the sRGB curve before quantizing).
    """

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
    """The ``[render]`` table: how the lighting is evaluated (../shared/spec/scene-format.md).

    shading: "flat" (once per triangle), "gouraud" (per vertex), "phong" (per pixel; default).
    lighting: "phong" (r.v) or "blinn-phong" (n.h; default).
    viewer: "local" (v towards the eye; default) or "infinite" (one v for every point).
    space: the frame the lighting is computed in: "object", "world", "eye" (default), "tangent".
    flat_normal: flat shading's normal: "face" (geometric, at the centroid; default) or "provoking"
        (the last vertex's colour, OpenGL's GL_FLAT).
    global_ambient: linear RGB, times k_a everywhere (GL_LIGHT_MODEL_AMBIENT; default 0).
    attenuate_ambient: True: each light's ambient term is attenuated too (OpenGL); default False.
    blinn_exponent: "same" (exponent = shininess; default) or "matched" (4 x shininess).
    two_sided: True: back faces are lit with the flipped normal; default False.
    cull: "none" (default), "back" or "front" (counter-clockwise is front).
    mistakes: names from MISTAKES (the teaching contract's classic mistakes), made on purpose.
    """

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
    """The ``[camera]`` table: a look-at camera; eye, target, up in world space.

    projection: "perspective" (fov_y: vertical field of view in degrees, in (0, 180)) or
    "orthographic" (height: the view's height in world units).  near < far: the clipping depths.
    """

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
    """One ``[[lights]]`` entry; position and direction in world space (direction = the way the light travels).

    type: "directional" (needs direction), "point" (needs position), "spot" (position, direction,
    spot_cutoff: the cone's half-angle in degrees, (0, 180]; spot_exponent >= 0 its falloff).
    ambient, diffuse, specular: L_a, L_d, L_s as linear RGB (defaults 0, 1, 1).
    attenuation: [a, b, c], factor 1 / (a + b d + c d^2); directional lights ignore it.
    """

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
    """An ``[objects.material]`` table: the Phong material.

    ambient, diffuse, specular, emission: k_a, k_d, k_s and the emitted colour, linear RGB in [0, 1].
    shininess: the exponent alpha (>= 0).  diffuse_map: an image multiplying k_a and k_d per texel;
    normal_map: a tangent-space normal map (shading "phong" only).  Texture paths are absolute or
    relative to the current folder.
    """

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
    """One ``[[objects]]`` entry: a mesh (path, Mesh or trimesh.Trimesh) or a built-in primitive, and
    its model transform.

    primitive: "sphere" | "cube" | "plane" | "torus", with size parameters as
        ``params={"radius": 0.8, "rings": 16}`` (the file's ``radius = 0.8`` keys).
    The model matrix (world_from_object) is ``matrix`` (4 rows of 4, acting on column vectors) when
    given, else T * Rz * Ry * Rx * S with translate, rotate (degrees about X, then Y, then Z), scale.
    weld: generated normals are shared by all vertices at equal positions.
    crease_angle: degrees in [0, 180]; below 180, generated normals only average faces whose normals
        are within this angle of each other (sharp edges stay sharp).  A file's own normals are kept.
    material: a Material, replacing the mesh's own (MTL/glTF) materials; None: the mesh's own, else
        the default Material().
    """

    mesh: Any = None
    primitive: str | None = None
    params: tuple[tuple[str, float], ...] = ()
    translate: Vec3 = (0.0, 0.0, 0.0)
    rotate: Vec3 = (0.0, 0.0, 0.0)
    scale: Vec3 = (1.0, 1.0, 1.0)
    matrix: tuple[tuple[float, ...], ...] | None = None
    weld: bool = False
    crease_angle: float = 180.0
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
        _setv(self, "crease_angle", _num(self.crease_angle, "objects.crease_angle"))
        if not 0.0 <= self.crease_angle <= 180.0:
            raise ShadelabError(f"must be in [0, 180] degrees, got {self.crease_angle}", field="objects.crease_angle")
        if self.material is not None and not isinstance(self.material, Material):
            raise ShadelabError(f"expected a Material (material=Material(diffuse=...)) or None, got "
                                f"{type(self.material).__name__}", field="objects.material")
        _setv(self, "params", tuple(sorted((str(k), _num(v, f"objects.{k}")) for k, v in dict(self.params).items())))

    def __hash__(self) -> int:  # meshes given as objects hash by identity
        mesh_key = self.mesh if isinstance(self.mesh, (str, type(None))) else id(self.mesh)
        return hash((mesh_key, self.primitive, self.params, self.translate, self.rotate, self.scale,
                     self.matrix, self.weld, self.crease_angle, self.material))


@dataclass(frozen=True)
class Scene:
    """A whole scene: objects, lights, camera, image and render settings (the file's tables).

    ``base_dir`` resolves relative mesh paths (the scene file's folder); ``source`` names the file in
    errors.  ``framed``: the camera is computed, not given (a mesh file alone, or a scene file with no
    ``[camera]`` table): it looks at the objects' bounding box and fits it to the image's aspect ratio
    (framing.py), and is computed again whenever the scene is rebuilt (``dataclasses.replace``, a new
    size), so ``camera`` is ignored then; set framed=False to give a camera.
    """

    objects: tuple[Object, ...] = ()
    lights: tuple[Light, ...] = ()
    camera: Camera = Camera()
    image: ImageSettings = ImageSettings()
    render: RenderSettings = RenderSettings()
    source: str | None = field(default=None, compare=False)
    base_dir: str = field(default=".", compare=False)
    framed: bool = False

    def __post_init__(self) -> None:
        for name, cls in (("camera", Camera), ("image", ImageSettings), ("render", RenderSettings)):
            v = getattr(self, name)
            if not isinstance(v, cls):
                raise ShadelabError(f"expected a {cls.__name__}, got {type(v).__name__}; write "
                                    f"{name}={cls.__name__}(...)" + (f", e.g. {name}={cls.__name__}(**{_short(v)})"
                                                                     if isinstance(v, dict) else ""), field=name)
        for name, cls in (("objects", Object), ("lights", Light)):
            v = getattr(self, name)
            if isinstance(v, (str, bytes, dict, cls)) or not hasattr(v, "__iter__"):
                raise ShadelabError(f"expected a sequence of {cls.__name__}, got {type(v).__name__}; write "
                                    f"{name}=({cls.__name__}(...), ...)", field=name)
            v = tuple(v)
            for i, item in enumerate(v):
                if not isinstance(item, cls):
                    raise ShadelabError(f"expected a {cls.__name__}, got {type(item).__name__}; write "
                                        f"{cls.__name__}(...)", field=f"{name}[{i}]")
            _setv(self, name, v)
        if not isinstance(self.framed, bool):
            raise ShadelabError(f"expected True or False, got {self.framed!r}", field="framed")
        if self.framed:
            from .framing import frame_objects
            try:
                camera = frame_objects(self.objects, self.base_dir, self.image.width / self.image.height)
            except ShadelabError as e:
                raise ShadelabError(e.reason, file=e.file or self.source, field=e.field) from None
            _setv(self, "camera", camera)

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
        """A copy with [render]/[image] fields replaced (what the command-line options do).

        overrides: any field of RenderSettings (shading, lighting, viewer, space, flat_normal,
        global_ambient, attenuate_ambient, blinn_exponent, two_sided, cull, mistakes) or of
        ImageSettings (width, height, background, samples, transfer), or size=(width, height).
        None leaves a field as it is.  Any other field: ``shadelab.overrides.apply(scene, path, value)``.
        """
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
                try:
                    i["width"], i["height"] = v
                except (TypeError, ValueError):
                    raise ShadelabError(f"expected (width, height), got {_short(v)}", field="size") from None
            else:
                import difflib
                known = sorted(render_fields | image_fields | {"size"})
                near = difflib.get_close_matches(k, known, n=1)
                hint = f"did you mean {near[0]!r}?" if near else f"known: {', '.join(known)}"
                raise ShadelabError(f"unknown override {k!r}; {hint} (other fields: shadelab.overrides.apply)",
                                    field=k)
        return dataclasses.replace(self, render=dataclasses.replace(self.render, **r),
                                   image=dataclasses.replace(self.image, **i))


#: the size parameters of the built-in primitives (Object.params keys; the file's object keys)
PRIMITIVE_PARAMS = ("radius", "size", "major_radius", "minor_radius", "segments", "rings")


def _where(cls: type) -> dict[str, str]:
    return {"ImageSettings": "image", "RenderSettings": "render", "Camera": "camera", "Light": "lights",
            "Material": "material", "Object": "objects", "Scene": "scene"}


def _friendly_init(cls: type) -> None:
    """Wrap a dataclass's __init__ so that an unknown or misplaced keyword gives one ShadelabError naming the
    field, where it belongs and the right form (not a TypeError)."""
    original = cls.__init__
    names = [f.name for f in dataclasses.fields(cls) if f.init]

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        if len(args) > len(names) or any(k not in names for k in kwargs) or \
                any(k in names[:len(args)] for k in kwargs):
            _explain_call(cls, names, args, kwargs)
        original(self, *args, **kwargs)

    __init__.__doc__ = original.__doc__
    __init__.__wrapped__ = original          # type: ignore[attr-defined]
    cls.__init__ = __init__                  # type: ignore[misc]


def _explain_call(cls: type, names: list[str], args: tuple, kwargs: dict) -> None:
    import difflib
    label = _where(cls)[cls.__name__]
    if len(args) > len(names):
        raise ShadelabError(f"{cls.__name__} takes at most {len(names)} positional values ({', '.join(names)}), "
                            f"got {len(args)}", field=label)
    for k in kwargs:
        if k in names[:len(args)]:
            raise ShadelabError(f"{cls.__name__} got {k!r} twice (by position and by name)", field=f"{label}.{k}")
        if k in names:
            continue
        if cls is Object and k in PRIMITIVE_PARAMS:
            raise ShadelabError(f"not a field of Object; a primitive's size parameters go in params, e.g. "
                                f"Object(primitive=\"sphere\", params={{{k!r}: {_short(kwargs[k])}}})",
                                field=f"{label}.{k}")
        homes = [other.__name__ for other in (Scene, Object, Material, Light, Camera, ImageSettings, RenderSettings)
                 if other is not cls and k in {f.name for f in dataclasses.fields(other)}]
        if cls is Scene and homes:
            home = homes[-1]
            table = _where(Scene)[home]
            raise ShadelabError(f"not a field of Scene; it belongs to {home}: Scene({table}={home}({k}=...))"
                                if table not in ("objects", "lights", "material") else
                                f"not a field of Scene; it belongs to {home}", field=k)
        near = difflib.get_close_matches(k, names, n=1)
        hint = f"did you mean {near[0]!r}?" if near else f"fields: {', '.join(names)}"
        if homes and not near:
            hint = f"it is a field of {' and '.join(homes)}"
        raise ShadelabError(f"not a field of {cls.__name__}; {hint}", field=f"{label}.{k}")


for _cls in (ImageSettings, RenderSettings, Camera, Light, Material, Object, Scene):
    _friendly_init(_cls)
