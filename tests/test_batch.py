"""shadelab batch (../shared/spec/batch.md): job order and names, bad sweeps, and the output folder
being the same bytes whatever the workers, a killed worker, or a killed client and --resume."""
from __future__ import annotations

import json
import multiprocessing
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest

from shadelab import batch
from shadelab.cli import main

QUAD = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nf 1 2 3\nf 1 3 4\n"
TET = "v 0 1 0\nv -1 -1 1\nv 1 -1 1\nv 0 -1 -1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n"
SCENE = """
[image]
width = 64
height = 64
samples = {samples}
[camera]
eye = [0, 0.5, 4]
[[lights]]
type = "point"
position = [2, 2, 3]
[[objects]]
mesh = "meshes/a_quad.obj"
[objects.material]
specular = [1, 1, 1]
shininess = 16
"""
#: 2 meshes x 2 shadings x 3 views = 12 jobs of 64x64 pixels, 16 x 16 samples each (tens of ms a job)
SWEEP = """
base = "scene.toml"
name = "{mesh}-{shading}-{orbit:03.0f}"
[axes]
"objects.0.mesh" = { glob = "meshes/*.obj" }
"render.shading" = ["flat", "phong"]
"camera.orbit" = { frames = 3 }
"""


def make_sweep(folder, sweep=SWEEP, samples=16, meshes=None) -> str:
    """A sweep file and its scene and meshes in `folder`; returns the sweep file's path."""
    os.makedirs(os.path.join(folder, "meshes"), exist_ok=True)
    for name, text in (meshes or {"a_quad.obj": QUAD, "b_tet.obj": TET}).items():
        with open(os.path.join(folder, "meshes", name), "w") as f:
            f.write(text)
    with open(os.path.join(folder, "scene.toml"), "w") as f:
        f.write(SCENE.format(samples=samples))
    path = os.path.join(folder, "sweep.toml")
    with open(path, "w") as f:
        f.write(sweep)
    return path


def files(folder) -> dict[str, bytes]:
    """Every file of a folder by name, with its bytes."""
    out = {}
    for name in sorted(os.listdir(folder)):
        with open(os.path.join(folder, name), "rb") as f:
            out[name] = f.read()
    return out


