"""Comparison grids: one scene rendered over a table of settings, with labelled rows and columns.

    shadelab grid teapot.obj --rows shading=flat,gouraud,phong --cols lighting=phong,blinn-phong
    img = shadelab.grid.grid(scene, rows="shading=flat,gouraud,phong", cols="lighting=phong,blinn-phong")

An axis is ``FIELD=V1,V2,...``:

- FIELD is any dotted path that ``shadelab.overrides.apply`` accepts (``render.shading``,
  ``render.mistakes``, ``objects.*.material.shininess``, ``lights.0.position``, ...), or the
  short form of a [render] or [image] field (``shading`` = ``render.shading``, ``samples`` =
  ``image.samples``), or ``size`` (``size=128x128,256x256``: the cell's width and height).
- Each value is in TOML syntax (``8``, ``[2, 3, 1]``, ``"phong"``, ``true``) or a bare word
  (``phong``, ``blinn-phong``).
- Values are separated by ``,``; a comma inside brackets ``[...]``, braces ``{...}`` or quotes
  does not separate.  When the text holds a ``;``, values are separated by ``;`` and by nothing
  else (``lights.0.position=[2,3,1];[0,3,0]``): use it whenever a value itself holds a comma.

Each cell is the scene with the row's setting, then the column's, applied; its pixels are exactly
``to_png_bytes(render(cell_scene), output_transfer(cell_scene))`` (the PNG bytes of ``shadelab render`` for that
setting).  Labels name the setting as it was written (``shading=phong``).  The result is one
uint8 (H, W, 3) image: column headers on top, row headers on the left, cells in row-major order,
2 px apart; cells of different sizes (``size=`` axes), and cells under a column label wider
than they are, are centred in their slot.
"""
from __future__ import annotations

import dataclasses
import json
import os
import re
from typing import Any, NamedTuple, Sequence

import numpy as np

from .errors import ShadelabError
from .scene import ImageSettings, RenderSettings, Scene

#: colours of the frame around the cells and of the header text (sRGB bytes)
FRAME = (24, 24, 28)
TEXT = (235, 235, 235)
GAP = 2


class Axis(NamedTuple):
    """One axis of a grid: FIELD as written, its full dotted path, and (label text, value) pairs."""

    field: str
    path: str
    values: tuple[tuple[str, Any], ...]

    def labels(self) -> list[str]:
        return [f"{self.field}={text}" for text, _ in self.values]


# ------------------------------------------------------------------------------------------------
# Parsing FIELD=V1,V2,...
# ------------------------------------------------------------------------------------------------
def split_values(text: str) -> list[str]:
    """The values of an axis: split on ``;`` when the text has one, else on the commas outside
    brackets, braces and quotes.  Each value is stripped; empty values are kept (and refused later)."""
    if ";" in text:
        return [v.strip() for v in text.split(";")]
    out, depth, quote, start = [], 0, None, 0
    for i, c in enumerate(text):
        if quote:
            if c == quote:
                quote = None
        elif c in "\"'":
            quote = c
        elif c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        elif c == "," and depth == 0:
            out.append(text[start:i].strip())
            start = i + 1
    out.append(text[start:].strip())
    return out


def parse_value(text: str, field: str | None = None) -> Any:
    """A value in TOML syntax, or a bare word as a string (overrides.parse_value), errors naming field."""
    from .overrides import parse_value as parse
    try:
        return parse(text)
    except ShadelabError as e:
        raise ShadelabError(e.reason, field=field) from None


_RENDER_FIELDS = tuple(f.name for f in dataclasses.fields(RenderSettings))
_IMAGE_FIELDS = tuple(f.name for f in dataclasses.fields(ImageSettings))


def full_path(field: str, where: str | None = None) -> str:
    """FIELD's dotted path: short forms of [render]/[image] fields get their table's name."""
    if not field:
        raise ShadelabError("expected FIELD=V1,V2,... (FIELD is empty)", field=where)
    if "." in field or field.endswith("+") or field == "size":
        return field
    if field in _RENDER_FIELDS:
        return f"render.{field}"
    if field in _IMAGE_FIELDS:
        return f"image.{field}"
    import difflib
    near = difflib.get_close_matches(field, _RENDER_FIELDS + _IMAGE_FIELDS + ("size",), n=1)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    raise ShadelabError(f"unknown field {field!r}: expected a dotted path (render.shading, "
                        f"objects.0.material.shininess, lights.0.position) or a [render]/[image] field{hint}",
                        field=where)


