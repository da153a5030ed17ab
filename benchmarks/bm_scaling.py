#!/usr/bin/env python
"""How shadelab's frame time and peak memory grow with triangles and with pixels.

    python benchmarks/bm_scaling.py                   # triangles 10k..4M at 1024^2; pixels 256^2..4096^2 at 100k
    python benchmarks/bm_scaling.py --big             # plus 4096x4096 with ~4M triangles (slow)
    python benchmarks/bm_scaling.py --quick           # smoke run (small cells, 1 repeat)
    python benchmarks/bm_scaling.py --shading flat --gl

A first process fills the Numba cache; then every cell runs in a fresh subprocess, which
  1. imports shadelab and loads the mesh (a geodesic sphere written once by the parent as .npy),
  2. renders a tiny sphere (32x32, same shading) so every Numba kernel is loaded from the cache (or
     compiled, when src/ changed) and the thread pool is up,
  3. calls malloc_trim(0), resets its peak-RSS mark to its current RSS (/proc/self/clear_refs <- 5) and reads VmRSS ("base":
     interpreter, Numba/LLVM, the mesh arrays),
  4. times --repeat frames of shadelab.render(scene) and reads VmHWM ("peak").
Memory is real resident pages (/proc/self/status, KiB), so it also counts what Numba's allocator and the
kernels allocate (tracemalloc would miss those); "delta" = peak - base is the frames' working set on top of
the loaded scene.  Without the reset (an LLVM compile during warm-up can peak above any frame) a plain
getrusage(RUSAGE_SELF).ru_maxrss would hide it; the child falls back to that only where clear_refs is
not writable (flagged "maxrss" in the table).  RUSAGE_CHILDREN in the parent is a maximum over all
children so far, so it cannot separate cells; each child reports its own.  "proc MiB" is the child's
whole-life ru_maxrss (imports, compile, mesh, frames).
With --gl the child then also times llvmpipe (moderngl, EGL) on the same scene, after the memory reading.

ns/tri and ns/px are median frame time divided by triangles and by pixels: in the triangle sweep ns/tri
settles to a constant once triangles dominate; in the pixel sweep ns/px does.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _common as C  # noqa: E402


def vm(field: str) -> int:
    """A /proc/self/status memory field in KiB (VmRSS: resident now, VmHWM: peak resident)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise KeyError(field)


