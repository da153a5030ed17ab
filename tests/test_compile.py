"""Compiling the kernels (shadelab.compile): one signature per kernel whatever is rendered, the first
render of a machine says that it compiles (and a warm one says nothing), NUMBA_CACHE_DIR is where the
kernels go, and `shadelab compile` builds them all ahead.  Fresh interpreters throughout: a process
that ran other tests may hold other compiled signatures."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import shadelab
from shadelab.compile import KERNELS, RENDER_KERNELS

SRC = Path(shadelab.__file__).resolve().parents[1]

SCENE = """
[image]
width = 20
height = 14
[[lights]]
type = "point"
position = [2, 2, 3]
[[objects]]
primitive = "sphere"
[objects.material]
specular = [0.5, 0.5, 0.5]
shininess = 20
"""

# cli.main(["render", ...]) as `shadelab render` runs it, then where compile.cache_location() points
RENDER = """
import json, sys
from shadelab import cli, compile as C
code = cli.main(["render", sys.argv[1], "-o", sys.argv[2]])
print(json.dumps({"code": code, "cache": C.cache_location()}))
"""

# every shading mode and option, then the signatures each kernel was compiled for
EVERY_MODE = """
import json, sys
import numpy as np
from PIL import Image
import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene, ShadelabError
from shadelab import compile as C, kernels as K
from shadelab.pipeline import render_via_fragments
d = sys.argv[1]
rng = np.random.default_rng(1)
Image.fromarray(rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)).save(d + "/tex.png")
bumps = rng.normal(0, 0.3, (8, 8, 3)) + (0, 0, 1)
bumps /= np.linalg.norm(bumps, axis=-1, keepdims=True)
Image.fromarray(np.floor((bumps + 1) / 2 * 255 + 0.5).astype(np.uint8)).save(d + "/n.png")
lights = (Light(type="point", position=(2, 2, 3), attenuation=(1, 0.1, 0.01)),
          Light(type="spot", position=(-1, 1, 3), direction=(1, -1, -3), spot_cutoff=25, spot_exponent=4),
          Light(type="directional", direction=(0, -1, -1), ambient=(0.1, 0.1, 0.1)))
objs = (Object(primitive="torus", rotate=(60, 10, 0), material=Material(specular=(0.5, 0.5, 0.5), shininess=20)),
        Object(primitive="sphere", translate=(-0.6, 0.3, 0.5), scale=(0.4, 0.4, 0.4),
               material=Material(diffuse_map=d + "/tex.png")),
        Object(primitive="cube", translate=(0.6, -0.3, 0.4), scale=(0.3, 0.3, 0.3),
               material=Material(normal_map=d + "/n.png", specular=(0.4, 0.4, 0.4), shininess=8)))
base = Scene(objects=objs, lights=lights, camera=Camera(eye=(0.3, 0.6, 2.8), near=1.5),
             image=ImageSettings(width=40, height=30))
runs = [dict(shading="flat"), dict(shading="flat", flat_normal="provoking"), dict(shading="gouraud"),
        dict(shading="phong"), dict(shading="phong", space="tangent"), dict(shading="gouraud", space="object"),
        dict(shading="phong", space="world", two_sided=True, cull="front"), dict(shading="gouraud", two_sided=True),
        dict(shading="flat", samples=2, cull="back"), dict(shading="phong", samples=2, lighting="phong",
                                                            viewer="infinite", attenuate_ambient=True)]
for kw in runs:
    assert shadelab.render(base, **kw).max() > 0.2, kw
import dataclasses
ortho = dataclasses.replace(base, camera=Camera(eye=(0, 0, 3), projection="orthographic", height=2.5, near=0.5))
assert shadelab.render(ortho, shading="phong", two_sided=True).max() > 0.2
one = {n: len(getattr(K, n).signatures) for n in C.RENDER_KERNELS}
same = {n: getattr(K, n).signatures == [C.signature(n)] for n in C.RENDER_KERNELS}
for kw in runs[::3]:
    render_via_fragments(base.with_overrides(**kw))
    render_via_fragments(base.with_overrides(**kw), reference=True)
try:
    shadelab.render(base, backend="gl", samples=2)          # the GL backend resolves with kernels.resolve
    gl = True
except ShadelabError:
    gl = False
parts = [n for n in C.plan(C.KERNELS) if n not in C.KERNELS]
print(json.dumps({"render": one, "same": same, "all": {n: len(getattr(K, n).signatures) for n in C.KERNELS},
                  "parts": {n: len(getattr(K, n).signatures) for n in parts},
                  "parts_same": {n: getattr(K, n).signatures == [C.signature(n)] for n in parts}, "gl": gl}))
