#!/usr/bin/env python
"""A 36-frame 512x512 turntable (shadelab.turntable.turntable) of a 100k-triangle mesh, warm cache.

    python benchmarks/bm_turntable.py                  # 100,820-triangle geodesic sphere + the bunny
    python benchmarks/bm_turntable.py --frames 36 --size 512 --repeat 3 --shading phong

Goal (issue 26): the 36 frames in at most 3 s on 2 cores with a warm kernel cache.  Per mesh it
prints: the render time of the 36 frames (turntable(), all frames in this process, the best and
median of --repeat runs after one warm-up run), frames/s, and the time to encode them as GIF and
WebP (turntable.encode; not part of the goal, reported apart).  Meshes: the benchmark's geodesic
sphere of 20 * 71^2 = 100,820 triangles (_common.geodesic_sphere, its camera and light), and, when
../shared/assets is present, the Stanford bunny (69,451 triangles) in the same scene.  The sphere
is a hard case for a turntable's look (every frame alike) but not for the renderer: each frame
transforms, lights and rasterizes all its triangles anew.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.normpath(os.path.join(HERE, "..", "src")))
sys.path.insert(0, HERE)
from _common import BUNNY, bunny_mesh, env_line, shadelab_scene, sphere_mesh  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=36)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--shading", default="phong", choices=("flat", "gouraud", "phong"))
    ap.add_argument("--lights", default="camera", choices=("world", "camera"))
    a = ap.parse_args()

    from shadelab.turntable import encode, turntable
    print(env_line())
    meshes = [("geodesic sphere", sphere_mesh("100k"))]
    if os.path.exists(BUNNY):
        meshes.append(("Stanford bunny", bunny_mesh()))
    for label, (pos, faces, nrm, model) in meshes:
        scene = shadelab_scene(pos, faces, nrm, model, a.size, a.shading)
        turntable(scene, 2, lights=a.lights, progress=False)          # kernels loaded, buffers made
        times = []
        for _ in range(a.repeat):
            t = time.perf_counter()
            frames = turntable(scene, a.frames, lights=a.lights, progress=False)
            times.append(time.perf_counter() - t)
        best, med = min(times), statistics.median(times)
        enc = {}
        for ext in (".gif", ".webp"):
            t = time.perf_counter()
            data = encode(frames, ext)
            enc[ext] = (time.perf_counter() - t, len(data))
        goal = "meets" if best <= 3.0 else "misses"
        print(f"{label}, {len(faces):,} triangles, {a.frames} frames {a.size}x{a.size} {a.shading}: "
              f"render {best:.2f} s best / {med:.2f} s median of {a.repeat} "
              f"({a.frames / best:.1f} frames/s; {goal} the 3 s goal); encode GIF {enc['.gif'][0]:.2f} s "
              f"({enc['.gif'][1] / 1024:.0f} KiB), WebP {enc['.webp'][0]:.2f} s ({enc['.webp'][1] / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()