def reset_hwm() -> bool:
    """Reset the peak-RSS mark to the current RSS (Linux >= 4.0: write 5 to /proc/self/clear_refs), so
    the peak measured afterwards is the frames' own and not that of imports or a Numba compile."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return vm("VmHWM") <= vm("VmRSS") + 1024
    except (OSError, KeyError):
        return False


def child(a) -> int:
    import numpy as np
    t_imp = time.perf_counter()
    import shadelab
    t_imp = time.perf_counter() - t_imp
    pos = np.load(os.path.join(a.child, "positions.npy"))
    faces = np.load(os.path.join(a.child, "faces.npy"))
    nrm = np.load(os.path.join(a.child, "normals.npy"))
    model = np.eye(4)
    mesh = shadelab.Mesh(pos, faces, nrm)
    # warm-up on a tiny scene: loads/compiles the same kernel specializations, starts the thread pool
    wp, wf, wn = C.geodesic_sphere(4, C.sphere_radius())
    shadelab.render(C.shadelab_scene(wp, wf, wn, model, 32, a.shading))
    if a.warm_only:
        return 0
    try:                      # give freed heap (e.g. from a compile) back, so frames cannot reuse it unseen
        import ctypes
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass
    hwm_reset = reset_hwm()
    base = vm("VmRSS") if hwm_reset else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    scene = C.shadelab_scene(pos, faces, nrm, model, a.size, a.shading, mesh=mesh)
    ts = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        img = shadelab.render(scene)
        ts.append(time.perf_counter() - t)
    peak = vm("VmHWM") if hwm_reset else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    res = dict(times=ts, base_kib=base, peak_kib=peak, import_s=t_imp, hwm_reset=hwm_reset,
               maxrss_kib=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
               coverage=float((img.max(axis=2) > 0).mean()))
    del img
    if a.gl:
        try:
            gl = C.GLBench()
            gl.upload("m", pos, faces, nrm, model)
            fr = gl.setup("m", a.size, a.shading)
            fr()
            res["gl_times"] = [C.timed(fr)[0] for _ in range(max(a.repeat, 3))]
        except Exception as e:  # noqa: BLE001
            res["gl_error"] = f"{type(e).__name__}: {e}"[:200]
    print("RESULT " + json.dumps(res), flush=True)
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="smoke run: small cells, 1 repeat")
    p.add_argument("--big", action="store_true", help="also 4096x4096 with ~4M triangles (slow)")
    p.add_argument("--repeat", type=int, default=None, help="timed frames per cell (default 3; quick 1)")
    p.add_argument("--shading", default="phong", choices=("flat", "gouraud", "phong"))
    p.add_argument("--gl", action="store_true", help="also time llvmpipe on each cell (in the same child)")
    p.add_argument("--tris", default=None, help="triangle sweep, comma-separated nominal sizes (default 10k,100k,1m,4m)")
    p.add_argument("--tri-size", type=int, default=1024, help="image size of the triangle sweep (default 1024)")
    p.add_argument("--pixels", default=None, help="pixel sweep sizes (default 256,512,1024,2048,4096)")
    p.add_argument("--pixel-tris", default="100k", help="mesh of the pixel sweep (default 100k)")
    p.add_argument("--timeout", type=float, default=1800, help="seconds per cell")
    # internal: run one cell
    p.add_argument("--child", help=argparse.SUPPRESS)
    p.add_argument("--size", type=int, help=argparse.SUPPRESS)
    p.add_argument("--warm-only", action="store_true", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child:
        a.repeat = a.repeat or 3
        return child(a)

    import numpy as np
    repeat = a.repeat or (1 if a.quick else 3)
    tris = a.tris.split(",") if a.tris else (["10k", "100k"] if a.quick else ["10k", "100k", "1m", "4m"])
    pixels = ([int(s) for s in a.pixels.split(",")] if a.pixels else
              ([256, 512] if a.quick else [256, 512, 1024, 2048, 4096]))
    tri_size = 512 if a.quick and a.tri_size == 1024 else a.tri_size
    cells = [("triangles", t, tri_size) for t in tris] + [("pixels", a.pixel_tris, s) for s in pixels]
    if a.big:
        cells.append(("big", "4m", 4096))

    print(f"# bm_scaling: shadelab {a.shading} shading, {repeat} timed frames per cell, one fresh process per cell")
    print(f"# {C.env_line()}")
    print("# memory: per child, VmHWM after resetting it (clear_refs) once imports, mesh load and a tiny warm-up "
          "render are done; base = VmRSS then; delta = peak - base; proc = whole-life ru_maxrss")
    with tempfile.TemporaryDirectory(prefix="shadelab-bm-") as tmp:
        mesh_dirs = {}
        for name in sorted({c[1] for c in cells}, key=lambda n: C.SPHERE_FREQ[n]):
            t = time.perf_counter()
            pos, faces, nrm = C.geodesic_sphere(C.SPHERE_FREQ[name], C.sphere_radius())
            d = os.path.join(tmp, name)
            os.makedirs(d)
            np.save(os.path.join(d, "positions.npy"), pos)
            np.save(os.path.join(d, "faces.npy"), faces)
            np.save(os.path.join(d, "normals.npy"), nrm)
            mesh_dirs[name] = (d, len(faces))
            print(f"# sphere-{name}: {len(faces)} triangles, {len(pos)} vertices (generated in "
                  f"{time.perf_counter() - t:.1f} s)")
        # fill the Numba cache once (a compile in a cell's child would be slow and distort its memory)
        t = time.perf_counter()
        subprocess.run([sys.executable, os.path.abspath(__file__), "--child", mesh_dirs[cells[0][1]][0], "--size", "32",
                        "--shading", a.shading, "--warm-only"], capture_output=True, timeout=a.timeout)
        print(f"# warm-up process (Numba cache): {time.perf_counter() - t:.1f} s")
        hdr = (f"{'sweep':<10}{'tris':>9}{'size':>6}{'pixels':>10}{'median ms':>11}{'min ms':>9}{'ns/tri':>8}"
               f"{'ns/px':>7}{'peak MiB':>9}{'base MiB':>9}{'delta MiB':>10}{'B/px':>6}{'B/tri':>6}{'proc MiB':>9}")
        if a.gl:
            hdr += f"{'llvmpipe ms':>12}{'ratio':>7}"
        print()
        print(hdr)
        print("-" * len(hdr))
        for sweep, name, size in cells:
            d, ntri = mesh_dirs[name]
            cmd = [sys.executable, os.path.abspath(__file__), "--child", d, "--size", str(size),
                   "--shading", a.shading, "--repeat", str(repeat)] + (["--gl"] if a.gl else [])
            try:
                r = subprocess.run(cmd, capture_output=True, text=True, timeout=a.timeout)
            except subprocess.TimeoutExpired:
                print(f"{sweep:<10}{ntri:>9}{size:>6}  timed out after {a.timeout:.0f} s", flush=True)
                continue
            line = [ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")]
            if r.returncode != 0 or not line:
                err = (r.stderr.strip().splitlines() or [f"exit status {r.returncode}"])[-1]
                print(f"{sweep:<10}{ntri:>9}{size:>6}  failed: {err[:150]}", flush=True)
                continue
            res = json.loads(line[-1][7:])
            ts = sorted(res["times"])
            med = float(np.median(ts)) * 1e3
            px = size * size
            peak, base = res["peak_kib"] / 1024, res["base_kib"] / 1024
            delta = peak - base
            row = (f"{sweep:<10}{ntri:>9}{size:>6}{px:>10}{med:>11.1f}{ts[0] * 1e3:>9.1f}{med * 1e6 / ntri:>8.0f}"
                   f"{med * 1e6 / px:>7.0f}{peak:>9.0f}{base:>9.0f}{delta:>10.0f}{delta * 2 ** 20 / px:>6.0f}"
                   f"{delta * 2 ** 20 / ntri:>6.0f}{res['maxrss_kib'] / 1024:>9.0f}"
                   + ("" if res.get("hwm_reset") else " maxrss"))
            if a.gl:
                if "gl_times" in res:
                    g = float(np.median(res["gl_times"])) * 1e3
                    row += f"{g:>12.1f}{med / g:>6.1f}x"
                else:
                    row += f"  n/a ({res.get('gl_error', '?')})"
            print(row, flush=True)
    print("(B/px and B/tri: delta divided by pixels and by triangles; in each sweep the one whose variable grows "
          "should settle)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