"""


def run(code: str, *args, cache_dir=None, cwd=None, env=None) -> subprocess.CompletedProcess:
    env = dict(env or os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], cwd=cwd, env=env, capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return r


def cache_files(folder: Path) -> dict[str, int]:
    return {str(f.relative_to(folder)): f.stat().st_mtime_ns for f in folder.rglob("*.nb[ic]")}


def index_names(folder: Path) -> set[str]:
    """The kernels with an index file under folder: {name} of kernels.<name>-<line>.<python>.nbi."""
    return {f.name.split("-")[0].removeprefix("kernels.") for f in folder.rglob("kernels.*.nbi")}


@pytest.mark.slow
def test_every_mode_is_data_not_a_new_compile(tmp_path):
    # after flat (face, provoking), Gouraud, Phong, maps, tangent/object/world space, two-sided
    # lighting, culling, supersampling and the other lighting switches, each render kernel has the
    # one signature ensure_compiled compiled it for (compile.signature); the Fragments path and the
    # GL backend add none either.  Compiled here, in one process from a fresh cache, parts first
    # (compile.plan): each part (compile.PARTS) keeps the one signature compiled from its example,
    # so the callers that compile_all builds after it, in other processes, find it in the cache
    env = dict(os.environ, SHADELAB_THREADS="1")
    r = run(EVERY_MODE, tmp_path, cache_dir=tmp_path / "cache", cwd=tmp_path, env=env)
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["render"] == dict.fromkeys(RENDER_KERNELS, 1), out["render"]
    assert all(out["same"].values()), out["same"]
    assert out["all"] == dict.fromkeys(KERNELS, 1), out["all"]
    assert out["parts"] and set(out["parts"].values()) == {1}, out["parts"]
    assert all(out["parts_same"].values()), out["parts_same"]


def test_the_plan_builds_each_part_before_its_callers():
    from numba.core.registry import CPUDispatcher
    from shadelab import compile as C, kernels as K
    examples = C._examples()
    for names in [KERNELS, RENDER_KERNELS, ("render_tiles",), ("light_points", "shade_fragments")]:
        order = list(C.plan(names))
        assert set(names) <= set(order) and len(order) == len(set(order))
        for name, parts in C.plan(names).items():
            assert parts == C.PARTS.get(name, ())
            assert all(order.index(p) < order.index(name) for p in parts), (name, parts)
            assert isinstance(getattr(K, name), CPUDispatcher) and name in examples
    chain = C._chains(C.plan(KERNELS))             # a part comes before whatever waits for it
    assert all(chain[p] > chain[n] for n, parts in C.plan(KERNELS).items() for p in parts)


@pytest.fixture(scope="module")
def cold_render(tmp_path_factory):
    """`shadelab render` of a tiny scene in a fresh process with a fresh NUMBA_CACHE_DIR: (folder, the
    cache folder, its result, its stderr, the cache files it left)."""
    d = tmp_path_factory.mktemp("cold")
    (d / "s.toml").write_text(SCENE)
    cache = d / "numba cache"                   # (a space in the path, too)
    r = run(RENDER, d / "s.toml", d / "cold.png", cache_dir=cache, cwd=d)
    return d, cache, json.loads(r.stdout.strip().splitlines()[-1]), r.stderr, cache_files(cache)


@pytest.mark.slow
def test_numba_cache_dir_holds_the_kernels(cold_render):
    d, cache, out, _, files = cold_render
    assert out["code"] == 0 and (d / "cold.png").stat().st_size > 0
    assert set(RENDER_KERNELS) <= index_names(cache), index_names(cache)
    assert any(f.endswith(".nbc") for f in files)
    location = Path(out["cache"])
    assert location.resolve().is_relative_to(cache.resolve()), location
    assert list(location.glob("kernels.*.nbi"))


@pytest.mark.slow
def test_the_first_render_says_it_compiles_and_a_warm_one_says_nothing(cold_render):
    d, cache, _, stderr, files = cold_render
    assert "compiling" in stderr, stderr
    r = run(RENDER, d / "s.toml", d / "warm.png", cache_dir=cache, cwd=d)
    assert "compiling" not in r.stderr and r.stderr.strip() == "", r.stderr
    assert cache_files(cache) == files                                  # nothing compiled, nothing written
    assert (d / "warm.png").read_bytes() == (d / "cold.png").read_bytes()


@pytest.mark.slow
def test_shadelab_compile_builds_every_kernel_and_says_where(tmp_path):
    cache = tmp_path / "cache"
    r = run("import sys; from shadelab.cli import main; sys.exit(main(['compile', '-j', '1']))",
            cache_dir=cache, cwd=tmp_path)
    assert set(KERNELS) <= index_names(cache), index_names(cache)
    said = [line for line in r.stdout.splitlines() if "cache: " in line]
    assert said, r.stdout
    location = said[-1].rsplit("cache: ", 1)[1].strip()
    assert Path(location).resolve().is_relative_to(cache.resolve()), said
    assert list(Path(location).glob("kernels.*.nbi"))
    # and a render afterwards compiles nothing
    files = cache_files(cache)
    (tmp_path / "s.toml").write_text(SCENE)
    r = run(RENDER, tmp_path / "s.toml", tmp_path / "o.png", cache_dir=cache, cwd=tmp_path)
    assert "compiling" not in r.stderr and cache_files(cache) == files


def test_a_warm_start_that_turns_out_to_compile_says_so():
    # the cache check (compile.CHECK) found the cache warm, but loading runs past `late` seconds (a
    # cache holding only some kernels): the heartbeat says that kernels compile, then counts; a
    # load that ends in time says nothing
    import io
    import time
    from shadelab import compile as C
    out = io.StringIO()
    with C._heartbeat(out, time.perf_counter(), late=2.0) as beat:
        pass
    assert not beat.spoke and out.getvalue() == ""
    out = io.StringIO()
    with C._heartbeat(out, time.perf_counter(), late=0.05) as beat:
        time.sleep(0.5)
    assert beat.spoke and out.getvalue().splitlines()[0].startswith("shadelab: compiling the CPU kernels")
