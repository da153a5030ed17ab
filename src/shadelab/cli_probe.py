"""`shadelab probe`: the command line of probe.py (which loads the kernels only when it runs)."""
from __future__ import annotations

from .errors import ShadelabError


def _pixel(text: str) -> tuple[int, int]:
    import argparse
    try:
        x, y = (int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected X,Y (whole numbers, row 0 at the top), got {text!r}") from None
    return x, y


def add_parser(sub) -> None:
    """`shadelab probe SCENE --pixel X,Y [--json] [--svg OUT.svg]`."""
    p = sub.add_parser("probe", help="every vector and term of the lighting at one pixel (teaching.md)",
                       description="Report the surface point seen through the centre of pixel (X, Y): its "
                       "object, triangle, barycentrics, p, n, v, and per light l, d, A, spot, r, h, n.l, r.v, "
                       "n.h, the angles and the three terms, as the renderer computed them.")
    p.add_argument("scene", help="a .toml/.json scene or a mesh file")
    p.add_argument("--pixel", type=_pixel, required=True, metavar="X,Y", help="the pixel (row 0 at the top)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--svg", metavar="OUT.svg", help="also draw the vectors in the plane of n and v")
    from .cli import add_scene_args
    add_scene_args(p)
    p.set_defaults(run=run)


def run(a) -> int:
    import json
    import sys
    from .cli import cli_scene
    from .probe import format_table, probe, write_svg
    scene = cli_scene(a.scene, a)
    result = probe(scene, *a.pixel)
    if a.svg:
        if not result["covered"]:
            raise ShadelabError("no surface at this pixel to draw", field="--svg")
        try:
            write_svg(result, a.svg)
        except OSError as e:
            raise ShadelabError(f"cannot write: {e.strerror or e}", file=a.svg) from None
    print(json.dumps(result) if a.json else format_table(result), file=sys.stdout)
    return 0
