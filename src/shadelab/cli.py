"""The command line: ``shadelab render``, ``shadelab demo``.  main(argv) returns the exit status.

A user's mistake prints one line ``shadelab: error: FILE: FIELD: what is wrong`` and returns 2.
"""
from __future__ import annotations

import argparse
import os
import sys
import warnings

from . import check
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


def whole_number(low: int, high: int | None = None, what: str = "a whole number"):
    """An argparse type: a whole number in [low, high] (no upper bound without high), else one
    error line naming what was expected."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if v < low or (high is not None and v > high):
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {v}" if high is None
                                             else f"must be in [{low}, {high}], got {v}")
        return v
    return parse


_positive_int = whole_number(1)


def _gib(text: str) -> int:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of GiB, got {text!r}") from None
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return int(v * 1024 ** 3)


def _vec3(text: str) -> list[float]:
    """'0.5' -> [0.5, 0.5, 0.5]; '0.9,0.4,0.1', '0.9 0.4 0.1' or '[0.9, 0.4, 0.1]' -> the three numbers."""
    parts = [p for p in text.strip().strip("[]").replace(",", " ").split()]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) == 1:
        values *= 3
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"expected one number or three (R,G,B / X,Y,Z), e.g. 0.5 or 2,3,1; "
                                         f"got {text!r}")
    return values


def _point3(text: str) -> list[float]:
    values = _vec3(text)
    if len(text.replace(",", " ").strip("[] ").split()) != 3:
        raise argparse.ArgumentTypeError(f"expected three numbers X,Y,Z, e.g. 2,3,1; got {text!r}")
    return values


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def _light(text: str) -> dict:
    """--light: 'X,Y,Z' a point light there; 'dir:X,Y,Z' a directional light travelling that way; or a TOML
    table ('{type="spot", position=[0,3,0], direction=[0,-1,0], spot_cutoff=30}')."""
    t = text.strip()
    if t.startswith("{"):
        from .overrides import parse_value
        try:
            value = parse_value(t)
        except Exception as e:  # noqa: BLE001 - ShadelabError: its reason
            raise argparse.ArgumentTypeError(getattr(e, "reason", str(e))) from None
        return value
    kind, _, rest = t.rpartition(":")
    kind = kind.strip().lower()
    if kind in ("", "point", "pos", "position"):
        return {"type": "point", "position": _point3(rest)}
    if kind in ("dir", "directional", "direction"):
        return {"type": "directional", "direction": _point3(rest)}
    raise argparse.ArgumentTypeError(f"expected X,Y,Z (a point light), dir:X,Y,Z (a directional light) or a "
                                     f"TOML table {{type = ..., ...}}; got {text!r}")


def _crease(text: str) -> float:
    v = _number(text)
    if not 0 <= v <= 180:
        raise argparse.ArgumentTypeError(f"must be in [0, 180] degrees, got {text!r}")
    return v


def add_scene_args(p: argparse.ArgumentParser) -> None:
    """The options that change the scene (cli_scene applies them), shared by render, probe, check and
    turntable: the [render]/[image] settings, --mistake, the short forms and --set."""
    from .framing import VIEWS
    from .scene import MISTAKES
    g = p.add_argument_group("render and image settings (default: the scene's [render]/[image] values; for a "
                             "mesh alone, the contract's defaults)")
    g.add_argument("--shading", choices=("flat", "gouraud", "phong"), help="where the lighting is evaluated: per "
                   "face, per vertex, per pixel (default: the scene's; phong)")
    g.add_argument("--lighting", choices=("phong", "blinn-phong"), help="specular term: reflection vector or "
                   "half vector (default: the scene's; blinn-phong)")
    g.add_argument("--viewer", choices=("local", "infinite"), help="view vector: towards the eye per point, or "
                   "one for all (default: the scene's; local)")
    g.add_argument("--space", choices=("object", "world", "eye", "tangent"), help="the frame the lighting is "
                   "computed in; the image does not change (default: the scene's; eye)")
    g.add_argument("--flat-normal", dest="flat_normal", choices=("face", "provoking"), help="flat shading's "
                   "normal: the face's, or the last vertex's colour as GL_FLAT (default: the scene's; face)")
    g.add_argument("--size", type=_size, metavar="WxH", help="image size in pixels (default: the scene's; 512x512)")
    g.add_argument("--samples", type=_positive_int, metavar="N", help="N x N supersamples per pixel, 1..16 "
                   "(default: the scene's; 1)")
    g.add_argument("--mistake", action="append", choices=MISTAKES, metavar="NAME", help="make one of the classic "
                   "mistakes on purpose (repeatable; added to the scene's [render].mistakes; default: none): "
                   + ", ".join(MISTAKES))
    m = p.add_argument_group("scene fields (short forms of --set; they apply to every object, after --size)")
    m.add_argument("--diffuse", type=_vec3, metavar="RGB", help="k_d of every object, one number (grey) or "
                   "R,G,B (default: the scene's or mesh's material)")
    m.add_argument("--specular", type=_vec3, metavar="RGB", help="k_s of every object, e.g. 0.5 (default: the "
                   "scene's or mesh's material; a mesh alone without one: 0.5)")
    m.add_argument("--shininess", type=_number, metavar="N", help="the specular exponent of every object "
                   "(default: the scene's or mesh's material; a mesh alone without one: 32)")
    m.add_argument("--light", action="append", type=_light, metavar="SPEC", help="replace the scene's lights: "
                   "X,Y,Z a point light there, dir:X,Y,Z a directional light travelling that way, or a TOML table "
                   "'{type=\"spot\", ...}' (repeatable; default: the scene's lights)")
    m.add_argument("--eye", type=_point3, metavar="X,Y,Z", help="camera position, world space (default: the "
                   "scene's camera, else framed)")
    m.add_argument("--target", type=_point3, metavar="X,Y,Z", help="the point the camera looks at (default: the "
                   "scene's camera, else the objects' box centre)")
    m.add_argument("--view", choices=[v for v in VIEWS if v != "default"], help="frame the objects from the "
                   "front (+Z), back, left (-X), right, top (+Y) or iso (+X+Y+Z) (default: the scene's camera; "
                   "without one, from the front, a little right and above)")
    m.add_argument("--weld", action="store_true", default=None, help="weld = true on every object: vertices at "
                   "equal positions share generated normals (no creases at patch seams; default: the scene's)")
    m.add_argument("--crease-angle", dest="crease_angle", type=_crease, metavar="DEG", help="generated normals "
                   "keep edges sharper than DEG degrees apart (default: the scene's; 180 = smooth everywhere)")
    m.add_argument("--set", dest="sets", action="append", metavar="PATH=VALUE", default=[], help="set any field "
                   "by its dotted path, with a TOML value (repeatable, applied last, in order): "
                   "objects.0.material.shininess=64, 'lights.0.position=[2, 3, 1]', camera.fov_y=30, "
                   "'lights+={type=\"point\", position=[0, 3, 0]}', objects.*.weld=true, render.shading=flat (default: none)")


def add_render_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", nargs="+", help="a .toml/.json scene or a mesh file (.obj .ply .stl .off .glb .gltf); "
                   "several, or a quoted glob, are rendered in one process, each to its own image")
    p.add_argument("-o", "--output", help="output image; its extension picks the format (.png, .jpg/.jpeg, .webp, "
                   ".tif/.tiff), or a folder for SCENE's base name with .png (default: SCENE's base name with "
                   ".png, in the current folder; with several scenes, a folder for them)")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors: no warnings, no "
                   "'wrote ...' line (default: both)")
    add_scene_args(p)
    p.add_argument("--backend", choices=("cpu", "gl"), default="cpu", help="cpu (NumPy + Numba) or gl "
                   "(OpenGL via moderngl) (default: cpu)")
    p.add_argument("--max-memory", dest="max_memory", type=_gib, metavar="GIB",
                   help="refuse frames needing more memory than this (default: 8)")
    p.add_argument("--aov", action="append", metavar="NAME[,NAME...]",
                   help="also write per-term images beside the PNG as BASE.NAME.exr (and a PNG preview of "
                   "colour terms): emission, global_ambient, ambient, diffuse, specular, light<i>, color, "
                   "normal, position, depth, uv, face, object, coverage (repeatable; default: none)")
    p.add_argument("--aov-format", dest="aov_format", choices=("exr", "npy"), default="exr",
                   help="file format of the per-term images (default: exr)")


def scene_paths(patterns: list[str]) -> list[str]:
    """The scene arguments with quoted globs expanded (a path that exists is taken as it is; a glob
    that matches nothing is kept, so that its error names it)."""
    import glob
    paths = []
    for pattern in patterns:
        matches = sorted(glob.glob(pattern)) if not os.path.exists(pattern) and glob.has_magic(pattern) else []
        paths.extend(matches or [pattern])
    return paths


def output_path(scene_path: str, output: str | None, many: bool) -> str:
    """Where a scene's image goes: -o as a file, -o as a folder (existing, or ending in a slash) for SCENE's
    base name with .png, or that name in the current folder."""
    base = os.path.splitext(os.path.basename(scene_path))[0] + ".png"
    if not output:
        return base
    if os.path.isdir(output) or many or output.endswith(("/", os.sep)):
        if not os.path.isdir(output):
            raise ShadelabError("no such folder" if not os.path.exists(output) else "not a folder", file=output)
        return os.path.join(output, base)
    return output


def run_render(a: argparse.Namespace) -> int:
    """Render each scene to its image, in this one process (the kernels load once).  A scene that fails
    prints its one-line error and the others still render; the status is then 2."""
    paths = scene_paths(a.scene)
    many = len(paths) > 1
    if many and a.output and not os.path.isdir(a.output):
        raise ShadelabError("with several scenes, -o names a folder for their images; it is not one", file=a.output)
    status = 0
    for path in paths:
        try:
            render_one(path, output_path(path, a.output, many), a)
        except ShadelabError as e:
            if not many:
                raise
            print(f"shadelab: error: {one_line(str(e))}", file=sys.stderr)
            status = 2
    return status


def cli_scene(path: str, a: argparse.Namespace):
    """Scene.load(path) with the command line's options applied: --size and the [render]/[image] options,
    then --mistake, the short forms (--view, --eye, --target; for a mesh alone its default light then
    follows the camera; --light, --diffuse, --specular, --shininess, --weld, --crease-angle), then each
    --set in order.  Errors name the file and the option."""
    from .overrides import apply, apply_text
    from .scene import Scene
    scene = Scene.load(path)
    file = scene.source or path

    def step(option: str, fn, *args):
        nonlocal scene
        try:
            scene = fn(scene, *args)
        except ShadelabError as e:
            raise ShadelabError(e.reason, file=e.file if e.file and e.file != file else file, field=option) from None

    for opt, name in (("--size", "size"), ("--samples", "samples"), ("--shading", "shading"),
                      ("--lighting", "lighting"), ("--viewer", "viewer"), ("--space", "space"),
                      ("--flat-normal", "flat_normal")):
        value = getattr(a, name, None)
        if value is not None:
            step(opt, lambda s, n=name, v=value: s.with_overrides(**{n: v}))
    for name in getattr(a, "mistake", None) or []:
        step("--mistake", apply, "render.mistakes+", name)
    from .overrides import _camera_tree
    if getattr(a, "view", None):
        from .framing import frame_objects
        step("--view", lambda s: apply(s, "camera", _camera_tree(frame_objects(
            s.objects, s.base_dir, s.image.width / s.image.height, a.view))))
    framed = scene.framed
    for opt, path_, value in (("--eye", "camera.eye", getattr(a, "eye", None)),
                              ("--target", "camera.target", getattr(a, "target", None))):
        if value is not None:
            step(opt, apply, path_, value)
    if framed and (getattr(a, "eye", None) or getattr(a, "target", None)):
        # the framed camera moved: its near and far enclose the objects again
        from .framing import fit_depth, scene_box
        box = scene_box(scene.objects, scene.base_dir)
        if box is not None:
            step("--eye" if getattr(a, "eye", None) else "--target",
                 lambda s: apply(s, "camera", _camera_tree(fit_depth(s.camera, *box))))
    from .scenefile import MESH_EXTENSIONS
    if os.path.splitext(path)[1].lower() in MESH_EXTENSIONS and any(
            getattr(a, k, None) for k in ("view", "eye", "target")):
        # a mesh alone: its default light stays over the (new) viewer's shoulder
        import dataclasses
        from .framing import default_lights
        scene = dataclasses.replace(scene, lights=default_lights(scene.camera))
    for opt, path_, value in (("--light", "lights", getattr(a, "light", None)),
                              ("--diffuse", "objects.*.material.diffuse", getattr(a, "diffuse", None)),
                              ("--specular", "objects.*.material.specular", getattr(a, "specular", None)),
                              ("--shininess", "objects.*.material.shininess", getattr(a, "shininess", None)),
                              ("--weld", "objects.*.weld", getattr(a, "weld", None)),
                              ("--crease-angle", "objects.*.crease_angle", getattr(a, "crease_angle", None))):
        if value is not None:
            step(opt, apply, path_, value)
    for text in getattr(a, "sets", None) or []:
        path_ = text.partition("=")[0].strip()
        step(f"--set {path_}" if "=" in text else "--set", apply_text, text)
    return scene


def render_one(path: str, out: str, a: argparse.Namespace) -> None:
    """One scene (or mesh) file to the image `out`, with the command line's options; warnings on stderr and a
    'wrote' line on stdout unless --quiet."""
    import time
    from .io.images import image_format
    start = time.perf_counter()
    image_format(out)                       # an unknown format is refused before rendering
    scene = cli_scene(path, a)
    quiet = getattr(a, "quiet", False)
    write_render(scene, out, a.backend, a.max_memory, getattr(a, "aov", None), getattr(a, "aov_format", "exr"))
    if not quiet:       # (after the render: a scene that fails gets its one error line only)
        from .diagnostics import check
        for line in check(scene):
            print(f"shadelab: warning: {one_line(path)}: {one_line(line)}", file=sys.stderr)
        im = scene.image
        print(f"wrote {one_line(out)} ({im.width}x{im.height}, {scene.render.shading} shading, "
              f"{scene.render.lighting} lighting, {a.backend}, {time.perf_counter() - start:.2f} s)")


def write_render(scene, out: str, backend: str = "cpu", max_memory: int | None = None, aov=None,
                 aov_format: str = "exr") -> None:
    """Render a Scene to the image `out` (and its per-term images `aov`, names, beside it): what
    `shadelab render` writes, also per job of `shadelab batch`."""
    from .conventions import output_transfer, to_png_bytes
    from .io.images import write_image
    from .pipeline import render, render_image_and_aovs
    aovs = None
    if aov:
        from .terms import check_aovs
        names = check_aovs(",".join(aov), len(scene.lights), field="--aov")
        image, aovs = render_image_and_aovs(scene, names, backend, max_memory)
    else:
        image = render(scene, backend=backend, max_memory=max_memory)
    try:
        write_image(out, to_png_bytes(image, output_transfer(scene)), fast=True)
        if aovs is not None:
            from .io.aovs import write_aovs
            write_aovs(os.path.splitext(out)[0], aovs, aov_format, output_transfer(scene))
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


class Parser(argparse.ArgumentParser):
    """argparse with "did you mean" for a misspelt option or choice (Python 3.11's argparse has neither)."""

    def error(self, message: str):  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}{suggestion(self, message)}\n")


