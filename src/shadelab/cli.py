"""The command line: ``shadelab render``, ``shadelab demo``.  main(argv) returns the exit status.

A user's mistake prints one line ``shadelab: error: FILE: FIELD: what is wrong`` and returns 2.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings

from .errors import ShadelabError



def _size(text: str) -> tuple[int, int]:
    try:
        w, h = text.lower().split("x")
        w, h = int(w), int(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 640x480, got {text!r}") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"width and height must be >= 1, got {text!r}")
    return w, h


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def _gib(text: str) -> int:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of GiB, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return int(v * 1024 ** 3)


def add_render_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", nargs="+", help="a .toml/.json scene or a mesh file (.obj .ply .stl .off .glb .gltf); "
                   "several, or a quoted glob, are rendered in one process, each to its own PNG")
    p.add_argument("-o", "--output", help="output PNG (default: SCENE's base name with .png, here); with "
                   "several scenes, a folder for them")
    p.add_argument("--shading", choices=("flat", "gouraud", "phong"))
    p.add_argument("--lighting", choices=("phong", "blinn-phong"))
    p.add_argument("--viewer", choices=("local", "infinite"))
    p.add_argument("--space", choices=("object", "world", "eye", "tangent"))
    p.add_argument("--flat-normal", dest="flat_normal", choices=("face", "provoking"))
    p.add_argument("--size", type=_size, metavar="WxH")
    p.add_argument("--samples", type=_positive_int, metavar="N")
    p.add_argument("--backend", choices=("cpu", "gl"), default="cpu")
    p.add_argument("--max-memory", dest="max_memory", type=_gib, metavar="GIB",
                   help="refuse frames needing more memory than this (default 8)")


def scene_paths(patterns: list[str]) -> list[str]:
    """The scene arguments with quoted globs expanded (a path that exists is taken as it is; a glob
    that matches nothing is kept, so that its error names it)."""
    import glob
    paths = []
    for pattern in patterns:
        matches = sorted(glob.glob(pattern)) if not os.path.exists(pattern) and glob.has_magic(pattern) else []
        paths.extend(matches or [pattern])
    return paths


def run_render(a: argparse.Namespace) -> int:
    """Render each scene to its PNG, in this one process (the kernels load once).  A scene that fails
    prints its one-line error and the others still render; the status is then 2."""
    paths = scene_paths(a.scene)
    many = len(paths) > 1
    if many and a.output and not os.path.isdir(a.output):
        raise ShadelabError("with several scenes, -o names a folder for their PNGs; it is not one", file=a.output)
    status = 0
    for path in paths:
        base = os.path.splitext(os.path.basename(path))[0] + ".png"
        out = os.path.join(a.output, base) if many and a.output else (a.output or base)
        try:
            render_one(path, out, a)
        except ShadelabError as e:
            if not many:
                raise
            print(f"shadelab: error: {one_line(str(e))}", file=sys.stderr)
            status = 2
    return status


def render_one(path: str, out: str, a: argparse.Namespace) -> None:
    """One scene (or mesh) file to the PNG `out`, with the command line's overrides."""
    from .conventions import output_transfer, to_png_bytes
    from .io.images import write_png
    from .pipeline import render
    from .scene import Scene
    scene = Scene.load(path)
    scene = scene.with_overrides(shading=a.shading, lighting=a.lighting, viewer=a.viewer, space=a.space,
                                 flat_normal=a.flat_normal, size=a.size, samples=a.samples)
    image = render(scene, backend=a.backend, max_memory=a.max_memory)
    try:
        write_png(out, to_png_bytes(image, output_transfer(scene)), fast=True)
    except (OSError, ValueError) as e:      # ValueError: a path with a NUL byte
        raise ShadelabError(f"cannot write image: {getattr(e, 'strerror', None) or e}", file=out) from None


def run_demo(a: argparse.Namespace) -> int:
    from .demo import write_demo
    write_demo(a.output, backend=a.backend)
    print(f"wrote {a.output}")
    return 0


def run_compile(a: argparse.Namespace) -> int:
    import time
    from .compile import cache_location, compile_all
    start = time.perf_counter()
    done = compile_all(a.jobs)
    print(f"compiled {len(done)} kernels in {time.perf_counter() - start:.1f} s; cache: {cache_location()}")
    return 0


class _VersionAction(argparse.Action):
    """argparse's "version" action, with the version looked up only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None):
        super().__init__(option_strings, dest=dest, default=default, nargs=0,
                         help=help or "show program's version number and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from . import __version__
        parser._print_message(f"shadelab {__version__}\n", sys.stdout)
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="shadelab", description="Render triangle meshes with the classic local "
                                "illumination models (flat, Gouraud, Phong; Phong and Blinn-Phong lighting).")
    p.add_argument("--version", action=_VersionAction)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene or a mesh file to PNG")
    add_render_args(r)
    r.set_defaults(run=run_render)
    d = sub.add_parser("demo", help="render a built-in scene: flat, Gouraud and Phong side by side")
    d.add_argument("-o", "--output", default="demo.png")
    d.add_argument("--backend", choices=("cpu", "gl"), default="cpu")
    d.set_defaults(run=run_demo)
    c = sub.add_parser("compile", help="build the CPU kernels into Numba's cache ahead of the first render "
                       "(for containers and cluster workers), on every core")
    c.add_argument("-j", "--jobs", type=_positive_int, metavar="N", help="processes (default: one per core)")
    c.set_defaults(run=run_compile)
    from .view import add_parser as add_view_parser; add_view_parser(sub)  # noqa: E702 - shadelab view
    return p




def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        a = parser.parse_args(argv)
    except SystemExit as e:      # argparse printed its one-line usage error (2) or help (0)
        return int(e.code or 0)
    try:
        with warnings.catch_warnings():
            # numpy's overflow notes, Pillow's and trimesh's warnings: the user gets one line or none
            warnings.simplefilter("ignore")
            return a.run(a)
    except ShadelabError as e:
        print(f"shadelab: error: {one_line(str(e))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("shadelab: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        print("shadelab: error: out of memory (try a smaller --size or --samples)", file=sys.stderr)
        return 2
    except RecursionError:
        print("shadelab: error: input nested too deeply", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 - a bug, not the user's mistake: one line, status 1
        if os.environ.get("SHADELAB_DEBUG"):
            raise
        print(f"shadelab: internal error: {one_line(f'{type(e).__name__}: {e}')} (please report it; "
              "SHADELAB_DEBUG=1 shows the traceback)", file=sys.stderr)
        return 1


def one_line(text: str) -> str:
    """A message as one printable line: line breaks and control characters (from a user's keys or
    paths) are shown escaped, so the error stays one line."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def entry() -> None:
    """The ``shadelab`` console script: main(), then a fast exit.

    Everything the command writes is complete (the PNG is renamed into place) before
    main returns; skipping the interpreter's teardown (Numba's and trimesh's atexit
    work, about 0.3-0.4 s here) only makes the process end sooner.
    """
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
