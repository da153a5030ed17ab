"""Numba's on-disk cache of the kernels is honest: an edit of kernels.py is compiled anew, never served
stale, and a package folder nobody may write still renders (tests/test_compile.py: NUMBA_CACHE_DIR,
`shadelab compile` and the first render's announcement).

Numba keys a cached kernel on the stamp of the file that defines it, not on the files of what it
compiles in, so every kernel and everything they compile in lives in kernels.py, which imports
nothing of shadelab.  The tests run fresh interpreters on a copy of the package; those marked slow
compile every render kernel from nothing (tens of seconds each).
"""
from __future__ import annotations

import ast
import json
import os
import re
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import shadelab

PACKAGE = Path(shadelab.__file__).resolve().parent

# what a fresh process reports: where shadelab came from, a digest of a tiny render and where
# compile.cache_location() says the kernels are
PROBE = """
import hashlib, json, sys
import numpy as np
import shadelab
from shadelab import Camera, ImageSettings, Light, Material, Object, RenderSettings, Scene
from shadelab import compile as C
sc = Scene(objects=(Object(primitive="sphere", params=(("rings", 8), ("segments", 12)),
                           material=Material(specular=(0.5, 0.5, 0.5), shininess=20)),),
           lights=(Light(type="point", position=(2.0, 2.0, 3.0)),), camera=Camera(eye=(0.0, 0.0, 2.6)),
           image=ImageSettings(width=24, height=18), render=RenderSettings(shading="flat"))
img = shadelab.render(sc)
print(json.dumps({"file": shadelab.__file__, "image": hashlib.sha256(img.tobytes()).hexdigest(),
                  "covered": int((img.max(-1) > 0).sum()), "cache": C.cache_location()}))
"""

# small kernels whose results show SUBPIXEL and HALF: kernels.snap (x in sub-pixels), the render
# kernel snap_vertices run as the pipeline runs it, and pixel_box (the pixel centres a triangle spans)
SNAP = """
import json
import numpy as np
import shadelab
from shadelab import kernels as K, threads
clip = np.array([[0.25, -0.5, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0], [0.5, 0.5, 0.0, 1.0]])
code, sv = np.empty(3, np.int32), np.empty((3, 4))
threads.run(K.snap_vertices, (clip, (8, 8), code, sv), 1)
print(json.dumps({"file": shadelab.__file__, "snap": float(K.snap(0.0, 0.0, 0.5, 1.0, 2, 2)[0]),
                  "sv": sv[:, :2].tolist(), "box": list(K.pixel_box(sv, np.array([[0, 1, 2]], np.int32), 0, 8, 8))}))
"""


def copy_package(root: Path) -> Path:
    """src/shadelab copied under root (without its __pycache__: no cache files travel along); returns
    the folder to put on PYTHONPATH."""
    shutil.copytree(PACKAGE, root / "shadelab", ignore=shutil.ignore_patterns("__pycache__"))
    return root


def cache_files(folder: Path) -> dict[str, int]:
    """Numba's cache files under folder: {relative path: st_mtime_ns}."""
    return {str(f.relative_to(folder)): f.stat().st_mtime_ns for f in folder.rglob("*.nb[ic]")}


def written(before: dict, after: dict) -> set[str]:
    """The kernels (compile.RENDER_KERNELS) whose index files were written between two cache_files."""
    from shadelab.compile import RENDER_KERNELS
    names = {Path(f).name.split("-")[0] for f, t in after.items() if f.endswith(".nbi") and before.get(f) != t}
    return {k for k in RENDER_KERNELS if f"kernels.{k}" in names}


