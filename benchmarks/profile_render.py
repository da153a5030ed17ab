#!/usr/bin/env python
"""Where a frame of shadelab.render (the fused path) goes: each function render() calls, timed in place.

    python benchmarks/profile_render.py --mesh 100k --size 1024 --shading phong
    NUMBA_NUM_THREADS=1 python benchmarks/profile_render.py --mesh 1m --shading gouraud

The functions are wrapped (module attribute replaced by a timing wrapper), so the frame is the real
render(); "glue" is render() minus its top-level stages (Python between them), "render-tiles" is
everything but the per-tile raster+shade kernel.  Names that the current code does not have are
skipped.  Median and min over --repeat frames after 3 warm-up frames, ms.
"""
from __future__ import annotations

import argparse
import importlib
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402

STAGES = [("shadelab.prepare", "prepare"), ("shadelab.prepare", "transform_vertices"),
          ("shadelab.prepare", "prepare_faces"), ("shadelab.raster.kernels", "setup_and_bin"),
          ("shadelab.raster.setup", "setup_triangles"), ("shadelab.raster.setup", "snap_vertices"),
          ("shadelab.raster.setup", "count_slots"), ("shadelab.raster.setup", "emit_triangles"),
          ("shadelab.raster.kernels", "bin_fill"),
          ("shadelab.pipeline", "raster_ahead"), ("shadelab.pipeline", "light_stage"),
          ("shadelab.tiles", "render_tiles")]
TOP = ("prepare", "setup_and_bin", "raster_ahead", "light_stage", "render_tiles")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--mesh", default="100k", help="10k, 100k, 1m, 4m (geodesic spheres) or bunny")
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--shading", default="phong")
    p.add_argument("--repeat", type=int, default=15)
    a = p.parse_args(argv)
    import shadelab
    if a.mesh == "bunny":
        if not os.path.exists(C.BUNNY):
            raise SystemExit(f"bunny not found at {C.BUNNY}")
        pos, faces, nrm, model = C.bunny_mesh()
    else:
        pos, faces, nrm, model = C.sphere_mesh(a.mesh)
    scene = C.shadelab_scene(pos, faces, nrm, model, a.size, a.shading, mesh=shadelab.Mesh(pos, faces, nrm))
    times, order = {}, []

    def wrap(modname, fname):
        mod = importlib.import_module(modname)
        f = getattr(mod, fname, None)
        if f is None:
            return
        order.append(fname)

        def timed(*args, **kw):
            t0 = time.perf_counter()
            r = f(*args, **kw)
            times.setdefault(fname, []).append(time.perf_counter() - t0)
            return r
        setattr(mod, fname, timed)

    for m, f in STAGES:
        wrap(m, f)
    for _ in range(3):
        shadelab.render(scene)
    times.clear()
    total = []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        shadelab.render(scene)
        total.append(time.perf_counter() - t0)
    print(f"# {a.mesh} ({len(faces)} triangles) {a.size}x{a.size} {a.shading}, "
          f"threads={os.environ.get('NUMBA_NUM_THREADS', 'all')}; {C.env_line()}")
    print(f"  {'stage':<20}{'median':>8}{'min':>8}  ms")
    for k in order:
        if k in times:
            v = times[k]
            print(f"  {k:<20}{statistics.median(v) * 1e3:8.2f}{min(v) * 1e3:8.2f}")
    top = [k for k in TOP if k in times]
    glue = [t - sum(times[k][i] for k in top) for i, t in enumerate(total)]
    rest = [t - times["render_tiles"][i] for i, t in enumerate(total)] if "render_tiles" in times else total
    for name, v in (("glue", glue), ("render-tiles", rest), ("render()", total)):
        print(f"  {name:<20}{statistics.median(v) * 1e3:8.2f}{min(v) * 1e3:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
