#!/usr/bin/env python
"""shadelab's CPU renderer versus Mesa llvmpipe (moderngl, EGL headless) on the same scenes.

A frame:
  shadelab  - shadelab.render(scene) on a Scene already built (mesh in memory as a shadelab.Mesh),
              up to the returned float32 image; warm-up renders (Numba compile/cache load) excluded.
  llvmpipe  - clear, draw, ctx.finish(), read the RGBA8 (or --gl-float: RGBA32F) target back into a
              preallocated NumPy array; the mesh is uploaded to GL buffers once, programs compiled once.
  shadelab-gl (--backend gl) - shadelab.render(scene, backend="gl"), "n/a" if that raises.

The two renderers alternate frame by frame (the order flips every repeat). The GLSL program does the
same work as shadelab: per-vertex transform; flat (geometry shader: face normal at the centroid, once per
triangle), Gouraud (Blinn-Phong per vertex, interpolated) or Phong (Blinn-Phong per pixel, renormalized
normal); one point light, local viewer; depth test.  Each cell also compares the two images (8-bit
levels where both cover; coverage IoU) so the comparison is apples to apples.

    python benchmarks/bm_llvmpipe.py                 # full: spheres 10k/100k/1M + bunny, 512 & 1024, 3 shadings
    python benchmarks/bm_llvmpipe.py --quick         # smoke run
    python benchmarks/bm_llvmpipe.py --only 1m,phong --sizes 1024 --repeat 9 --backend gl

Timings on a shared 2-core machine are noisy: look at min as well as the median.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import _common as C  # noqa: E402

MESHES = ("10k", "100k", "1m", "bunny")
SHADINGS = ("flat", "gouraud", "phong")


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="fewer cells and repeats (smoke run)")
    p.add_argument("--repeat", type=int, default=None, help="timed frames per renderer per cell (default 7; quick 3)")
    p.add_argument("--warmup", type=int, default=2, help="untimed frames per renderer per cell (default 2)")
    p.add_argument("--sizes", default=None, help="comma-separated square sizes (default 512,1024; quick 512)")
    p.add_argument("--only", default=None,
                   help="comma-separated filters over mesh (10k,100k,1m,4m,bunny), size and shading; "
                        "filters of one kind are ORed, kinds ANDed; e.g. --only 1m,bunny,phong")
    p.add_argument("--backend", choices=("cpu", "gl"), default="cpu",
                   help="gl: also time shadelab.render(scene, backend='gl') as an extra column")
    p.add_argument("--gl-float", action="store_true", help="RGBA32F colour target for llvmpipe instead of RGBA8")
    p.add_argument("--bunny", default=C.BUNNY, help="path of the Stanford bunny OBJ")
    return p.parse_args(argv)


def select(args):
    meshes = ["10k", "100k"] if args.quick else list(MESHES)
    sizes = [int(s) for s in args.sizes.split(",")] if args.sizes else ([512] if args.quick else [512, 1024])
    shadings = list(SHADINGS)
    if args.only:
        toks = [t.strip().lower() for t in args.only.split(",") if t.strip()]
        m = [t for t in toks if t in MESHES + ("4m",)]
        s = [int(t) for t in toks if t.isdigit()]
        h = [t for t in toks if t in SHADINGS]
        bad = [t for t in toks if t not in m and t not in h and not t.isdigit()]
        if bad:
            sys.exit(f"--only: unknown filter(s) {bad}; use {', '.join(MESHES + ('4m',))}, sizes, {', '.join(SHADINGS)}")
        if m:
            meshes = m
        if s:
            sizes = s
        if h:
            shadings = h
    return meshes, sizes, shadings


def main(argv=None):
    args = parse_args(argv)
    repeat = args.repeat or (3 if args.quick else 7)
    meshes, sizes, shadings = select(args)
    import numpy as np
    import shadelab

    print(f"# bm_llvmpipe: shadelab {shadelab.__version__} (CPU, Numba) vs Mesa llvmpipe via moderngl/EGL")
    print(f"# {C.env_line()}")
    gl = C.GLBench(float_target=args.gl_float)
    print(f"# GL: {gl.renderer}; target {'RGBA32F' if args.gl_float else 'RGBA8'} + depth24")
    print(f"# repeat {repeat} timed frames per renderer per cell (alternating), {args.warmup} warm-up; "
          f"times in ms: median [min-max]")
    print("# mad/p99: mean / 99th-percentile |shadelab - llvmpipe| in 8-bit levels where both cover; "
          "IoU: coverage overlap")

    # ---- meshes (built once, outside any timing)
    mesh_data = {}
    for name in meshes:
        if name == "bunny":
            if not os.path.exists(args.bunny):
                print(f"# bunny: skipped: {args.bunny} does not exist")
                continue
            t = time.perf_counter()
            pos, faces, nrm, model = C.bunny_mesh(args.bunny)
            print(f"# bunny: {len(faces)} triangles, {len(pos)} vertices (loaded by shadelab.io.meshes.load_mesh "
                  f"in {time.perf_counter() - t:.1f} s)")
        else:
            pos, faces, nrm, model = C.sphere_mesh(name)
            print(f"# sphere-{name}: geodesic frequency {C.SPHERE_FREQ[name]}: {len(faces)} triangles, "
                  f"{len(pos)} vertices, radius {C.sphere_radius():.3f} (silhouette ~{C.COVERAGE:.0%} of the frame)")
        mesh_data[name] = (pos, faces, nrm, model, shadelab.Mesh(pos, faces, nrm))
        gl.upload(name, pos, faces, nrm, model)

    # ---- shadelab's own GL backend, if there is one
    gl_backend_err = None
    if args.backend == "gl":
        gl_backend_err = C.probe_shadelab_gl()
        print(f"# shadelab backend='gl': " + ("available (own EGL context, switched around its frames)"
                                               if gl_backend_err is None else f"n/a ({gl_backend_err})"))

    # ---- cells
    hdr = (f"{'scene':<12}{'tris':>9} {'size':>5} {'shading':<8} {'shadelab ms':>22} {'llvmpipe ms':>22} "
           f"{'ratio':>7}")
    if args.backend == "gl":
        hdr += f" {'sl-gl ms':>22} {'sl-gl/lp':>8} {'gl-mad':>6}"
    hdr += f" {'cover':>6} {'IoU':>6} {'mad':>5} {'p99':>4} {'steal':>5}"
    print()
    print(hdr)
    print("-" * len(hdr))
    rows = []
    run_cpu0 = C.cpu_times()
    for name, (pos, faces, nrm, model, mesh) in mesh_data.items():
        label = name if name == "bunny" else f"sphere-{name}"
        for size in sizes:
            for sh in shadings:
                scene = C.shadelab_scene(pos, faces, nrm, model, size, sh, mesh=mesh)
                frame_gl = gl.setup(name, size, sh)
                have_slgl = args.backend == "gl" and gl_backend_err is None
                if have_slgl:
                    slgl_enter, slgl_frame, slgl_leave = C.shadelab_gl_frame(scene, gl)
                for _ in range(max(args.warmup, 1)):
                    img = shadelab.render(scene)
                    out = frame_gl()
                    if have_slgl:
                        slgl_enter()
                        slgl_img = slgl_frame()
                        slgl_leave()
                rgb, cov = gl.image8(out)
                agree = C.agreement(img, rgb, cov)
                t_sl, t_gl, t_slgl = [], [], []
                cpu0 = C.cpu_times()
                for r in range(repeat):
                    order = ("sl", "gl") if r % 2 == 0 else ("gl", "sl")
                    for who in order:
                        if who == "sl":
                            t_sl.append(C.timed(lambda: shadelab.render(scene))[0])
                        else:
                            t_gl.append(C.timed(frame_gl)[0])
                    if have_slgl:
                        slgl_enter()
                        t_slgl.append(C.timed(slgl_frame)[0])
                        slgl_leave()
                steal = C.steal_share(cpu0, C.cpu_times())
                s_sl, s_gl = C.stats_ms(t_sl), C.stats_ms(t_gl)
                ratio = s_sl[0] / s_gl[0]
                cell = lambda s: f"{C.fmt_ms(s[0])} [{C.fmt_ms(s[1])}-{C.fmt_ms(s[2])}]"  # noqa: E731
                line = (f"{label:<12}{len(faces):>9} {size:>5} {sh:<8} {cell(s_sl):>22} {cell(s_gl):>22} "
                        f"{ratio:>6.2f}x")
                if args.backend == "gl":
                    if have_slgl:
                        s_slgl = C.stats_ms(t_slgl)
                        d = np.abs(C.to8(slgl_img).astype(np.int16) - C.to8(img).astype(np.int16)).mean()
                        line += f" {cell(s_slgl):>22} {s_slgl[0] / s_gl[0]:>7.1f}x {d:>6.2f}"
                    else:
                        line += f" {'n/a':>22} {'n/a':>8} {'n/a':>6}"
                line += (f" {agree['cov_sl']:>6.1%} {agree['iou']:>6.4f} {agree['mad']:>5.2f} "
                         f"{agree['p99']:>4.0f} " + (f"{steal:>5.1%}" if steal is not None else f"{'n/a':>5}"))
                print(line, flush=True)
                rows.append((label, size, sh, ratio, agree))

    if not rows:
        print("no cells selected")
        return 1
    print()
    ratios = [r[3] for r in rows]
    gm = math.exp(sum(math.log(x) for x in ratios) / len(ratios))
    per = []
    for sh in shadings:
        rs = [r[3] for r in rows if r[2] == sh]
        if rs:
            per.append(f"{sh} {math.exp(sum(math.log(x) for x in rs) / len(rs)):.2f}x")
    worst_mad = max(r[4]["mad"] for r in rows)
    worst_iou = min(r[4]["iou"] for r in rows)
    lo, hi = min(rows, key=lambda r: r[3]), max(rows, key=lambda r: r[3])
    steal = C.steal_share(run_cpu0, C.cpu_times())
    print(f"SUMMARY: {len(rows)} cells; shadelab/llvmpipe median-frame ratio: geometric mean {gm:.2f}x "
          f"({', '.join(per)}); best {lo[3]:.2f}x ({lo[0]} {lo[1]} {lo[2]}), worst {hi[3]:.2f}x "
          f"({hi[0]} {hi[1]} {hi[2]}); {sum(r[3] <= 0.5 for r in rows)} of {len(rows)} cells at or under 0.5; "
          f"images agree: worst mean |diff| {worst_mad:.2f} levels, worst coverage IoU {worst_iou:.4f}; "
          f"CPU time stolen by the hypervisor: " + (f"{steal:.1%}" if steal is not None else "n/a"))
    print("(ratio > 1: shadelab is slower than llvmpipe by that factor; steal: the share of the machine's CPU "
          "time its hypervisor gave to others during the cell, which slows both renderers unevenly)")
    if args.backend == "gl":
        print("(sl-gl: shadelab.render(scene, backend='gl'); sl-gl/lp: its ratio to llvmpipe; gl-mad: mean "
              "|sl-gl - shadelab cpu| in 8-bit levels over the whole frame)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
