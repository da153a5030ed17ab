#!/usr/bin/env python
"""What the teaching outputs cost (issue goals, 2 cores, warm cache):

    python benchmarks/bm_teaching.py [--repeat 7] [-n 5] [--only cpu|gl]

1. per-term images: shadelab.render(scene, aovs=[every colour term]) against the plain
   shadelab.render(scene) of the same 512x512 Phong frame, alternating, medians and the ratio
   (goal: at most 2x); on the 10k-triangle sphere of _common.py (one light), the Stanford bunny
   (one light) and the same sphere under four lights; then the same three cells with
   backend="gl" (skipped, with the reason, when no OpenGL context can be made);
2. the probe: a fresh `python -m shadelab probe SCENE --pixel 256,256 --json` process to its
   exit, median and minimum of n (goal: at most 0.5 s), with a fresh `python -c pass` as the
   anchor measured in the same run.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.normpath(os.path.join(HERE, "..", "src"))
sys.path.insert(0, SRC)
sys.path.insert(0, HERE)
import _common as C  # noqa: E402


def cells():
    """[(label, scene)]: the three 512x512 Phong cells."""
    from shadelab import Light
    pos, faces, nrm, model = C.sphere_mesh("10k")
    sphere = C.shadelab_scene(pos, faces, nrm, model, 512, "phong")
    cells = [("sphere-10k, 1 light", sphere)]
    if os.path.exists(C.BUNNY):
        bp, bf, bn, bm = C.bunny_mesh()
        cells.append(("bunny, 1 light", C.shadelab_scene(bp, bf, bn, bm, 512, "phong")))
    four = tuple(Light(type="point", position=(x, y, 3.0), diffuse=(0.4, 0.4, 0.4), specular=(0.5, 0.5, 0.5))
                 for x, y in ((2, 2), (-2, 2), (2, -2), (-2, -2)))
    cells.append(("sphere-10k, 4 lights", dataclasses.replace(sphere, lights=four)))
    return cells


def frames(args, backend="cpu"):
    """Plain frame against all colour terms, alternating, medians and the ratio, on `backend`."""
    import shadelab
    from shadelab.terms import COLOR_TERMS
    if backend == "gl":
        from shadelab.errors import ShadelabError
        from shadelab.gl.backend import get_context
        try:
            ctx, _ = get_context()
        except ShadelabError as e:
            print(f"\nGL rows skipped: {e}")
            return
        print(f"\nbackend gl: {ctx.info.get('GL_RENDERER')}")
    print(f"{'scene':<24}{'plain ms':>10}{'all AOVs ms':>13}{'ratio':>8}   (goal: ratio <= 2)")
    for label, sc in cells():
        names = list(COLOR_TERMS) + [f"light{i}" for i in range(len(sc.lights))]
        shadelab.render(sc, backend=backend), shadelab.render(sc, backend=backend, aovs=names)
        plain, aov = [], []
        for _ in range(args.repeat):
            t = time.perf_counter()
            shadelab.render(sc, backend=backend)
            plain.append(time.perf_counter() - t)
            t = time.perf_counter()
            shadelab.render(sc, backend=backend, aovs=names)
            aov.append(time.perf_counter() - t)
        p, a = statistics.median(plain) * 1e3, statistics.median(aov) * 1e3
        print(f"{label:<24}{p:>10.1f}{a:>13.1f}{a / p:>8.2f}")


def fresh(cmd, n, env):
    ts = []
    for _ in range(n):
        t = time.perf_counter()
        subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), min(ts)


def probe(args):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    with tempfile.TemporaryDirectory() as tmp:
        scene = os.path.join(tmp, "probe.toml")
        with open(scene, "w") as f:
            f.write('[[lights]]\ntype = "point"\nposition = [2, 2, 3]\n[[objects]]\nprimitive = "sphere"\n'
                    '[objects.material]\nspecular = [0.5, 0.5, 0.5]\nshininess = 32\n')
        cmd = [sys.executable, "-m", "shadelab", "probe", scene, "--pixel", "256,256", "--json"]
        subprocess.run(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)  # warm
        anchor = fresh([sys.executable, "-c", "pass"], args.n, env)
        med, low = fresh(cmd, args.n, env)
    print(f"\n{'fresh process':<40}{'median s':>10}{'min s':>8}")
    print(f"{'python -c pass (anchor)':<40}{anchor[0]:>10.3f}{anchor[1]:>8.3f}")
    print(f"{'shadelab probe --json (goal <= 0.5 s)':<40}{med:>10.3f}{low:>8.3f}   {med / anchor[0]:.1f}x the anchor")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=7, help="frames per cell and kind (default 7)")
    ap.add_argument("-n", type=int, default=5, help="fresh processes per command (default 5)")
    ap.add_argument("--only", choices=("cpu", "gl"), help="only the frames of one backend (no probe)")
    args = ap.parse_args(argv)
    print(f"# {C.source_state()}; {C.cpu_line()}; load average {os.getloadavg()[0]:.2f}")
    if args.only != "gl":
        frames(args)
    if args.only != "cpu":
        frames(args, "gl")
    if args.only is None:
        probe(args)


if __name__ == "__main__":
    main()
