"""Turntables: the camera orbits its target, one frame per step, written as GIF, WebP or MP4.

    shadelab turntable bunny.obj --frames 36 -o spin.gif
    frames = shadelab.turntable.turntable(scene, frames=36)      # list of (H, W, 3) uint8

The orbit: frame k of N renders the scene with the camera turned by the angle a_k = k * 360 / N
degrees about the axis through camera.target parallel to the world up axis +Y (right-hand rule:
seen from above, +Y towards the viewer, the camera goes counter-clockwise; eye - target = (0, 0, 1)
turns towards (1, 0, 0)).  The eye's height above the target (its elevation) and its distance
stay as they are; the camera's up vector turns with it.  Frame 0 is the scene's own view
(``render(scene)``).  The lights turn with the camera by default (``lights="camera"``: the view
a real turntable gives, the object spinning under fixed studio lights, so a mesh file's default
light stays over the viewer's shoulder), or stay where the scene puts them in the world
(``lights="world"``: only the camera moves, and the far side may be dark).

All frames render in this one process, through ``render()`` in a loop (the compiled kernels load
once).  GIF (one palette for all frames) and WebP are encoded by Pillow (WebP through imageio) with
fixed settings, so the same scene gives the same bytes on every run; MP4 (H.264, yuv420p) goes
through imageio-ffmpeg.
"""
from __future__ import annotations

import dataclasses
import math
import os
import sys
from typing import Any

import numpy as np

from .errors import ShadelabError
from .scene import Scene

FORMATS = (".gif", ".webp", ".mp4")
LIGHT_MODES = ("world", "camera")


def _turn(p: tuple[float, float, float], c: tuple[float, float, float], cos_a: float, sin_a: float):
    """p turned about the axis through c parallel to +Y (c = 0: a direction)."""
    x, y, z = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    return (c[0] + cos_a * x + sin_a * z, c[1] + y, c[2] - sin_a * x + cos_a * z)


def orbit(scene: Scene, angle: float, lights: str = "camera") -> Scene:
    """The scene with its camera turned by `angle` degrees about the vertical axis through its
    target (see the module's docstring); lights="camera" turns the lights with it."""
    if lights not in LIGHT_MODES:
        raise ShadelabError(f"must be one of {', '.join(LIGHT_MODES)}; got {lights!r}", field="--lights")
    if angle == 0:
        return scene
    a = math.radians(angle)
    cos_a, sin_a = math.cos(a), math.sin(a)
    cam = scene.camera
    zero = (0.0, 0.0, 0.0)
    camera = dataclasses.replace(cam, eye=_turn(cam.eye, cam.target, cos_a, sin_a),
                                 up=_turn(cam.up, zero, cos_a, sin_a))
    # a framed scene's camera (computed for its objects and size) is kept as given from here on
    new = dataclasses.replace(scene, camera=camera, framed=False)
    if lights == "camera":
        turned = []
        for light in scene.lights:
            pos = None if light.position is None else _turn(light.position, cam.target, cos_a, sin_a)
            d = None if light.direction is None else _turn(light.direction, zero, cos_a, sin_a)
            turned.append(dataclasses.replace(light, position=pos, direction=d))
        new = dataclasses.replace(new, lights=tuple(turned))
    return new


def angles(frames: int) -> list[float]:
    """a_k = k * 360 / frames degrees, k = 0 .. frames - 1."""
    return [k * 360.0 / frames for k in range(frames)]


def check_frames(frames: Any, field: str = "--frames") -> int:
    if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)):
        try:
            text = str(frames).strip()
            frames = int(text)
        except ValueError:
            raise ShadelabError(f"expected a whole number of frames, got {frames!r}", field=field) from None
    if not 1 <= frames <= 10000:
        raise ShadelabError(f"must be between 1 and 10000, got {frames}", field=field)
    return int(frames)


def turntable(scene: Scene | str | os.PathLike, frames: int = 36, backend: str = "cpu", lights: str = "camera",
              progress: bool | None = None, **overrides: Any) -> list[np.ndarray]:
    """The N frames of the orbit as (height, width, 3) uint8 (the scene's PNG bytes, transfer curve
    applied).  progress: a tqdm bar on stderr; None = only when stderr is a terminal.
    overrides: [render]/[image] fields, as for render()."""
    from .conventions import output_transfer, to_png_bytes
    from .pipeline import render
    if not isinstance(scene, Scene):
        scene = Scene.load(os.fspath(scene))
    if overrides:
        scene = scene.with_overrides(**overrides)
    n = check_frames(frames)
    if lights not in LIGHT_MODES:
        raise ShadelabError(f"must be one of {', '.join(LIGHT_MODES)}; got {lights!r}", field="--lights")
    if progress is None:
        progress = _isatty(sys.stderr)
    bar = None
    if progress:
        try:
            from tqdm import tqdm
            bar = tqdm(total=n, unit="frame", file=sys.stderr, desc="turntable", leave=False)
        except ImportError:
            bar = None
    transfer = output_transfer(scene)
    out = []
    try:
        for a in angles(n):
            out.append(to_png_bytes(render(orbit(scene, a, lights), backend=backend), transfer))
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return out


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def check_output(path: str) -> str:
    """The output's extension (lower case), or a ShadelabError naming the ones known."""
    ext = os.path.splitext(path)[1].lower()
    if ext not in FORMATS:
        raise ShadelabError(f"unknown animation type {ext or '(none)'!r}; expected {', '.join(FORMATS)}", file=path)
    return ext