def _label(value: Any) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, bool):
        return "true" if value else "false"
    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return str(value)


def parse_axis(spec: Any, where: str = "--cols") -> Axis:
    """An axis from ``"FIELD=V1,V2,..."``, or from a ``(field, values)`` pair (values: Python values;
    strings among them are parsed like the command line's)."""
    if isinstance(spec, Axis):
        return spec
    if isinstance(spec, str):
        field, eq, rest = spec.partition("=")
        field = field.strip()
        if not eq:
            raise ShadelabError(f"expected FIELD=V1,V2,..., got {spec!r}", field=where)
        texts = split_values(rest)
        if any(t == "" for t in texts):
            raise ShadelabError(f"empty value in {rest!r}", field=f"{where} {field}")
        path = full_path(field, where)
        values = tuple((t, parse_value(t, field=f"{where} {field}")) for t in texts)
    else:
        try:
            field, vals = spec
        except (TypeError, ValueError):
            raise ShadelabError(f"expected 'FIELD=V1,V2' or (field, values), got {spec!r}", field=where) from None
        field = str(field)
        path = full_path(field, where)
        if isinstance(vals, (str, bytes)) or not hasattr(vals, "__iter__"):
            raise ShadelabError(f"expected a list of values, got {vals!r}", field=f"{where} {field}")
        values = tuple((v, parse_value(v, field=f"{where} {field}")) if isinstance(v, str) else (_label(v), v)
                       for v in vals)
    if not values:
        raise ShadelabError("no values", field=f"{where} {field}")
    return Axis(field, path, values)


# ------------------------------------------------------------------------------------------------
# Applying a setting
# ------------------------------------------------------------------------------------------------
def _size(value: Any, path: str) -> tuple[int, int]:
    if isinstance(value, str):
        m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", value)
        if m:
            return int(m.group(1)), int(m.group(2))
    elif isinstance(value, (list, tuple)) and len(value) == 2 and all(isinstance(x, int) and not isinstance(x, bool)
                                                                       for x in value):
        return int(value[0]), int(value[1])
    raise ShadelabError(f"expected WxH (e.g. 256x256) or [w, h], got {value!r}", field=path)


def apply_setting(scene: Scene, path: str, value: Any) -> Scene:
    """The scene with the dotted path set to value (overrides.apply; ``size`` sets width and height)."""
    if path in ("size", "image.size"):
        w, h = _size(value, path)
        return scene.with_overrides(size=(w, h))
    from .overrides import apply
    return apply(scene, path, value)


def apply_text(scene: Scene, text: str, where: str = "--set") -> Scene:
    """``PATH=VALUE`` applied (short forms as in an axis); one value, commas included."""
    field, eq, rest = text.partition("=")
    if not eq or not field.strip():
        raise ShadelabError(f"expected PATH=VALUE, got {text!r}", field=where)
    field = field.strip()
    path = full_path(field, where)
    try:
        return apply_setting(scene, path, parse_value(rest.strip(), field=f"{where} {field}"))
    except ShadelabError as e:
        inner = "" if e.field in (None, path, field, f"{where} {field}") else f" ({e.field})"
        raise ShadelabError(f"{e.reason}{inner}", file=e.file or scene.source, field=f"{where} {field}") from None


def cell_scenes(scene: Scene, rows: Axis | None, cols: Axis | None) -> list[list[Scene]]:
    """scenes[i][j]: the scene with row i's setting, then column j's, applied (all checked here,
    before anything renders)."""
    row_vals = rows.values if rows else ((None, None),)
    col_vals = cols.values if cols else ((None, None),)
    out = []
    for rtext, rval in row_vals:
        rs = scene if rows is None else _apply_checked(scene, rows, rtext, rval)
        out.append([rs if cols is None else _apply_checked(rs, cols, ctext, cval) for ctext, cval in col_vals])
    return out


def _apply_checked(scene: Scene, axis: Axis, text: str, value: Any) -> Scene:
    try:
        return apply_setting(scene, axis.path, value)
    except ShadelabError as e:
        inner = "" if e.field in (None, axis.path, axis.field) else f" ({e.field})"
        raise ShadelabError(f"{e.reason}{inner}", file=e.file or scene.source, field=f"{axis.field}={text}") from None


