"""GLSL programs assembled from the named chunks in ``chunks/*.glsl``.

Each chunk mirrors one Python function of lighting.py / shading.py (same name, same order of
operations) and pulls in what it needs with ``#include <name>``; every chunk is emitted once, the
first time it is included, so the result is one self-contained shader.  A program is specialised
by ``#define`` lines from a hashable :class:`ShadingKey` and compiled once per key per context
(:class:`ProgramCache`).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

CHUNK_DIR = Path(__file__).with_name("chunks")
GLSL_VERSION = "#version 330 core"
_INCLUDE = re.compile(r'^[ \t]*#[ \t]*include[ \t]*[<"]([A-Za-z0-9_]+)[>"][ \t]*$', re.M)

SHADING_FLAT, SHADING_GOURAUD, SHADING_PHONG = 0, 1, 2   # = prepare.FLAT, GOURAUD, PHONG


class ChunkError(LookupError):
    """An ``#include <name>`` that names no chunk (a bug in the shader sources, not a user's mistake)."""


@dataclass(frozen=True)
class ShadingKey:
    """Everything that changes the GLSL text.  Values that only change numbers are uniforms/textures
    (among them which mistakes are made, the term weights and the one light of a light<i> image, and
    the output clamp: u_mistakes, u_terms and u_only_light (where `weighted`), u_clamp_output)."""

    shading: int                 # SHADING_FLAT / SHADING_GOURAUD / SHADING_PHONG
    blinn: bool = True           # lighting = "blinn-phong"
    local_viewer: bool = True    # viewer = "local"
    att_ambient: bool = False    # attenuate_ambient
    two_sided: bool = False
    tangent_space: bool = False  # space = "tangent"
    normal_maps: bool = False    # some material has a normal map (phong only)
    diffuse_maps: bool = False   # some material has a diffuse map
    n_lights: int = 0
    # small tables as uniform arrays (sizes in vec4s, rounded up to powers of two); 0 = textures
    uniform_tables: bool = False
    light_rows: int = 0
    mat_rows: int = 0
    view_rows: int = 0
    one_object: bool = False     # one object: the light/view rows are at constant indices
    one_material: bool = False   # one material row: fetched at a constant index
    light_types: tuple = ()      # each light's type (lights.DIRECTIONAL/POINT/SPOT), compiled in
    int_shininess: bool = False  # every material's exponent is a whole number in [0, 4096]
    mistakes: bool = False       # some classic mistake of the kernels' mask is on (u_mistakes says which)
    geometry: bool = False       # the geometry AOVs' program (normal, position, depth, uv, face, object)
    terms: bool = False          # the per-term images' program: the five terms apart too (targets 1-5)
    weighted: bool = False       # term weights and one light as uniforms (u_terms, u_only_light): light<i>
    # the per-term images' slots variant (flat, Phong; term_slots.glsl): slots slot_first ..
    # slot_first + slot_count - 1 (0 color, 1-5 the terms, 6 + i light i) packed into RGBA32F targets
    slot_first: int = 0
    slot_count: int = 0

    def _padded_types(self) -> tuple:
        types = tuple(self.light_types)[:max(1, self.n_lights)]
        return types + (0,) * (max(1, self.n_lights) - len(types))

    def defines(self) -> dict[str, int | str]:
        return {
            "SHADING_FLAT": SHADING_FLAT, "SHADING_GOURAUD": SHADING_GOURAUD, "SHADING_PHONG": SHADING_PHONG,
            "SHADING": self.shading, "BLINN": int(self.blinn), "LOCAL_VIEWER": int(self.local_viewer),
            "ATT_AMBIENT": int(self.att_ambient), "TWO_SIDED": int(self.two_sided),
            "TANGENT_SPACE": int(self.tangent_space), "NORMAL_MAPS": int(self.normal_maps),
            "DIFFUSE_MAPS": int(self.diffuse_maps), "N_LIGHTS": int(self.n_lights),
            "LIGHT_ARRAY": max(1, int(self.n_lights)),   # GLSL has no zero-length arrays
            "UNIFORM_TABLES": int(self.uniform_tables), "LIGHT_ROWS": max(1, self.light_rows),
            "MAT_ROWS": max(1, self.mat_rows), "VIEW_ROWS": max(1, self.view_rows),
            "ONE_OBJECT": int(self.one_object), "ONE_MATERIAL": int(self.one_material),
            "LIGHT_TYPES": "int[](" + ", ".join(str(int(t)) for t in self._padded_types()) + ")",
            "INT_SHININESS": int(self.int_shininess), "MISTAKES": int(self.mistakes), "TERMS_OUT": int(self.terms), "WEIGHTED": int(self.weighted),
            "SLOT_FIRST": int(self.slot_first), "SLOT_COUNT": int(self.slot_count),
            "SLOT_TARGETS": slot_targets(self.slot_count),
            **mistake_bits(),
        }


