"""Names of the per-term images (AOVs) of ../shared/spec/teaching.md, checked in one place.

render(scene, aovs=[...]) returns {name: float32 (height, width, C)}; colour terms have C = 3
(linear, never clamped), geometry terms the C of GEOMETRY_TERMS.
"""
from __future__ import annotations

import re

from .errors import ShadelabError

#: colour terms other than light<i>, in the contract's order
COLOR_TERMS = ("emission", "global_ambient", "ambient", "diffuse", "specular", "color")
#: geometry terms and their channel counts
GEOMETRY_TERMS = {"normal": 3, "position": 3, "depth": 1, "uv": 2, "face": 1, "object": 1, "coverage": 1}
_LIGHT = re.compile(r"light(0|[1-9][0-9]*)\Z")


def channels(name: str) -> int:
    """C of the AOV `name` (a checked name)."""
    return GEOMETRY_TERMS.get(name, 3)


def is_color_term(name: str) -> bool:
    return name in COLOR_TERMS or _LIGHT.match(name) is not None


def light_index(name: str) -> int | None:
    """i of "light<i>", else None."""
    m = _LIGHT.match(name)
    return int(m.group(1)) if m else None


def check_aovs(names, n_lights: int, field: str = "aovs", file: str | None = None) -> tuple[str, ...]:
    """The AOV names asked for (a list, or one comma-separated string), checked: each a colour term,
    light<i> with i < n_lights, or a geometry term; repeats dropped, order kept."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    try:
        names = list(names)
    except TypeError:
        raise ShadelabError(f"expected a list of AOV names, got {names!r}", file=file, field=field) from None
    out: list[str] = []
    known = COLOR_TERMS + tuple(GEOMETRY_TERMS) + ("light<i>",)
    for name in names:
        if not isinstance(name, str):
            raise ShadelabError(f"expected an AOV name, got {name!r}", file=file, field=field)
        i = light_index(name)
        if i is not None:
            if i >= n_lights:
                raise ShadelabError(f"{name}: the scene has {n_lights} light(s) (light0 .. light{n_lights - 1})"
                                    if n_lights else f"{name}: the scene has no lights", file=file, field=field)
        elif name not in COLOR_TERMS and name not in GEOMETRY_TERMS:
            import difflib
            near = difflib.get_close_matches(name, known, n=1)
            hint = f"did you mean {near[0]!r}?" if near else f"known: {', '.join(known)}"
            raise ShadelabError(f"unknown AOV {name!r}; {hint}", file=file, field=field)
        if name not in out:
            out.append(name)
    if not out:
        raise ShadelabError("no AOV names given", file=file, field=field)
    return tuple(out)


def first_covered(values, covered, n: int):
    """(H n, W n) per-sample values and coverage -> (H, W, 1) float32: each pixel's first covered
    sample in row order, -1 where none is (how the face and object AOVs reduce samples)."""
    import numpy as np
    H, W = values.shape[0] // n, values.shape[1] // n
    v = values.reshape(H, n, W, n).transpose(0, 2, 1, 3).reshape(H, W, n * n)
    c = covered.reshape(H, n, W, n).transpose(0, 2, 1, 3).reshape(H, W, n * n)
    first = np.take_along_axis(v, c.argmax(axis=2)[..., None], axis=2)[..., 0]
    return np.where(c.any(axis=2), first, -1.0).astype(np.float32)[..., None]
