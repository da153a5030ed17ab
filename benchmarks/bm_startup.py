#!/usr/bin/env python
"""Time to first image of a fresh process: `shadelab render scene.toml` versus a small moderngl+llvmpipe script.

    python benchmarks/bm_startup.py               # 100k-triangle sphere, 512x512, phong, median of 7
    python benchmarks/bm_startup.py -n 11 --shading gouraud --tris 1m

The goal (the start-up issue): a fresh `shadelab render` of a 100k-triangle mesh at 512x512, with
the kernels in Numba's cache, in at most GOAL seconds on the 2-core machine; the summary also
gives the ratio to the moderngl+llvmpipe script.

In a temporary folder: the mesh as a binary PLY with vertex normals, a .toml scene naming it (the same
camera, point light and material as bm_llvmpipe.py), and gl_first_image.py, a self-contained script that
loads the same PLY with trimesh, creates an EGL context, compiles the same GLSL program, draws, reads back
and writes a PNG.  Both are run once untimed first (warm Numba cache, warm page cache; with a cold
cache that first shadelab run compiles the kernels, 20-40 s), then alternately N times each; each run's wall time is measured around subprocess.run.  Both write a PNG, and the two
PNGs are compared (mean |diff| in 8-bit levels) so they did the same work.
The shadelab command is the real console-script entry point next to the interpreter (not a pyenv shim);
it runs this checkout's src/ (put first on the children's PYTHONPATH; --src picks another tree) with
Numba's cache wherever that tree's kernels keep it (NUMBA_CACHE_DIR, if set, is passed on).
Then startup_breakdown.py times the phases of a few more fresh processes (imports, each kernel's
cache load, the frame, the PNG, exit).
"""
from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _common as C  # noqa: E402
import startup_breakdown  # noqa: E402

SRC = os.path.normpath(os.path.join(HERE, "..", "src"))
GOAL = 1.0   # seconds: a fresh shadelab render of 100k triangles at 512x512, warm cache

GL_SCRIPT = r'''
import sys
import numpy as np
import moderngl
from PIL import Image

mesh_path, out_path, size, shading, loader = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4], sys.argv[5]
if loader == "trimesh":                      # the loader shadelab itself uses for PLY
    import trimesh
    tm = trimesh.load(mesh_path, process=False, force="mesh")
    pos = np.asarray(tm.vertices, np.float32)
    nrm = np.asarray(tm.vertex_normals, np.float32)
    faces = np.asarray(tm.faces, np.uint32)
else:                                        # lean: numpy reads this script's own binary PLY layout
    with open(mesh_path, "rb") as fh:
        head = b""
        while not head.endswith(b"end_header\n"):
            head += fh.readline()
        words = head.split()
        nv = int(words[words.index(b"vertex") + 1])
        nf = int(words[words.index(b"face") + 1])
        v = np.fromfile(fh, "<f4", nv * 6).reshape(nv, 6)
        f = np.fromfile(fh, np.dtype([("n", "u1"), ("i", "<i4", (3,))]), nf)
    pos, nrm = np.ascontiguousarray(v[:, :3]), np.ascontiguousarray(v[:, 3:])
    faces = np.ascontiguousarray(f["i"], np.uint32)

LIGHT_SRC = {light!r}
VS, GS, FS = {vs!r}, {gs!r}, {fs!r}
def src(stage):
    return "#version 330 core\n#define " + shading.upper() + "\n" + LIGHT_SRC + stage

ctx = moderngl.create_standalone_context(backend="egl", require=330)
kw = dict(vertex_shader=src(VS), fragment_shader=src(FS))
if shading == "flat":
    kw["geometry_shader"] = src(GS)
prog = ctx.program(**kw)
mvp, model, nmat = np.array({mvp!r}), np.array({model!r}), np.array({nmat!r})
uni = dict(mvp=mvp.T, model=model.T, nmat=nmat.T, eye_pos={eye!r}, light_pos={lpos!r}, La={La!r}, Ld={Ld!r},
           Ls={Ls!r}, ka={ka!r}, kd={kd!r}, ks={ks!r}, ke=(0.0, 0.0, 0.0))
for k, v in uni.items():
    if k in prog:
        prog[k].write(np.ascontiguousarray(v, np.float32).tobytes())
if "shininess" in prog:
    prog["shininess"].value = {shin!r}
content = [(ctx.buffer(pos.tobytes()), "3f", "in_pos")]
if "in_nrm" in prog:
    content.append((ctx.buffer(nrm.tobytes()), "3f", "in_nrm"))
vao = ctx.vertex_array(prog, content, index_buffer=ctx.buffer(faces.tobytes()), index_element_size=4)
fbo = ctx.simple_framebuffer((size, size), components=4, dtype="f1")
fbo.use()
ctx.enable(moderngl.DEPTH_TEST)
fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
vao.render(moderngl.TRIANGLES)
ctx.finish()
img = np.frombuffer(fbo.read(components=3), np.uint8).reshape(size, size, 3)[::-1]
Image.fromarray(img).save(out_path)
'''