def done_jobs(folder) -> dict[str, tuple[int, int]]:
    """The finished jobs of an output folder (a sidecar whose key is the manifest-to-be's): name ->
    the mtimes (ns) of NAME.png and NAME.json."""
    out = {}
    for name in os.listdir(folder):
        if name.endswith(".json") and name != "manifest.json" and not name.startswith("."):
            stem = name[:-5]
            out[stem] = (os.stat(os.path.join(folder, stem + ".png")).st_mtime_ns,
                         os.stat(os.path.join(folder, name)).st_mtime_ns)
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The sweep rendered in this process (a one-thread executor): (sweep file, output folder)."""
    root = tmp_path_factory.mktemp("batch")
    sweep = make_sweep(root / "in")
    out = root / "reference"
    with ThreadPoolExecutor(1) as ex:
        m = batch.run(sweep, str(out), executor=ex, parallelism=1)
    assert m["done"] == 12 and m["failed"] == 0
    return sweep, out


# ------------------------------------------------------------------------------------- the sweep

def test_axes_in_file_order_last_fastest_and_names(tmp_path):
    sweep = make_sweep(tmp_path)
    jobs = batch.expand(sweep)
    assert [j.index for j in jobs] == list(range(12))
    assert [j.name for j in jobs][:7] == ["a_quad-flat-000", "a_quad-flat-120", "a_quad-flat-240",
                                          "a_quad-phong-000", "a_quad-phong-120", "a_quad-phong-240",
                                          "b_tet-flat-000"]
    assert jobs[4].values == {"objects.0.mesh": "meshes/a_quad.obj", "render.shading": "phong", "camera.orbit": 120.0}
    assert jobs[4].scene["render"]["shading"] == "phong"
    assert jobs[7].scene["objects"][0]["mesh"] == str(tmp_path / "meshes" / "b_tet.obj")
    # the orbit turns the eye about the target around up: its height stays, its distance too
    eye0, eye1 = jobs[0].scene["camera"]["eye"], jobs[1].scene["camera"]["eye"]
    assert eye1[1] == pytest.approx(0.5) and eye1[0] ** 2 + eye1[2] ** 2 == pytest.approx(16.0)
    assert eye1[0] == pytest.approx(4 * 0.8660254037844386) and eye0 == [0.0, 0.5, 4.0]
    assert len({j.key for j in jobs}) == 12


def test_default_name_no_axes_and_light_sets(tmp_path):
    make_sweep(tmp_path)
    (tmp_path / "one.toml").write_text('base = "scene.toml"\n')
    (job,) = batch.expand(str(tmp_path / "one.toml"))
    assert (job.index, job.name, job.values) == (0, "0000", {})
    (tmp_path / "lights.toml").write_text(
        'base = "scene.toml"\nname = "{lights}_{shininess:05.1f}_{index}"\n[axes]\n'
        'lights = {sets = [[{type = "point", position = [0, 0, 5]}], '
        '[{type = "directional", direction = [0, 0, -1]}, {type = "point", position = [1, 1, 1]}]], '
        'names = ["key", "pair"]}\n"objects.*.material.shininess" = [8, 32.5]\n')
    jobs = batch.expand(str(tmp_path / "lights.toml"))
    assert [j.name for j in jobs] == ["key_008.0_0", "key_032.5_1", "pair_008.0_2", "pair_032.5_3"]
    assert [len(j.scene["lights"]) for j in jobs] == [1, 1, 2, 2]
    assert jobs[2].scene["lights"][0]["type"] == "directional"


def test_key_follows_mesh_content_not_its_path(tmp_path):
    sweep = make_sweep(tmp_path)
    before = [j.key for j in batch.expand(sweep)]
    assert before != [j.key for j in batch.expand(sweep, backend="gl")]
    os.rename(tmp_path / "meshes" / "a_quad.obj", tmp_path / "meshes" / "c_quad.obj")
    (tmp_path / "scene.toml").write_text(SCENE.format(samples=16).replace("a_quad", "c_quad"))
    after = [j.key for j in batch.expand(sweep)]
    assert after[6:] == before[:6] and after[:6] == before[6:]     # the files sort the other way now
    (tmp_path / "meshes" / "b_tet.obj").write_text(TET + "f 1 3 2\n")
    assert [j.key for j in batch.expand(sweep)][:6] != after[:6]


@pytest.mark.parametrize("body, field, what", [
    ('"render.shading" = ["flat", "glossy"]', 'axes.render.shading', "value 'glossy'"),
    ('"objects.0.material.shininess" = [8, -1]', 'axes.objects.0.material.shininess', "value -1"),
    ('"objects.0.mesh" = { glob = "nothing/*.obj" }', 'axes.objects.0.mesh', "matches no files"),
    ('"objects.0.mesh" = ["meshes/a_quad.obj", "meshes/missing.obj"]', 'axes.objects.0.mesh', "no such file"),
    ('"camera.orbit" = { frames = 0 }', 'axes.camera.orbit', "frames"),
    ('"render.shading" = "flat"', 'axes.render.shading', "expected a list"),
])
def test_bad_value_is_one_line_naming_file_axis_value(tmp_path, capsys, body, field, what):
    sweep = make_sweep(tmp_path, sweep=f'base = "scene.toml"\nname = "{{index}}"\n[axes]\n{body}\n')
    assert main(["batch", sweep, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"shadelab: error: {sweep}: {field}: ") and what in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("body, what", [
    ('name = "{shading}"\n[axes]\n"render.shading" = ["flat", "phong"]\n"render.viewer" = ["local", "infinite"]',
     "are both named 'flat'"),
    ('name = "{colour}"\n[axes]\n"render.shading" = ["flat"]', "unknown field {colour}"),
    ('name = "{shading:d}"\n[axes]\n"render.shading" = ["flat"]', "ValueError"),
    ('name = "a/{index}"', "plain file name"),
    ('nmae = "{index}"', "did you mean 'name'?"),
])
def test_bad_template_or_key(tmp_path, capsys, body, what):
    sweep = make_sweep(tmp_path, sweep=f'base = "scene.toml"\n{body}\n')
    assert main(["batch", sweep, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"shadelab: error: {sweep}: ") and what in err, err


def test_bad_base(tmp_path, capsys):
    (tmp_path / "s.toml").write_text('base = "nope.toml"\n')
    assert main(["batch", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "s.toml: base: no such file" in capsys.readouterr().err
    (tmp_path / "s.toml").write_text('[base.render]\nshading = "wavy"\n')
    assert main(["batch", str(tmp_path / "s.toml"), "--out", str(tmp_path / "o")]) == 2
    assert "s.toml: base.render.shading: must be one of" in capsys.readouterr().err


# ---------------------------------------------------------------------------------- the output

def test_png_is_shadelab_render_of_the_sidecar_scene(reference, tmp_path):
    _, out = reference
    side = json.loads((out / "b_tet-phong-120.json").read_text())
    assert set(side) == {"index", "key", "values", "scene"} and side["index"] == 10
    (tmp_path / "job.json").write_text(json.dumps(side["scene"]))
    assert main(["render", str(tmp_path / "job.json"), "-o", str(tmp_path / "job.png")]) == 0
    assert (tmp_path / "job.png").read_bytes() == (out / "b_tet-phong-120.png").read_bytes()
    manifest = json.loads((out / "manifest.json").read_text())
    assert [(j["name"], j["status"]) for j in manifest["jobs"]][:2] == [("a_quad-flat-000", "done"),
                                                                        ("a_quad-flat-120", "done")]
    assert manifest["jobs"][10]["key"] == side["key"]


@pytest.mark.parametrize("workers", [1, 2])
def test_local_workers_give_the_same_bytes(reference, tmp_path, capsys, workers):
    sweep, ref = reference
    assert main(["batch", sweep, "--out", str(tmp_path), "--workers", str(workers)]) == 0
    assert files(tmp_path) == files(ref)
    assert "12 jobs: 12 done (12 rendered now, 0 finished before), 0 failed" in capsys.readouterr().out


def test_killed_worker_loses_and_duplicates_nothing(reference, tmp_path):
    sweep, ref = reference
    outcome = {}
    t = threading.Thread(target=lambda: outcome.update(m=batch.run(sweep, str(tmp_path), workers=2)))
    t.start()
    victim, left = None, 0
    deadline = time.monotonic() + 60
    while victim is None and t.is_alive() and time.monotonic() < deadline:
        if done_jobs(tmp_path):
            children = multiprocessing.active_children()
            if children:
                victim, left = children[0].pid, 12 - len(done_jobs(tmp_path))
                os.kill(victim, signal.SIGKILL)
        time.sleep(0.005)
    t.join(60)
    assert victim is not None and left > 0, "the run ended before a worker could be killed"
    assert len(done_jobs(tmp_path)) == 12 and outcome["m"]["failed"] == 0
    assert files(tmp_path) == files(ref)            # no temporary file left, every job once, same bytes


def test_resume_after_killed_client_renders_only_the_rest(reference, tmp_path):
    sweep, ref = reference
    client = subprocess.Popen([sys.executable, "-m", "shadelab", "batch", sweep, "--out", str(tmp_path),
                               "--workers", "2"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while not done_jobs(tmp_path) and client.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    client.kill()
    client.wait()
    time.sleep(1.0)           # its workers see their client gone and exit (worker.PARENT_POLL)
    before = done_jobs(tmp_path)
    assert 0 < len(before) < 12, "the client finished before it could be killed"
    m = batch.run(sweep, str(tmp_path), workers=2, resume=True)
    assert (m.skipped, m.rendered, m["failed"]) == (len(before), 12 - len(before), 0)
    after = done_jobs(tmp_path)
    assert {k: after[k] for k in before} == before          # finished files untouched (mtimes)
    assert files(tmp_path) == files(ref)
    assert batch.run(sweep, str(tmp_path), resume=True).rendered == 0


def test_a_bad_job_is_reported_and_the_rest_finish(tmp_path, capsys):
    sweep = make_sweep(tmp_path, samples=1, meshes={"a_quad.obj": QUAD, "b_broken.obj": "v 0 0 0\nf 1 2 3\n",
                                                    "c_tet.obj": TET})
    out = tmp_path / "out"
    assert main(["batch", sweep, "--out", str(out), "--workers", "2", "--retries", "1"]) == 1
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 6 and all(s.startswith("shadelab: error: job b_broken-") for s in lines), cap.err
    assert "b_broken.obj" in lines[0] and "18 jobs: 12 done" in cap.out and "6 failed" in cap.out
    manifest = json.loads((out / "manifest.json").read_text())
    failed = [j for j in manifest["jobs"] if j["status"] == "failed"]
    assert [j["index"] for j in failed] == list(range(6, 12)) and manifest["done"] == 12
    assert all("b_broken.obj" in j["error"] and "\n" not in j["error"] for j in failed)
    assert not list(out.glob("b_broken-*")) and len(list(out.glob("c_tet-*.png"))) == 6


def test_per_term_images_as_shadelab_render_writes_them(tmp_path):
    sweep = make_sweep(tmp_path, samples=1, sweep='base = "scene.toml"\nname = "{shading}"\n[axes]\n'
                       '"render.shading" = ["gouraud", "phong"]\n')
    out = tmp_path / "out"
    with ThreadPoolExecutor(1) as ex:
        m = batch.run(sweep, str(out), executor=ex, parallelism=1, aovs=["diffuse,depth"], aov_format="npy")
    assert m["done"] == 2
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f"{s}.{x}" for s in ("gouraud", "phong") for x in ("png", "json", "diffuse.npy", "diffuse.png", "depth.npy")]
        + ["manifest.json"])
    side = json.loads((out / "gouraud.json").read_text())
    (tmp_path / "job.json").write_text(json.dumps(side["scene"]))
    assert main(["render", str(tmp_path / "job.json"), "-o", str(tmp_path / "job.png"), "--aov", "diffuse,depth",
                 "--aov-format", "npy"]) == 0
    for suffix in ("png", "diffuse.npy", "diffuse.png", "depth.npy"):
        assert (tmp_path / f"job.{suffix}").read_bytes() == (out / f"gouraud.{suffix}").read_bytes(), suffix
    # the per-term images are output options: in the key, so a resume without them renders again
    with ThreadPoolExecutor(1) as ex:
        assert batch.run(sweep, str(out), executor=ex, parallelism=1, resume=True).rendered == 2


class Flaky(ThreadPoolExecutor):
    """A one-thread executor whose first submits fail with the given exceptions (a call that failed,
    a broken pool), as a remote or process executor's futures can."""

    def __init__(self, failures=()):
        super().__init__(1)
        self.failures = list(failures)

    def submit(self, fn, *args, **kwargs):
        from concurrent.futures import Future
        if self.failures:
            f = Future()
            f.set_exception(self.failures.pop(0))
            return f
        return super().submit(fn, *args, **kwargs)


