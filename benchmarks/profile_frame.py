#!/usr/bin/env python
"""Time shadelab's pipeline stages separately for one scene: prepare -> rasterize -> shade -> resolve.

    python benchmarks/profile_frame.py --mesh 100k --size 1024 --shading phong
    python benchmarks/profile_frame.py --mesh 1m --size 1024 --shading flat,gouraud,phong --repeat 7

Stages (the same calls shadelab.render makes, in order):
  prepare    shadelab.prepare.prepare(scene)                      vertex stage, transforms, clip coords
  rasterize  shadelab.pipeline.rasterize(prep)                    (raster.setup + raster.kernels), with
             sub-rows "setup" / "kernel" when raster.setup.setup_triangles and
             raster.kernels.rasterize_kernel can be called as in render (skipped silently otherwise)
  shade      shadelab.pipeline.shade(prep, frags)                 lighting per face / vertex / pixel
  resolve    np.empty + shadelab.shading.resolve(...)             clamp, box filter, background
Each stage is timed on its own (median of --repeat after --warmup untimed full frames), and the end-to-end
shadelab.render(scene) is timed too, so the sum of the stages can be checked against it.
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


def pipeline_module():
    for name in ("shadelab.pipeline", "shadelab.render"):
        try:
            mod = importlib.import_module(name)
        except ImportError:
            continue
        if hasattr(mod, "rasterize") and hasattr(mod, "shade"):
            return mod
    raise SystemExit("cannot find the pipeline module (shadelab.pipeline or shadelab.render) with rasterize/shade")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--mesh", default="100k", help="10k, 100k, 1m, 4m (geodesic spheres) or bunny")
    p.add_argument("--size", type=int, default=1024)
    p.add_argument("--shading", default="phong", help="comma-separated: flat,gouraud,phong")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--warmup", type=int, default=2)
    a = p.parse_args(argv)

    import numpy as np
    import shadelab
    from shadelab import shading as sh
    from shadelab.prepare import prepare
    pl = pipeline_module()

    if a.mesh == "bunny":
        if not os.path.exists(C.BUNNY):
            raise SystemExit(f"bunny not found at {C.BUNNY}")
        pos, faces, nrm, model = C.bunny_mesh()
    elif a.mesh in C.SPHERE_FREQ:
        pos, faces, nrm, model = C.sphere_mesh(a.mesh)
    else:
        raise SystemExit(f"--mesh: expected one of {', '.join(C.SPHERE_FREQ)}, bunny; got {a.mesh!r}")
    mesh = shadelab.Mesh(pos, faces, nrm)
    print(f"# profile_frame: {a.mesh} ({len(faces)} triangles, {len(pos)} vertices), {a.size}x{a.size}, "
          f"median of {a.repeat} (warm-up {a.warmup}); pipeline module {pl.__name__}")
    print(f"# {C.env_line()}")

    # optional split of rasterize into triangle setup and the tiled kernel (internal API: guarded)
    split = None
    try:
        from shadelab.raster.kernels import rasterize_kernel
        from shadelab.raster.setup import setup_triangles

        def split_raster(prep):
            clip = np.ascontiguousarray(prep.clip, np.float64)
            fcs = np.ascontiguousarray(prep.faces[prep.draw], np.int64)
            t0 = time.perf_counter()
            st = setup_triangles(clip, fcs, prep.width, prep.height)
            t1 = time.perf_counter()
            rasterize_kernel(*st, prep.width, prep.height)
            t2 = time.perf_counter()
            return t1 - t0, t2 - t1
        split = split_raster
    except Exception:  # noqa: BLE001
        split = None

    for shading in [s.strip() for s in a.shading.split(",") if s.strip()]:
        scene = C.shadelab_scene(pos, faces, nrm, model, a.size, shading, mesh=mesh)
        for _ in range(max(a.warmup, 1)):
            shadelab.render(scene)
        times = {k: [] for k in ("prepare", "rasterize", "  setup", "  kernel", "shade", "resolve", "render()")}
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            prep = prepare(scene)
            t1 = time.perf_counter()
            frags = pl.rasterize(prep)
            t2 = time.perf_counter()
            color = pl.shade(prep, frags)
            t3 = time.perf_counter()
            out = np.empty((scene.image.height, scene.image.width, 3), np.float32)
            sh.resolve(color, frags.face, prep.background, prep.samples, out)
            t4 = time.perf_counter()
            times["prepare"].append(t1 - t0)
            times["rasterize"].append(t2 - t1)
            times["shade"].append(t3 - t2)
            times["resolve"].append(t4 - t3)
            if split is not None:
                try:
                    s_setup, s_kernel = split(prep)
                    times["  setup"].append(s_setup)
                    times["  kernel"].append(s_kernel)
                except Exception:  # noqa: BLE001 - internals changed under us: drop the split
                    split = None
            t5 = time.perf_counter()
            shadelab.render(scene)
            times["render()"].append(time.perf_counter() - t5)
        covered = int((frags.face >= 0).sum())
        med = {k: statistics.median(v) * 1e3 for k, v in times.items() if v}
        total = med["prepare"] + med["rasterize"] + med["shade"] + med["resolve"]
        print()
        print(f"{shading}: {covered} covered pixels ({covered / (a.size * a.size):.1%}), {len(faces)} triangles")
        print(f"  {'stage':<12}{'median ms':>10}{'min ms':>9}{'max ms':>9}{'share':>7}{'ns/tri':>9}{'ns/px':>8}")
        for k, v in times.items():
            if not v:
                continue
            m = med[k]
            share = f"{m / total:>6.0%}" if k != "render()" else f"{'':>6}"
            print(f"  {k:<12}{m:>10.1f}{min(v) * 1e3:>9.1f}{max(v) * 1e3:>9.1f} {share}"
                  f"{m * 1e6 / len(faces):>9.1f}{m * 1e6 / (a.size * a.size):>8.1f}")
        print(f"  {'sum':<12}{total:>10.1f}   (render() end to end: {med['render()']:.1f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