def gif_palette(frames: list[np.ndarray]):
    """One 256-colour palette for every frame (a Pillow "P" image): median cut over all frames, at
    every k-th pixel both ways so that at most about a million pixels are looked at (k = 4 for 36
    frames of 512x512, 1 for small ones).  One palette keeps a colour from flickering between frames,
    and mapping each frame to it is several times faster than quantizing each frame on its own."""
    from PIL import Image
    total = sum(f.shape[0] * f.shape[1] for f in frames)
    k = max(1, math.ceil(math.sqrt(total / 1e6)))
    mosaic = np.concatenate([np.ascontiguousarray(f[::k, ::k]) for f in frames], axis=0)
    return Image.fromarray(mosaic, "RGB").quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)


def encode(frames: list[np.ndarray], ext: str, fps: float = 24.0) -> bytes:
    """GIF or WebP bytes of the frames (looping forever, 1000 / fps ms a frame), with fixed
    settings (the same bytes for the same frames).  GIF: Pillow, one palette for all frames
    (gif_palette), no dithering; WebP: Pillow through imageio, lossy, quality 90."""
    duration = int(round(1000.0 / fps))
    if ext == ".gif":
        import io
        from PIL import Image
        pal = gif_palette(frames)
        ims = [Image.fromarray(np.ascontiguousarray(f), "RGB").quantize(palette=pal, dither=Image.Dither.NONE)
               for f in frames]
        buf = io.BytesIO()
        ims[0].save(buf, format="GIF", save_all=True, append_images=ims[1:], duration=duration, loop=0)
        return buf.getvalue()
    if ext == ".webp":
        import imageio.v3 as iio
        return iio.imwrite("<bytes>", np.stack(frames), extension=".webp", plugin="pillow", duration=duration,
                           loop=0, quality=90, method=4)
    raise ValueError(ext)


def write(path: str, frames: list[np.ndarray], fps: float = 24.0) -> None:
    """Write the frames to `path` (.gif, .webp or .mp4): to a temporary file in the same folder,
    then renamed, so a failure never leaves a partial file; the usual permissions (the umask's, or
    the replaced file's)."""
    from .io.images import replacing
    ext = check_output(path)
    with replacing(path) as tmp:
        if ext == ".mp4":
            _write_mp4(tmp, frames, fps)
        else:
            data = encode(frames, ext, fps)
            with open(tmp, "wb") as f:
                f.write(data)


def _write_mp4(path: str, frames: list[np.ndarray], fps: float) -> None:
    """H.264 in yuv420p through imageio-ffmpeg; an odd width or height is padded by repeating the
    last column or row (yuv420p needs even sizes), never rescaled."""
    import imageio_ffmpeg
    h, w = frames[0].shape[:2]
    ph, pw = h % 2, w % 2
    writer = imageio_ffmpeg.write_frames(path, (w + pw, h + ph), fps=fps, codec="libx264", quality=8,
                                         macro_block_size=1, ffmpeg_log_level="error")
    writer.send(None)
    try:
        for f in frames:
            if ph or pw:
                f = np.pad(f, ((0, ph), (0, pw), (0, 0)), mode="edge")
            writer.send(np.ascontiguousarray(f))
    finally:
        writer.close()


def add_parser(subparsers) -> None:
    from .cli import add_scene_args
    p = subparsers.add_parser(
        "turntable", help="orbit the camera about its target and write an animation (GIF, WebP, MP4)",
        description="Render SCENE with the camera turned by k * 360 / N degrees about the vertical axis (+Y) "
                    "through its target (elevation and distance kept), k = 0 .. N-1, all in one process, and "
                    "write them as one animation: .gif and .webp (the same bytes on every run) or .mp4.")
    p.add_argument("scene", help="a .toml/.json scene or a mesh file")
    p.add_argument("--frames", default="36", metavar="N", help="frames in one full turn (default 36)")
    p.add_argument("--fps", default="24", metavar="F", help="frames per second (default 24)")
    p.add_argument("-o", "--output", help="output .gif, .webp or .mp4 (default: SCENE's base name with "
                   ".turntable.gif, here)")
    p.add_argument("--lights", choices=LIGHT_MODES, default="camera",
                   help="camera: the lights turn with the camera, as if the object spun on a turntable "
                   "(default); world: they stay where the scene puts them")
    p.add_argument("--backend", choices=("cpu", "gl"), default="cpu", help="cpu or gl (default: cpu)")
    add_scene_args(p)
    p.set_defaults(run=run)


def _fps(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ShadelabError(f"expected a number, got {text!r}", field="--fps") from None
    if not (math.isfinite(v) and 0.1 <= v <= 1000):
        raise ShadelabError(f"must be between 0.1 and 1000, got {text}", field="--fps")
    return v


def run(a) -> int:
    out = a.output or os.path.splitext(os.path.basename(a.scene))[0] + ".turntable.gif"
    check_output(out)
    n = check_frames(a.frames)
    fps = _fps(a.fps)
    from .cli import cli_scene
    scene = cli_scene(a.scene, a)
    frames = turntable(scene, n, backend=a.backend, lights=a.lights)
    try:
        write(out, frames, fps)
    except (OSError, ValueError) as e:
        raise ShadelabError(f"cannot write animation: {getattr(e, 'strerror', None) or e}", file=out) from None
    print(f"wrote {out} ({len(frames)} frames of {scene.image.width}x{scene.image.height}, {fps:g} frames/s)")
    return 0


__all__ = ["orbit", "angles", "turntable", "gif_palette", "encode", "write", "check_output", "check_frames", "add_parser",
           "FORMATS"]