def test_retries_and_a_broken_executor_replaced(tmp_path):
    from concurrent.futures import BrokenExecutor
    sweep = make_sweep(tmp_path, samples=1)
    jobs = batch.expand(sweep)[:4]
    out = tmp_path / "out"
    with Flaky([RuntimeError("flaky"), RuntimeError("flaky")]) as ex:
        assert batch.submit(jobs, ex, str(out), parallelism=1, chunk_size=1, retries=0) == \
            {0: "RuntimeError: flaky", 1: "RuntimeError: flaky", 2: None, 3: None}
    with Flaky([RuntimeError("flaky"), RuntimeError("flaky")]) as ex:
        assert batch.submit(jobs, ex, str(tmp_path / "again"), parallelism=1, chunk_size=1, retries=1) == \
            dict.fromkeys(range(4))
    fresh = []
    with Flaky([BrokenExecutor("a worker died")]) as ex:
        res = batch.submit(jobs, ex, str(tmp_path / "broken"), parallelism=1, chunk_size=2, retries=0,
                           restart=lambda: fresh.append(ThreadPoolExecutor(1)) or fresh[-1])
    assert res == dict.fromkeys(range(4)) and len(fresh) == 1      # a lost job is not a retry
    fresh[0].shutdown()
    assert files(tmp_path / "broken") == files(tmp_path / "again")