# ------------------------------------------------------------------------------------------------
# Layout
# ------------------------------------------------------------------------------------------------
def font(size: int):
    """A scalable font of `size` px: Pillow's own (Pillow >= 10.1), else matplotlib's DejaVu Sans,
    else Pillow's small bitmap font."""
    from PIL import ImageFont
    try:
        return ImageFont.load_default(size=size)
    except TypeError:   # Pillow < 10.1
        pass
    try:
        from matplotlib import font_manager
        return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)
    except Exception:  # noqa: BLE001 - no matplotlib, or no font file: the bitmap font
        return ImageFont.load_default()


class Layout(NamedTuple):
    """Where compose() puts things: the canvas size, each column's x and width, each row's y and
    height, the header font and its padding."""

    width: int
    height: int
    xs: list[int]
    col_w: list[int]
    ys: list[int]
    row_h: list[int]
    font: Any
    pad: int
    line: int


def layout(shapes: Sequence[Sequence[tuple[int, int]]], row_labels: Sequence[str] | None,
           col_labels: Sequence[str] | None, font_size: int | None = None) -> Layout:
    """The layout of a table of cells of the given (h, w) shapes with these headers."""
    from PIL import Image, ImageDraw
    n_rows, n_cols = len(shapes), len(shapes[0])
    col_w = [max(shapes[i][j][1] for i in range(n_rows)) for j in range(n_cols)]
    row_h = [max(shapes[i][j][0] for j in range(n_cols)) for i in range(n_rows)]
    if font_size is None:
        font_size = int(np.clip(round(min(min(col_w), min(row_h)) / 12), 12, 28))
    f = font(font_size)
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    ascent, descent = f.getmetrics() if hasattr(f, "getmetrics") else (font_size, 0)
    line = ascent + descent
    pad = max(4, font_size // 2)
    head_h = line + 2 * pad if col_labels else 0
    for j, text in enumerate(col_labels or ()):        # a long column label widens its column
        col_w[j] = max(col_w[j], int(np.ceil(probe.textlength(text, font=f))) + pad)
    head_w = (max(int(np.ceil(probe.textlength(t, font=f))) for t in row_labels) + 2 * pad) if row_labels else 0
    xs = [head_w + GAP + sum(col_w[:j]) + GAP * j for j in range(n_cols)]
    ys = [head_h + GAP + sum(row_h[:i]) + GAP * i for i in range(n_rows)]
    return Layout(head_w + sum(col_w) + GAP * (n_cols + 1), head_h + sum(row_h) + GAP * (n_rows + 1),
                  xs, col_w, ys, row_h, f, pad, line)


def cell_box(lay: Layout, i: int, j: int, shape: tuple[int, int]) -> tuple[int, int]:
    """(y0, x0) of cell (i, j) of shape (h, w): centred in its slot."""
    return lay.ys[i] + (lay.row_h[i] - shape[0]) // 2, lay.xs[j] + (lay.col_w[j] - shape[1]) // 2


def compose(cells: Sequence[Sequence[np.ndarray]], row_labels: Sequence[str] | None,
            col_labels: Sequence[str] | None, font_size: int | None = None) -> np.ndarray:
    """cells[i][j] (h, w, 3) uint8 laid out in a table with headers -> (H, W, 3) uint8."""
    from PIL import Image, ImageDraw
    lay = layout([[c.shape[:2] for c in row] for row in cells], row_labels, col_labels, font_size)
    canvas = Image.new("RGB", (lay.width, lay.height), FRAME)
    draw = ImageDraw.Draw(canvas)
    for i, row in enumerate(cells):
        for j, c in enumerate(row):
            y, x = cell_box(lay, i, j, c.shape[:2])
            canvas.paste(Image.fromarray(np.ascontiguousarray(c, dtype=np.uint8), "RGB"), (x, y))
    for j, text in enumerate(col_labels or ()):
        w = draw.textlength(text, font=lay.font)
        draw.text((lay.xs[j] + (lay.col_w[j] - w) / 2, lay.pad), text, fill=TEXT, font=lay.font)
    for i, text in enumerate(row_labels or ()):
        draw.text((lay.pad, lay.ys[i] + (lay.row_h[i] - lay.line) / 2), text, fill=TEXT, font=lay.font)
    return np.asarray(canvas)


# ------------------------------------------------------------------------------------------------
# The API
# ------------------------------------------------------------------------------------------------
def grid(scene: Scene | str | os.PathLike, rows: Any = None, cols: Any = None, backend: str = "cpu",
         font_size: int | None = None, **overrides: Any) -> np.ndarray:
    """The labelled grid of `scene` over rows x cols, as uint8 (H, W, 3) (sRGB bytes when the
    scene's transfer is srgb, as its PNG).

    rows, cols: ``"FIELD=V1,V2,..."``, a ``(field, values)`` pair, or None (one row / one column;
    at least one of them must be given).  overrides: [render]/[image] fields for every cell, as
    for render() (``size=(192, 192)``, ``samples=2``).
    """
    from .conventions import output_transfer, to_png_bytes
    from .pipeline import render
    if not isinstance(scene, Scene):
        scene = Scene.load(os.fspath(scene))
    if overrides:
        scene = scene.with_overrides(**overrides)
    r = parse_axis(rows, "--rows") if rows is not None else None
    c = parse_axis(cols, "--cols") if cols is not None else None
    if r is None and c is None:
        raise ShadelabError("give --rows, --cols or both", field="grid")
    scenes = cell_scenes(scene, r, c)
    cells = [[to_png_bytes(render(s, backend=backend), output_transfer(s)) for s in row] for row in scenes]
    return compose(cells, r.labels() if r else None, c.labels() if c else None, font_size)


# ------------------------------------------------------------------------------------------------
# The command line
# ------------------------------------------------------------------------------------------------
def add_parser(subparsers) -> None:
    from .cli import _positive_int, _size
    p = subparsers.add_parser(
        "grid", help="render a scene over a table of settings, as one labelled PNG",
        description="Render SCENE once per cell of --rows x --cols and write one PNG with row and column "
                    "headers.  FIELD=V1,V2,...: FIELD is a dotted path (render.shading, objects.*.material."
                    "shininess, lights.0.position) or a [render]/[image] field (shading, lighting, samples) or "
                    "size; values in TOML syntax or bare words, separated by ',' (commas inside [...] do not "
                    "separate); when a ';' is present, ';' alone separates: lights.0.position=[2,3,1];[0,3,0].")
    p.add_argument("scene", help="a .toml/.json scene or a mesh file")
    p.add_argument("--rows", metavar="FIELD=V1,V2,...", help="one row per value")
    p.add_argument("--cols", metavar="FIELD=V1,V2,...", help="one column per value")
    p.add_argument("-o", "--output", help="output image, its extension its format (.png, .jpg, .webp, .tif; "
                   "default: SCENE's base name with .grid.png, here)")
    p.add_argument("--set", action="append", default=[], metavar="PATH=VALUE",
                   help="a setting for every cell (repeatable), e.g. --set render.samples=2")
    p.add_argument("--size", type=_size, metavar="WxH", help="each cell's size")
    p.add_argument("--samples", type=_positive_int, metavar="N")
    p.add_argument("--font-size", dest="font_size", type=_positive_int, metavar="PX",
                   help="header text size (default: a twelfth of the cell, 12 to 28 px)")
    p.add_argument("--backend", choices=("cpu", "gl"), default="cpu")
    p.set_defaults(run=run)


def default_output(scene_path: str, suffix: str) -> str:
    """SCENE's base name with `suffix` (e.g. ".grid.png"), in the current folder."""
    return os.path.splitext(os.path.basename(scene_path))[0] + suffix


def run(a) -> int:
    from .io.images import image_format, write_image
    out = a.output or default_output(a.scene, ".grid.png")
    image_format(out)           # .png, .jpg, .webp, .tif as for render; else the one-line error
    if a.rows is None and a.cols is None:
        raise ShadelabError("give --rows FIELD=V1,V2,..., --cols FIELD=V1,..., or both", file=a.scene)
    scene = Scene.load(a.scene)
    for text in a.set:
        scene = apply_text(scene, text)
    image = grid(scene, rows=a.rows, cols=a.cols, backend=a.backend, font_size=a.font_size,
                 size=a.size, samples=a.samples)
    try:
        write_image(out, image)
    except (OSError, ValueError) as e:
        raise ShadelabError(f"cannot write image: {getattr(e, 'strerror', None) or e}", file=out) from None
    print(f"wrote {out} ({image.shape[1]}x{image.shape[0]})")
    return 0


__all__ = ["Axis", "grid", "parse_axis", "split_values", "parse_value", "full_path", "apply_setting",
           "apply_text", "cell_scenes", "layout", "cell_box", "compose", "font", "add_parser"]