def write_ply(path, pos, faces, nrm):
    import numpy as np
    v = np.empty(len(pos), [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")])
    v["x"], v["y"], v["z"] = pos.T
    v["nx"], v["ny"], v["nz"] = nrm.T
    f = np.empty(len(faces), [("n", "u1"), ("i", "<i4", (3,))])
    f["n"], f["i"] = 3, faces
    with open(path, "wb") as fh:
        fh.write((f"ply\nformat binary_little_endian 1.0\nelement vertex {len(pos)}\n"
                  "property float x\nproperty float y\nproperty float z\n"
                  "property float nx\nproperty float ny\nproperty float nz\n"
                  f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n").encode())
        fh.write(v.tobytes())
        fh.write(f.tobytes())


def write_toml(path, mesh_name, size, shading):
    def v(x):
        return "[" + ", ".join(repr(float(t)) for t in x) + "]"
    cam, li, m = C.CAMERA, C.LIGHT, C.MATERIAL
    text = f"""[image]
width = {size}
height = {size}

[render]
shading = "{shading}"
lighting = "blinn-phong"
viewer = "local"

[camera]
eye = {v(cam['eye'])}
target = {v(cam['target'])}
up = {v(cam['up'])}
fov_y = {cam['fov_y']}
near = {cam['near']}
far = {cam['far']}

[[lights]]
type = "point"
position = {v(li['position'])}
ambient = {v(li['ambient'])}
diffuse = {v(li['diffuse'])}
specular = {v(li['specular'])}

[[objects]]
mesh = "{mesh_name}"

[objects.material]
ambient = {v(m['ambient'])}
diffuse = {v(m['diffuse'])}
specular = {v(m['specular'])}
shininess = {m['shininess']}
"""
    with open(path, "w") as fh:
        fh.write(text)


def gl_script_text():
    import numpy as np
    model = np.eye(4)
    mvp = C.perspective(C.CAMERA["fov_y"], 1.0, C.CAMERA["near"], C.CAMERA["far"]) @ \
        C.look_at(C.CAMERA["eye"], C.CAMERA["target"], C.CAMERA["up"]) @ model
    lst = lambda a: [[float(x) for x in r] for r in a]  # noqa: E731
    return GL_SCRIPT.format(light=C.GLSL_LIGHT, vs=C.GLSL_VS, gs=C.GLSL_GS, fs=C.GLSL_FS, mvp=lst(mvp),
                            model=lst(model), nmat=lst(np.eye(3)), eye=C.CAMERA["eye"], lpos=C.LIGHT["position"],
                            La=C.LIGHT["ambient"], Ld=C.LIGHT["diffuse"], Ls=C.LIGHT["specular"],
                            ka=C.MATERIAL["ambient"], kd=C.MATERIAL["diffuse"], ks=C.MATERIAL["specular"],
                            shin=float(C.MATERIAL["shininess"]))


def shadelab_command():
    exe = os.path.join(os.path.dirname(sys.executable), "shadelab")
    if os.path.exists(exe):
        return [exe]
    found = shutil.which("shadelab")
    return [found] if found else [sys.executable, "-m", "shadelab"]


def run_timed(cmd, cwd):
    t = time.perf_counter()
    r = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    dt = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"command failed ({r.returncode}): {' '.join(cmd)}\n{r.stderr.strip()[-2000:]}")
    return dt


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("-n", "--runs", type=int, default=7, help="timed runs of each (default 7)")
    p.add_argument("--tris", default="100k", choices=tuple(C.SPHERE_FREQ), help="sphere size (default 100k)")
    p.add_argument("--size", type=int, default=512)
    p.add_argument("--shading", default="phong", choices=("flat", "gouraud", "phong"))
    p.add_argument("--keep", action="store_true", help="keep the temporary folder and print its path")
    p.add_argument("--src", default=SRC if os.path.isdir(os.path.join(SRC, "shadelab")) else None,
                   help="a source tree for the children's PYTHONPATH (default: this checkout's src/; "
                        "'' for the installed shadelab)")
    p.add_argument("--breakdown-runs", type=int, default=5, help="fresh processes for the breakdown (default 5)")
    a = p.parse_args(argv)
    if a.src:
        os.environ["PYTHONPATH"] = os.pathsep.join([os.path.abspath(a.src)] + [
            x for x in os.environ.get("PYTHONPATH", "").split(os.pathsep) if x])
    # children may write .pyc files, as every installed package has them (pip byte-compiles at
    # install); with PYTHONDONTWRITEBYTECODE set, a source tree's modules are recompiled from
    # source in every process (~50 ms for shadelab's), which no installed shadelab pays
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    which = subprocess.run([sys.executable, "-c", "import shadelab; print(shadelab.__file__)"],
                           capture_output=True, text=True).stdout.strip()

    import numpy as np
    from PIL import Image

    tmp = tempfile.mkdtemp(prefix="shadelab-startup-")
    try:
        pos, faces, nrm, _ = C.sphere_mesh(a.tris)
        write_ply(os.path.join(tmp, "sphere.ply"), pos, faces, nrm)
        write_toml(os.path.join(tmp, "scene.toml"), "sphere.ply", a.size, a.shading)
        with open(os.path.join(tmp, "gl_first_image.py"), "w") as fh:
            fh.write(gl_script_text())
        sl_cmd = shadelab_command() + ["render", "scene.toml", "-o", "shadelab.png"]
        gl_cmd = [sys.executable, "gl_first_image.py", "sphere.ply", "gl.png", str(a.size), a.shading, "numpy"]
        gl_cmd_tm = [sys.executable, "gl_first_image.py", "sphere.ply", "gl_tm.png", str(a.size), a.shading, "trimesh"]
        base_cmds = {"python -c pass": [sys.executable, "-c", "pass"],
                     "python -c 'import shadelab'": [sys.executable, "-c", "import shadelab"],
                     "python -c 'import moderngl, trimesh'": [sys.executable, "-c", "import moderngl, trimesh"]}

        print(f"# bm_startup: fresh process to first image; sphere {len(faces)} triangles "
              f"({os.path.getsize(os.path.join(tmp, 'sphere.ply')) / 2 ** 20:.1f} MiB binary PLY with normals), "
              f"{a.size}x{a.size}, {a.shading}; median of {a.runs} runs (alternating), after one untimed run each")
        print(f"# {C.env_line()}")
        print(f"# in {tmp}:")
        print(f"#   shadelab: {' '.join(sl_cmd)}   (imports {which})")
        print(f"#   llvmpipe: {' '.join(gl_cmd)}")
        print(f"#   llvmpipe (trimesh loader): {' '.join(gl_cmd_tm)}")
        # warm: Numba cache (the first shadelab run compiles the kernels if it is cold), page cache,
        # Mesa's shader cache if any
        warm = run_timed(sl_cmd, tmp)
        if warm > 5:
            print(f"# the untimed first shadelab run took {warm:.0f} s: it compiled the kernels")
        for c in [gl_cmd, gl_cmd_tm] + list(base_cmds.values()):
            run_timed(c, tmp)
        GL, GLT = "moderngl+llvmpipe (numpy PLY)", "moderngl+llvmpipe (trimesh PLY)"
        times = {"shadelab render": [], GL: [], GLT: []}
        times.update({k: [] for k in base_cmds})
        for r in range(a.runs):
            order = [("shadelab render", sl_cmd), (GL, gl_cmd), (GLT, gl_cmd_tm)]
            if r % 2:
                order.reverse()
            for k, c in order + list(base_cmds.items()):
                times[k].append(run_timed(c, tmp))

        # where a fresh shadelab process spends its time (hooked in-process clocks; start and exit from
        # the parent's wall clock)
        parts = loads = None
        if a.breakdown_runs > 0:
            try:
                parts, loads = startup_breakdown.run(["render", "scene.toml", "-o", "breakdown.png"],
                                                     a.breakdown_runs, cwd=tmp)
            except SystemExit as e:
                print(f"# breakdown failed: {str(e)[:300]}")
        a8 = np.asarray(Image.open(os.path.join(tmp, "shadelab.png")).convert("RGB")).astype(np.int16)
        b8 = np.asarray(Image.open(os.path.join(tmp, "gl.png")).convert("RGB")).astype(np.int16)
        print()
        hdr = f"{'process':<38}{'median s':>10}{'min s':>8}{'max s':>8}"
        print(hdr)
        print("-" * len(hdr))
        for k, ts in times.items():
            print(f"{k:<38}{statistics.median(ts):>10.3f}{min(ts):>8.3f}{max(ts):>8.3f}")
        if parts:
            print()
            print(f"fresh shadelab process, breakdown ({len(parts)} more runs; startup_breakdown.py):")
            print(startup_breakdown.table(parts, loads))
        sl, gl, glt = (statistics.median(times[k]) for k in ("shadelab render", GL, GLT))
        sl_min, gl_min = min(times["shadelab render"]), min(times[GL])
        goal = f"goal <= {GOAL:.1f} s: {'met' if sl <= GOAL else 'NOT met'}"
        if (a.tris, a.size) != ("100k", 512):
            goal += " (the goal is for --tris 100k --size 512)"
        print()
        print(f"SUMMARY: time to first image, shadelab render {sl:.3f} s (min {sl_min:.3f}; {goal}); "
              f"shadelab / moderngl+llvmpipe = {sl:.3f} / {gl:.3f} = {sl / gl:.2f}x (numpy PLY reader; minima "
              f"{sl_min / gl_min:.2f}x), {sl:.3f} / {glt:.3f} = {sl / glt:.2f}x (trimesh loader); "
              f"images: mean |diff| {np.abs(a8 - b8).mean():.3f} levels (max {np.abs(a8 - b8).max()})")
    finally:
        if a.keep:
            print(f"# kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