def slot_targets(count: int) -> int:
    """RGBA targets that hold `count` vec3 slots packed 4 floats to a target (term_slots.glsl)."""
    return -(-3 * int(count) // 4)


@lru_cache(maxsize=1)
def mistake_bits() -> dict[str, int]:
    """The kernels' bits of the classic mistakes (kernels.py, params[MISTAKES]) as the GLSL names
    mistakes.glsl tests (gl-vertex-clamp is VERTEX_CLAMP: GLSL reserves names starting GL_)."""
    from .. import kernels as K
    names = ("NO_RENORMALIZE", "NO_SPECULAR_GUARD", "UNCLAMPED_DIFFUSE", "REFLECT_SIGN", "UNNORMALIZED_HALF",
             "CLAMP_AFTER_POW", "NO_ATTENUATION", "VIEWER_AT_ORIGIN")
    return {**{n: int(getattr(K, n)) for n in names}, "VERTEX_CLAMP": int(K.GL_VERTEX_CLAMP)}


def chunk_names() -> list[str]:
    return sorted(p.stem for p in CHUNK_DIR.glob("*.glsl"))


@lru_cache(maxsize=None)
def load_chunk(name: str) -> str:
    path = CHUNK_DIR / f"{name}.glsl"
    if not path.is_file():
        raise ChunkError(f"#include <{name}>: no chunk {name}.glsl in {CHUNK_DIR} "
                         f"(known: {', '.join(chunk_names())})")
    return path.read_text()


def resolve_includes(name: str, seen: set[str] | None = None, stack: tuple[str, ...] = ()) -> str:
    """The chunk's text with its includes expanded depth first, each chunk at most once."""
    seen = set() if seen is None else seen
    if name in stack:
        raise ChunkError(f"#include cycle: {' -> '.join(stack + (name,))}")
    if name in seen:
        return ""
    seen.add(name)
    text = load_chunk(name)

    def expand(m: re.Match) -> str:
        return resolve_includes(m.group(1), seen, stack + (name,))

    return _INCLUDE.sub(expand, text)


def assemble(main_chunk: str, defines: dict[str, int | str] | None = None) -> str:
    """A complete shader: version line, #defines, then ``main_chunk`` with all includes resolved."""
    head = [GLSL_VERSION]
    head += [f"#define {k} {v}" for k, v in (defines or {}).items()]
    return "\n".join(head) + "\n" + resolve_includes(main_chunk)


def geometry_source(key: ShadingKey) -> str | None:
    """The geometry shader's text, or None: Gouraud's image program has one (gouraud_geometry.glsl)."""
    if key.shading == SHADING_GOURAUD and not key.geometry:
        return assemble("gouraud_geometry", key.defines())
    return None


def sources(key: ShadingKey) -> tuple[str, str]:
    """(vertex, fragment) shader text: the image's program, or with key.geometry the geometry AOVs'."""
    d = key.defines()
    if key.geometry:
        return assemble("vertex_geometry", d), assemble("fragment_geometry", d)
    return assemble("vertex_main", d), assemble("fragment_main", d)


class ProgramCache:
    """Programs of one context, compiled on first use of each ShadingKey."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.programs: dict[ShadingKey, object] = {}

    def get(self, key: ShadingKey):
        prog = self.programs.get(key)
        if prog is None:
            vs, fs = sources(key)
            prog = self.ctx.program(vertex_shader=vs, fragment_shader=fs, geometry_shader=geometry_source(key))
            self.programs[key] = prog
        return prog
