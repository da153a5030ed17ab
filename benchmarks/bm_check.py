"""bm_check.py -- how long `shadelab check` takes for a full diagnosis (goal: 256x256 in at most 5 s).

    python benchmarks/bm_check.py [--size 256] [--repeat 3] [--bunny]

In one process, with the kernels loaded once (a warm-up render first, not timed): for each scene, a
fresh shadelab.check.Grader (the reference and its coverage) and the grading of
  - an image made with one mistake (the singles are rendered: every variant that applies),
  - an image made with two mistakes (no single explains it, so the pairs are rendered as well),
each timed from the Grader's creation to the diagnosis (every variant rendered in this process).
Then one fresh `python -m shadelab check` process on the two-mistake image, to its exit (imports
and the kernels' cache load included).  Median and minimum of --repeat runs.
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
sys.path.insert(0, HERE)

import _common as C  # noqa: E402


def scene_for(mesh, size: int):
    positions, faces, normals, model = mesh
    sc = C.shadelab_scene(positions, faces, normals, model, size, "phong")
    # Phong lighting, so that reflect-sign and clamp-after-pow apply too; a light with attenuation
    light = dataclasses.replace(sc.lights[0], attenuation=(1.0, 0.05, 0.01))
    return dataclasses.replace(sc, lights=(light,), render=dataclasses.replace(sc.render, lighting="phong"))


def with_mistakes(scene, *mistakes):
    import shadelab
    from shadelab.conventions import output_transfer, to_png_bytes
    sc = dataclasses.replace(scene, render=dataclasses.replace(scene.render, mistakes=mistakes))
    return to_png_bytes(shadelab.render(sc), output_transfer(sc))


def one(scene, image):
    from shadelab.check import Grader
    t = time.perf_counter()
    g = Grader(scene)
    r = g.grade(image)
    return time.perf_counter() - t, len(g._images) + 1, r   # + the coverage render


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bunny", action="store_true", help="also the Stanford bunny (69k triangles)")
    a = ap.parse_args(argv)
    print(C.env_line())
    scenes = [("sphere 10k", C.sphere_mesh("10k")), ("sphere 100k", C.sphere_mesh("100k"))]
    if a.bunny and os.path.exists(C.BUNNY):
        scenes.append(("bunny 69k", C.bunny_mesh()))
    import shadelab
    first = scene_for(scenes[0][1], a.size)
    t = time.perf_counter()
    shadelab.render(first)
    print(f"warm-up render (kernels loaded): {time.perf_counter() - t:.2f} s, not counted")
    print(f"\n{'scene':<12} {'size':>9} {'image made with':<34} {'renders':>7} {'median s':>9} {'min s':>7}  diagnosis")
    keep = None
    for name, mesh in scenes:
        sc = scene_for(mesh, a.size)
        for made in (("reflect-sign",), ("reflect-sign", "no-attenuation")):
            img = with_mistakes(sc, *made)
            runs = [one(sc, img) for _ in range(a.repeat)]
            ts = [r[0] for r in runs]
            best = runs[0][2].diagnosis[0].name if runs[0][2].diagnosis else "-"
            print(f"{name:<12} {a.size:>4}x{a.size:<4} {' + '.join(made):<34} {runs[0][1]:>7} "
                  f"{statistics.median(ts):>9.2f} {min(ts):>7.2f}  {best}")
            if len(made) == 2 and keep is None:
                keep = (sc, img)
    # a fresh process, as a user runs it
    from shadelab.io.images import write_png
    with tempfile.TemporaryDirectory() as d:
        sc, img = keep
        png = os.path.join(d, "two.png")
        write_png(png, img)
        toml = os.path.join(d, "scene.toml")
        mesh_path = os.path.join(d, "sphere.ply")
        import trimesh
        pos, faces, normals, _ = scenes[0][1]
        trimesh.Trimesh(pos, faces, vertex_normals=normals, process=False).export(mesh_path)
        write_scene(toml, sc, "sphere.ply")
        env = dict(os.environ, PYTHONPATH=os.path.join(HERE, "..", "src"))
        ts = []
        for _ in range(a.repeat):
            t = time.perf_counter()
            p = subprocess.run([sys.executable, "-m", "shadelab", "check", png, toml], capture_output=True, text=True,
                               env=env)
            ts.append(time.perf_counter() - t)
        last = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else p.stderr.strip()
        print(f"\nfresh process `python -m shadelab check` (sphere 10k, two mistakes): median "
              f"{statistics.median(ts):.2f} s, min {min(ts):.2f} s; exit {p.returncode}; {last}")
    return 0


def write_scene(path, sc, mesh_name):
    li, m, cam, im = sc.lights[0], sc.objects[0].material, sc.camera, sc.image

    def v(x):
        return "[" + ", ".join(repr(float(c)) for c in x) + "]"
    text = f"""[image]
width = {im.width}
height = {im.height}
[render]
shading = "{sc.render.shading}"
lighting = "{sc.render.lighting}"
[camera]
eye = {v(cam.eye)}
target = {v(cam.target)}
up = {v(cam.up)}
fov_y = {cam.fov_y}
near = {cam.near}
far = {cam.far}
[[lights]]
type = "point"
position = {v(li.position)}
ambient = {v(li.ambient)}
diffuse = {v(li.diffuse)}
specular = {v(li.specular)}
attenuation = {v(li.attenuation)}
[[objects]]
mesh = "{mesh_name}"
[objects.material]
ambient = {v(m.ambient)}
diffuse = {v(m.diffuse)}
specular = {v(m.specular)}
shininess = {m.shininess}
"""
    with open(path, "w") as f:
        f.write(text)


if __name__ == "__main__":
    sys.exit(main())
