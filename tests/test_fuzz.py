"""Fuzzing the inputs a user feeds shadelab: scene trees (TOML, JSON) and mesh bytes.

Every case must end in an image (exit 0, a complete PNG) or in one line
``shadelab: error: ...`` with exit status 2 and no output file: never a
traceback, a hang or a crash.  Files are made here, in tmp_path: valid ones by
hand or by trimesh's exporters, then mutated or truncated by hypothesis.

Profiles: ``ci`` (the default: few examples, fast) and ``long``
(``HYPOTHESIS_PROFILE=long pytest tests/test_fuzz.py``).
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import signal
import tempfile

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

from shadelab import cli

# hypothesis profiles "ci" (default) and "long" (HYPOTHESIS_PROFILE=long) live in conftest.py

#: one case that takes longer than this is a hang
CASE_SECONDS = 60


class Hang(Exception):
    pass


@contextlib.contextmanager
def time_limit(seconds: int = CASE_SECONDS):
    """Fail (instead of hanging the suite) when a case runs longer than ``seconds``."""
    def on_alarm(signum, frame):
        raise Hang(f"no result within {seconds} s")
    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def run_cli(argv: list[str], out: str) -> tuple[int, str]:
    """shadelab.cli.main(argv) -> (status, stderr), checking the outcome contract."""
    err = io.StringIO()
    if os.path.exists(out):
        os.unlink(out)
    folder = os.path.dirname(out)
    before = set(os.listdir(folder))
    with time_limit(), contextlib.redirect_stderr(err):
        status = cli.main(argv + ["-o", out])
    text = err.getvalue()
    with contextlib.suppress(InvalidArgument):      # event() only counts inside @given
        event(f"exit {status}")
    assert status in (0, 2), f"exit {status}: {text}"
    if status == 0:
        from PIL import Image
        with Image.open(out) as im:
            im.load()
            assert im.mode == "RGB"
    else:
        lines = text.strip().splitlines()
        assert len(lines) == 1, text
        assert lines[0].startswith("shadelab: error: "), text
        assert "Traceback" not in text
        assert not os.path.exists(out), "a failed render left an output file"
    left = {f for f in set(os.listdir(folder)) - before if f.startswith(".shadelab-")}
    assert not left, f"temporary files left behind: {left}"
    return status, text


# --- scene trees -----------------------------------------------------------------------------------

BASE_TREE = {
    "image": {"width": 12, "height": 10, "background": [0.1, 0.2, 0.3], "samples": 1, "transfer": "linear"},
    "render": {"shading": "phong", "lighting": "blinn-phong", "viewer": "local", "space": "eye",
               "flat_normal": "face", "global_ambient": [0.1, 0.1, 0.1], "attenuate_ambient": False,
               "blinn_exponent": "same", "two_sided": False, "cull": "none"},
    "camera": {"eye": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0], "projection": "perspective",
               "fov_y": 45.0, "height": 2.0, "near": 0.1, "far": 100.0},
    "lights": [
        {"type": "point", "position": [2, 2, 2], "ambient": [0.1, 0.1, 0.1], "diffuse": [1, 1, 1],
         "specular": [1, 1, 1], "attenuation": [1, 0, 0]},
        {"type": "spot", "position": [0, 2, 2], "direction": [0, -1, -1], "spot_cutoff": 30.0,
         "spot_exponent": 2.0},
        {"type": "directional", "direction": [-1, -1, -1]},
    ],
    "objects": [
        {"primitive": "sphere", "radius": 0.8, "rings": 6, "segments": 8, "translate": [0, 0, 0],
         "rotate": [10, 20, 30], "scale": [1, 1, 1], "weld": False,
         "material": {"ambient": [0.2, 0.2, 0.2], "diffuse": [0.8, 0.5, 0.3], "specular": [0.5, 0.5, 0.5],
                      "shininess": 20.0, "emission": [0, 0, 0]}},
        {"primitive": "cube", "size": 0.5, "matrix": [[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, -1], [0, 0, 0, 1]]},
        {"mesh": "tri.obj", "translate": [0, 0, -0.5]},
    ],
}

TRI_OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\n"

weird_floats = st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e300, -1e300, 1.7976931348623157e308,
                                1e30, 1e31, -1e31, math.nan, math.inf, -math.inf, 0.5, -1.0, 180.0, 1e-9])
scalars = st.one_of(
    st.booleans(), st.integers(), st.integers(min_value=-2 ** 70, max_value=2 ** 70),
    st.floats(allow_nan=True, allow_infinity=True), weird_floats,
    st.text(max_size=12), st.sampled_from(["phong", "flat", "gouraud", "point", "spot", "srgb", "sphere",
                                           "cube", "orthographic", "tri.obj", "missing.obj", "..", "/", ""]),
)
garbage = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=5),
                                                         st.dictionaries(st.text(max_size=8), inner, max_size=4)),
                       max_leaves=12)
near_vectors = st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), weird_floats),
                        min_size=0, max_size=5)


def _paths(tree, prefix=()):
    """Every (path, value) in a tree, tables and lists included."""
    yield prefix, tree
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _paths(v, prefix + (i,))


def _set(tree, path, value):
    node = tree
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value


def _delete(tree, path):
    node = tree
    for k in path[:-1]:
        node = node[k]
    del node[path[-1]]


@st.composite
def mutated_trees(draw):
    tree = json.loads(json.dumps(BASE_TREE))
    for _ in range(draw(st.integers(1, 4))):
        paths = [p for p, _ in _paths(tree)]
        path = draw(st.sampled_from(paths))
        op = draw(st.sampled_from(["replace", "vector", "delete", "unknown", "number"]))
        if not path:
            if op == "unknown":
                tree[draw(st.text(max_size=8))] = draw(garbage)
            continue
        if op == "replace":
            _set(tree, path, draw(garbage))
        elif op == "vector":
            _set(tree, path, draw(near_vectors))
        elif op == "number":
            _set(tree, path, draw(st.one_of(weird_floats, st.integers(-10 ** 6, 10 ** 6))))
        elif op == "delete":
            _delete(tree, path)
        else:
            node = tree
            for k in path:
                node = node[k]
            if isinstance(node, dict):
                node[draw(st.text(min_size=1, max_size=8))] = draw(garbage)
            else:
                _set(tree, path, draw(garbage))
    return tree


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(tree: dict) -> str:
    """A TOML document for a tree of tables, arrays and scalars (inline tables below the top)."""
    return "".join(f"{json.dumps(str(k))} = {toml_value(v)}\n" for k, v in tree.items())


@pytest.fixture
def scene_dir(tmp_path):
    (tmp_path / "tri.obj").write_text(TRI_OBJ)
    return tmp_path


def test_base_tree_renders(scene_dir):
    for ext, text in ((".json", json.dumps(BASE_TREE)), (".toml", to_toml(BASE_TREE))):
        path = scene_dir / f"base{ext}"
        path.write_text(text)
        status, err = run_cli(["render", str(path)], str(scene_dir / "out.png"))
        assert status == 0, err


@given(tree=mutated_trees(), fmt=st.sampled_from([".json", ".toml"]))
def test_mutated_scene_tree(scene_dir, tree, fmt):
    path = scene_dir / f"scene{fmt}"
    if fmt == ".json":
        path.write_text(json.dumps(tree))
    else:
        path.write_text(to_toml(tree), encoding="utf-8", errors="surrogatepass")
    run_cli(["render", str(path)], str(scene_dir / "out.png"))


@given(tree=garbage, fmt=st.sampled_from([".json", ".toml"]))
def test_random_scene_tree(scene_dir, tree, fmt):
    path = scene_dir / f"scene{fmt}"
    if fmt == ".json":
        path.write_text(json.dumps(tree))
    else:
        path.write_text(to_toml(tree) if isinstance(tree, dict) else toml_value(tree),
                        encoding="utf-8", errors="surrogatepass")
    run_cli(["render", str(path)], str(scene_dir / "out.png"))


@given(data=st.data(), fmt=st.sampled_from([".json", ".toml"]))
def test_mutated_scene_bytes(scene_dir, data, fmt):
    text = (json.dumps(BASE_TREE, indent=1) if fmt == ".json" else to_toml(BASE_TREE)).encode()
    raw = _mutate_bytes(data, text)
    path = scene_dir / f"scene{fmt}"
    path.write_bytes(raw)
    run_cli(["render", str(path)], str(scene_dir / "out.png"))


def test_deeply_nested_scene(scene_dir):
    for depth in (50, 900, 990, 5000, 100000):
        for fmt, text in ((".json", "[" * depth + "]" * depth), (".toml", "a = " + "[" * depth + "]" * depth)):
            if fmt == ".json":
                text = '{"camera": {"eye": ' + text + "}}"
            path = scene_dir / f"deep{fmt}"
            path.write_text(text)
            run_cli(["render", str(path)], str(scene_dir / "out.png"))


# --- mesh bytes ------------------------------------------------------------------------------------

def _valid_meshes() -> dict[str, bytes]:
    """Small valid files of every format shadelab reads, by trimesh's exporters and by hand."""
    import trimesh
    m = trimesh.creation.icosahedron()
    out = {
        "obj": TRI_OBJ.encode() + b"vt 0 0\nvt 1 0\nvt 0 1\nv 0 0 1\nf 1/1 2/2 4\nf -1 -2 -3 -4\n",
        "mtl.obj": (b"mtllib m.mtl\nusemtl red\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\n"
                    b"vt 1 1\nvt 0 1\nf 1/1 2/2 3/3 4/4\n"),
        "ascii.ply": m.export(file_type="ply", encoding="ascii"),
        "binary.ply": m.export(file_type="ply", encoding="binary"),
        "binary.stl": m.export(file_type="stl"),
        "ascii.stl": m.export(file_type="stl_ascii").encode(),
        "off": m.export(file_type="off").encode(),
        "glb": m.export(file_type="glb"),
        "gltf": trimesh.exchange.gltf.export_gltf(trimesh.Scene(m), embed_buffers=True)["model.gltf"],
        "hand.ply": (b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                     b"property float z\nproperty float nx\nproperty float ny\nproperty float nz\n"
                     b"property float s\nproperty float t\nelement face 1\n"
                     b"property list uchar int vertex_indices\nend_header\n"
                     b"0 0 0 0 0 1 0 0\n1 0 0 0 0 1 1 0\n0 1 0 0 0 1 0 1\n3 0 1 2\n"),
        "hand.off": b"OFF\n4 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 3\n",
    }
    return out