def test_a_mesh_alone_as_base_framed_per_job_and_orbited(tmp_path):
    make_sweep(tmp_path)
    (tmp_path / "mesh.toml").write_text('base = "meshes/b_tet.obj"\nname = "{shading}"\n[axes]\n'
                                        '"render.shading" = ["flat", "phong"]\n"image.width" = [48]\n')
    out = tmp_path / "out"
    with ThreadPoolExecutor(1) as ex:
        assert batch.run(str(tmp_path / "mesh.toml"), str(out), executor=ex, parallelism=1)["done"] == 2
    assert "camera" not in json.loads((out / "phong.json").read_text())["scene"]       # framed, as the file
    assert main(["render", str(tmp_path / "meshes" / "b_tet.obj"), "--shading", "phong", "--size", "48x512",
                 "-o", str(tmp_path / "cli.png")]) == 0
    assert (tmp_path / "cli.png").read_bytes() == (out / "phong.png").read_bytes()
    # each mesh is framed, and an orbit turns the camera that frames the job's mesh, as turntable does
    (tmp_path / "orbit.toml").write_text('base = "meshes/b_tet.obj"\n[axes]\n'
                                         '"objects.0.mesh" = { glob = "meshes/*.obj" }\n"camera.orbit" = [0, 90]\n')
    from shadelab import turntable
    base = batch.load_sweep(str(tmp_path / "orbit.toml")).base
    jobs = batch.expand(str(tmp_path / "orbit.toml"))
    assert ["camera" in j.scene for j in jobs] == [False, True, False, True]      # 0 degrees: still framed
    turned = turntable.orbit(base, 90.0)
    assert jobs[3].scene["camera"]["eye"] == pytest.approx(list(turned.camera.eye))
    assert jobs[3].scene["lights"][0]["direction"] == pytest.approx(list(turned.lights[0].direction))
    assert jobs[1].scene["camera"]["eye"] != pytest.approx(jobs[3].scene["camera"]["eye"])  # the quad's own


def test_resume_renders_again_what_a_changed_mesh_touches(tmp_path):
    sweep = make_sweep(tmp_path, samples=1)
    out = tmp_path / "out"
    with ThreadPoolExecutor(1) as ex:
        assert batch.run(sweep, str(out), executor=ex, parallelism=1)["done"] == 12
        before = done_jobs(out)
        (tmp_path / "meshes" / "b_tet.obj").write_text(TET.replace("v 0 1 0", "v 0 1.2 0"))
        m = batch.run(sweep, str(out), executor=ex, parallelism=1, resume=True)
    after = done_jobs(out)
    assert (m.skipped, m.rendered, m["done"]) == (6, 6, 12)
    assert [k for k in before if after[k] == before[k]] == [k for k in before if k.startswith("a_quad")]