def _all_options(parser: argparse.ArgumentParser) -> list[str]:
    """Every --option of parser and of its subcommands (read from their help texts)."""
    import re
    parsers = [parser] + list(getattr(parser, "subcommands", {}).values())
    return sorted({o for q in parsers for o in re.findall(r"--[A-Za-z][\w-]*", q.format_help())})


def suggestion(parser: argparse.ArgumentParser, message: str) -> str:
    """'; did you mean --shading?' for an unrecognized option or an invalid choice in argparse's message."""
    import difflib
    import re
    m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
    if m:
        choices = re.findall(r"'([^']*)'", m.group(2))
        near = difflib.get_close_matches(m.group(1), choices, n=1, cutoff=0.5)
        return f"; did you mean {near[0]!r}?" if near else ""
    if "unrecognized arguments" in message or "ambiguous option" in message:
        root = getattr(parser, "root", parser)
        options = _all_options(root)
        for q in getattr(root, "subcommands", {}).values():
            if not hasattr(q, "root"):
                q.root = root
        hints = []
        for word in re.findall(r"(?<!\S)(--?[A-Za-z][\w-]*)", message.split(":", 1)[-1]):
            near = difflib.get_close_matches(word.split("=")[0], options, n=1, cutoff=0.6)
            if near:
                hints.append((word, near[0]))
        if len(hints) == 1:
            return f"; did you mean {hints[0][1]}?"
        if hints:
            return f"; did you mean {', '.join(f'{w} -> {n}' for w, n in hints)}?"
    return ""


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="shadelab", description="Render triangle meshes with the classic local "
                                "illumination models (flat, Gouraud, Phong; Phong and Blinn-Phong lighting).")
    p.add_argument("--version", action=_VersionAction)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene or a mesh file to PNG")
    add_render_args(r)
    r.set_defaults(run=run_render)
    d = sub.add_parser("demo", help="render a built-in scene: flat, Gouraud and Phong side by side")
    d.add_argument("-o", "--output", default="demo.png", help="output PNG (default: demo.png)")
    d.add_argument("--backend", choices=("cpu", "gl"), default="cpu", help="cpu or gl (default: cpu)")
    d.set_defaults(run=run_demo)
    c = sub.add_parser("compile", help="build the CPU kernels into Numba's cache ahead of the first render "
                       "(for containers and cluster workers), on every core")
    c.add_argument("-j", "--jobs", type=_positive_int, metavar="N", help="processes (default: one per core)")
    c.set_defaults(run=run_compile)
    from . import cli_probe
    cli_probe.add_parser(sub)
    check.add_parser(sub)
    from .batch.cli import add_parser as add_batch_parser
    add_batch_parser(sub)
    from . import grid, highlight, turntable        # the teaching tools: grids, lobes, turntables
    grid.add_parser(sub)
    highlight.add_parser(sub)
    turntable.add_parser(sub)
    from .view import add_parser as add_view_parser; add_view_parser(sub)  # noqa: E702 - shadelab view
    p.subcommands = sub.choices      # (every subcommand, also those added after this line)
    for sub_parser in [p] + list(sub.choices.values()):
        sub_parser.root = p          # for did-you-mean across subcommands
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