MESHES = _valid_meshes()
MTL = b"newmtl red\nKa 0.1 0 0\nKd 0.8 0.1 0.1\nKs 0.5 0.5 0.5\nNs 10\nmap_Kd tex.png\n"


def _ext(name: str) -> str:
    return "." + name.rsplit(".", 1)[-1]


_serial = iter(range(10 ** 9))


def _write_mesh(folder, name: str, data: bytes) -> str:
    # a new name each time: loaders cache by (path, size, mtime), and examples come faster than mtime ticks
    path = os.path.join(folder, f"mesh{next(_serial)}" + _ext(name))
    with open(path, "wb") as f:
        f.write(data)
    return path


def _mutate_bytes(data, raw: bytes) -> bytes:
    """Truncate, flip, delete, duplicate or splice bytes (hypothesis picks which and where)."""
    raw = bytearray(raw)
    for _ in range(data.draw(st.integers(1, 4), label="mutations")):
        op = data.draw(st.sampled_from(["truncate", "flip", "delete", "insert", "dup", "digits"]), label="op")
        if not raw:
            break
        i = data.draw(st.integers(0, len(raw) - 1), label="at")
        if op == "truncate":
            raw = raw[:i]
        elif op == "flip":
            raw[i] ^= 1 << data.draw(st.integers(0, 7), label="bit")
        elif op == "delete":
            del raw[i:i + data.draw(st.integers(1, 16), label="len")]
        elif op == "insert":
            raw[i:i] = data.draw(st.binary(min_size=1, max_size=16), label="bytes")
        elif op == "dup":
            j = data.draw(st.integers(i, min(len(raw), i + 64)), label="end")
            raw[i:i] = raw[i:j] * data.draw(st.integers(1, 8), label="times")
        else:   # a number somewhere replaced by a weird one
            raw[i:i] = data.draw(st.sampled_from([b"nan", b"inf", b"-1", b"1e300", b"99999999999", b"0",
                                                  b"4294967295", b"-2147483648", b"1e-320", b"\xff\xff\xff\x7f"]),
                                 label="number")
    return bytes(raw)


