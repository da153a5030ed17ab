"""Bad model transforms are refused with the field named, `subdivisions` is not a key, and the mesh
file cache is bounded."""
from __future__ import annotations

import contextlib
import io

import pytest

from shadelab import Object, ShadelabError, cli
from shadelab.scenefile import load_scene

SINGULAR = {
    "zero row": [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
    "parallel columns": [[1, 2, 0, 0], [2, 4, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]],
    "rank one": [[1, 1, 1, 0], [2, 2, 2, 0], [3, 3, 3, 5], [0, 0, 0, 1]],
}


def _scene_file(tmp_path, object_lines: str) -> str:
    p = tmp_path / "s.toml"
    p.write_text('[image]\nwidth = 8\nheight = 8\n[[objects]]\nprimitive = "cube"\n'
                 '[[objects]]\nprimitive = "sphere"\n' + object_lines)
    return str(p)


@pytest.mark.parametrize("name", sorted(SINGULAR))
def test_singular_matrix_is_refused_naming_file_and_field(tmp_path, name):
    path = _scene_file(tmp_path, f"matrix = {SINGULAR[name]}\n")
    with pytest.raises(ShadelabError) as e:
        load_scene(path)
    assert str(e.value).startswith(f"{path}: objects[1].matrix: the 3x3 part is singular")
    out, err = tmp_path / "o.png", io.StringIO()
    with contextlib.redirect_stderr(err):
        assert cli.main(["render", path, "-o", str(out)]) == 2
    assert err.getvalue().count("\n") == 1 and "objects[1].matrix" in err.getvalue()
    assert not out.exists()


def test_zero_scale_is_refused_naming_the_field(tmp_path):
    path = _scene_file(tmp_path, "scale = [2, 0, 1]\n")
    with pytest.raises(ShadelabError, match=r"s\.toml: objects\[1\]\.scale: a zero scale"):
        load_scene(path)
    with pytest.raises(ShadelabError, match=r"^objects\.scale: a zero scale"):
        Object(primitive="cube", scale=(0.0, 1.0, 1.0))


def test_invertible_transforms_are_accepted():
    """A tiny (but invertible) scale, a shear and a mirror are legal; a matrix replaces scale."""
    for kw in (dict(scale=(1e-12, 1.0, 1.0)), dict(scale=(-1.0, 1.0, 1.0)),
               dict(matrix=[[1e-20, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
               dict(matrix=[[1, 5, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
               dict(matrix=[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], scale=(0.0, 0.0, 0.0))):
        assert Object(primitive="cube", **kw).primitive == "cube"


def test_subdivisions_is_not_a_key(tmp_path):
    path = _scene_file(tmp_path, "subdivisions = 3\n")
    with pytest.raises(ShadelabError, match=r"objects\[1\]\.subdivisions: unknown key; valid keys: .*rings"):
        load_scene(path)


def test_mesh_cache_is_bounded_and_rereads_changed_files(tmp_path):
    import os
    from shadelab.io import meshes
    paths = []
    for i in range(meshes.CACHE_SIZE + 5):
        p = tmp_path / f"m{i}.obj"
        p.write_text(f"v 0 0 0\nv 1 0 0\nv 0 {i + 1} 0\nf 1 2 3\n")
        paths.append(str(p))
    first = meshes.load_mesh(paths[0])
    assert meshes.load_mesh(paths[0]) is first                       # cached
    for p in paths[1:]:
        meshes.load_mesh(p)
        assert len(meshes._cache) <= meshes.CACHE_SIZE
    assert meshes.load_mesh(paths[-1]) is meshes.load_mesh(paths[-1])
    assert meshes.load_mesh(paths[0]) is not first                   # evicted (least recently used), read again
    st = os.stat(paths[-1])
    with open(paths[-1], "w") as f:
        f.write("v 0 0 0\nv 2 0 0\nv 0 2 0\nf 1 2 3\n")
    os.utime(paths[-1], ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert meshes.load_mesh(paths[-1]).positions[1, 0] == 2.0        # a rewritten file is read again