def probe(path: Path, cache_dir: Path | None, home: Path | None = None, code: str = PROBE) -> dict:
    """code (PROBE) in a fresh interpreter with shadelab from `path`, NUMBA_CACHE_DIR = cache_dir (None: unset,
    and HOME = home)."""
    env = dict(os.environ, PYTHONPATH=str(path))
    env.pop("NUMBA_CACHE_DIR", None)
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    if home is not None:
        env["HOME"] = str(home)
        env.pop("XDG_CACHE_HOME", None)
    r = subprocess.run([sys.executable, "-c", code], cwd=path, env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert Path(out["file"]).resolve().is_relative_to(path.resolve()), out["file"]      # the copy, not src/
    assert out.get("covered", 1) > 0
    return out


def test_kernels_import_nothing_of_shadelab():
    # what makes the cache honest: a kernel can compile in only what kernels.py itself defines
    tree = ast.parse((PACKAGE / "kernels.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"line {node.lineno}: a relative import in kernels.py"
            assert (node.module or "").split(".")[0] != "shadelab", f"line {node.lineno}: kernels.py imports shadelab"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                assert alias.name.split(".")[0] != "shadelab", f"line {node.lineno}: kernels.py imports shadelab"
        elif isinstance(node, ast.Call) and getattr(node.func, "id", "") in ("__import__", "import_module"):
            raise AssertionError(f"line {node.lineno}: kernels.py imports at run time")


def test_a_changed_constant_is_compiled_anew_not_served_from_the_cache(tmp_path):
    path = copy_package(tmp_path / "pkg")
    cache = tmp_path / "cache"
    before = probe(path, cache, code=SNAP)
    cold = cache_files(cache)
    assert before["snap"] == 256.0 and before["box"] == [4, 5, 2, 5]
    assert [x for x, _ in before["sv"]] == [1280, 1024, 1536] and [y for _, y in before["sv"]] == [1536, 1024, 512]
    assert written({}, cold) == {"snap_vertices"}
    assert probe(path, cache, code=SNAP) == before and cache_files(cache) == cold     # warm: nothing written
    # snap to 1/512 pixel and move the pixel centres to the pixels' corners (no line moves)
    kernels = path / "shadelab" / "kernels.py"
    text, n = re.subn(r"^SUBPIXEL = 256\b", "SUBPIXEL = 512", kernels.read_text(), flags=re.M)
    text, m = re.subn(r"^HALF = SUBPIXEL // 2\b", "HALF = 0", text, flags=re.M)
    assert n == m == 1, "kernels.py no longer defines SUBPIXEL = 256 and HALF = SUBPIXEL // 2"
    kernels.write_text(text)
    after = probe(path, cache, code=SNAP)            # the same cache folder, now stale
    assert after["snap"] == 512.0 and after["sv"] == [[2 * x, 2 * y] for x, y in before["sv"]]
    assert after["box"] == [4, 6, 2, 6]               # centres at the corners: one more column and row
    assert written(cold, cache_files(cache)) == {"snap_vertices"}         # compiled anew, in place


def _read_only(folder: Path) -> None:
    for p in [folder, *folder.rglob("*")]:
        p.chmod(p.stat().st_mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


def _writable(folder: Path) -> None:
    for p in [folder, *folder.rglob("*")]:
        p.chmod(p.stat().st_mode | stat.S_IWUSR)


@pytest.mark.slow
def test_a_read_only_package_folder_renders_with_the_cache_elsewhere(tmp_path):
    path = copy_package(tmp_path / "pkg")
    pkg = path / "shadelab"
    _read_only(pkg)
    try:
        try:
            (pkg / "__pycache__").mkdir()
        except PermissionError:
            pass
        else:
            pytest.skip("this user writes into read-only folders (root): chmod cannot take the write away")
        home = tmp_path / "home"
        home.mkdir()
        out = probe(path, None, home=home)
        assert not (pkg / "__pycache__").exists()
        assert Path(out["cache"]).resolve().is_relative_to(home.resolve()), out["cache"]
        assert list(Path(out["cache"]).glob("kernels*.nbi"))
    finally:
        _writable(pkg)


@pytest.mark.slow
def test_a_package_folder_without_a_usable_pycache_renders_with_the_cache_elsewhere(tmp_path):
    # the same as a read-only folder, for any user (root too): __pycache__ cannot be made, as a file
    # of that name is in the way, so Numba falls back to the user's cache folder
    path = copy_package(tmp_path / "pkg")
    (path / "shadelab" / "__pycache__").write_text("not a folder")
    home = tmp_path / "home"
    home.mkdir()
    out = probe(path, None, home=home)
    assert (path / "shadelab" / "__pycache__").read_text() == "not a folder"
    assert Path(out["cache"]).resolve().is_relative_to((home / ".cache").resolve()), out["cache"]
    files = cache_files(home)
    assert list(Path(out["cache"]).glob("kernels*.nbi")) and files
    assert probe(path, None, home=home) == out and cache_files(home) == files      # and loads from there