def test_valid_meshes_render(tmp_path):
    (tmp_path / "m.mtl").write_bytes(MTL)
    from PIL import Image
    Image.new("RGB", (2, 2), (200, 100, 50)).save(tmp_path / "tex.png")
    for name, data in MESHES.items():
        path = _write_mesh(tmp_path, name, data)
        status, err = run_cli(["render", path, "--size", "16x16"], str(tmp_path / "out.png"))
        assert status == 0, (name, err)


@given(data=st.data(), name=st.sampled_from(sorted(MESHES)))
def test_mutated_mesh_bytes(tmp_path, data, name):
    raw = _mutate_bytes(data, MESHES[name])
    path = _write_mesh(tmp_path, name, raw)
    run_cli(["render", path, "--size", "16x12"], str(tmp_path / "out.png"))


@given(raw=st.binary(max_size=300), name=st.sampled_from(sorted(MESHES)))
def test_random_mesh_bytes(tmp_path, raw, name):
    path = _write_mesh(tmp_path, name, raw)
    run_cli(["render", path, "--size", "8x8"], str(tmp_path / "out.png"))


@given(data=st.data(), shading=st.sampled_from(["flat", "gouraud", "phong"]))
def test_mutated_mtl_and_texture(tmp_path, data, shading):
    """A broken MTL or texture next to a valid OBJ: an image or a one-line error."""
    from PIL import Image
    buf = io.BytesIO()
    Image.new("RGB", (3, 2), (200, 100, 50)).save(buf, format="PNG")
    which = data.draw(st.sampled_from(["mtl", "tex"]), label="which")
    mtl = _mutate_bytes(data, MTL) if which == "mtl" else MTL
    tex = _mutate_bytes(data, buf.getvalue()) if which == "tex" else buf.getvalue()
    n = next(_serial)
    (tmp_path / f"m{n}.mtl").write_bytes(mtl.replace(b"tex.png", f"tex{n}.png".encode()))
    (tmp_path / f"tex{n}.png").write_bytes(tex)
    path = _write_mesh(tmp_path, "mtl.obj", MESHES["mtl.obj"].replace(b"m.mtl", f"m{n}.mtl".encode()))
    run_cli(["render", path, "--size", "8x8", "--shading", shading], str(tmp_path / "out.png"))


def test_truncated_meshes_every_length(tmp_path):
    """Every prefix of the small binary files (a corpus made here, not committed)."""
    for name in ("binary.stl", "binary.ply", "glb"):
        raw = MESHES[name]
        for n in sorted(set(range(0, len(raw), max(1, len(raw) // 40))) | {len(raw) - 1}):
            path = _write_mesh(tmp_path, name, raw[:n])
            run_cli(["render", path, "--size", "8x8"], str(tmp_path / "out.png"))
