"""Notebooks: examples/course.ipynb runs cell by cell in a real Jupyter kernel (this interpreter,
this shadelab) without an error; Scene._repr_png_ and shadelab.show() give the PNG of the pixels."""
import io
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import shadelab
from shadelab.conventions import to_png_bytes

NOTEBOOK = Path(__file__).resolve().parents[1] / "examples" / "course.ipynb"
SCENE = """
[image]
width = 60
height = 30
transfer = "srgb"
[camera]
eye = [0, 0, 3]
[[lights]]
type = "point"
position = [2, 2, 2]
[[objects]]
primitive = "sphere"
radius = 0.8
rings = 6
segments = 10
"""


def _png(data: bytes) -> np.ndarray:
    with Image.open(io.BytesIO(data)) as im:
        assert im.format == "PNG"
        return np.asarray(im.convert("RGB"))


def test_scene_repr_png_is_a_256px_preview(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SCENE)
    sc = shadelab.Scene.load(str(p))
    img = _png(sc._repr_png_())
    assert img.shape == (128, 256, 3)                                   # long side 256, aspect kept
    want = to_png_bytes(shadelab.render(sc, size=(256, 128)), "srgb")
    np.testing.assert_array_equal(img, want)


def test_scene_repr_png_of_a_broken_scene_warns_and_gives_none(tmp_path):
    sc = shadelab.Scene(objects=(shadelab.Object(mesh=str(tmp_path / "missing.obj")),))
    with pytest.warns(UserWarning, match="missing.obj"):
        assert sc._repr_png_() is None


def test_show_wraps_arrays_dicts_lists():
    rng = np.random.default_rng(1)
    img = rng.random((20, 30, 3)).astype(np.float32) * 1.2               # some values over 1: clamped
    shown = shadelab.show(img, transfer="srgb")
    np.testing.assert_array_equal(_png(shown._repr_png_()), to_png_bytes(img, "srgb"))
    assert shown.array.shape == (20, 30, 3) and repr(shown) == "<shadelab image 30x20>"
    u8 = (rng.random((5, 6, 3)) * 255).astype(np.uint8)
    np.testing.assert_array_equal(shadelab.show(u8).array, u8)
    normal = np.zeros((8, 8, 3), np.float32)
    normal[..., 2] = 1.0
    aovs = {"diffuse": img[:8, :8], "normal": normal, "depth": np.linspace(1, 2, 64, dtype=np.float32).reshape(8, 8, 1)}
    strip = shadelab.show(aovs).array
    assert strip.shape[1] > 3 * 8 and strip.shape[0] > 8                # three panels and a label row
    from shadelab.notebook import to_rgb8
    assert tuple(to_rgb8(normal, "normal")[0, 0]) == (128, 128, 255)
    d = to_rgb8(aovs["depth"], "depth")
    assert d[0, 0, 0] == 255 and d[-1, -1, 0] == to_png_bytes(np.float64(0.15), "linear")   # near bright
    gap = aovs["depth"].copy()
    gap[0, 0] = 0.0                                                       # uncovered: black, not in the range
    g = to_rgb8(gap, "depth")
    assert g[0, 0, 0] == 0 and g[0, 1, 0] == 255
    n = normal.copy()
    n[0, 0] = 0.0
    assert tuple(to_rgb8(n, "normal")[0, 0]) == (0, 0, 0)
    assert shadelab.show([u8, u8]).array.shape[1] > 12
    with pytest.raises(shadelab.ShadelabError):
        shadelab.show(np.zeros((2, 2, 7)))


def test_render_still_returns_a_plain_ndarray(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SCENE)
    assert type(shadelab.render(str(p))) is np.ndarray


def test_course_notebook_runs_in_a_real_kernel(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat", reason="nbformat is not installed (the 'test' extra)")
    nbclient = pytest.importorskip("nbclient", reason="nbclient is not installed (the 'test' extra)")
    pytest.importorskip("ipykernel", reason="ipykernel is not installed (the 'test' extra)")
    pytest.importorskip("matplotlib", reason="matplotlib is not installed (the 'lab' extra)")
    # a kernelspec of this interpreter, found first; the kernel imports this shadelab
    spec = tmp_path / "jupyter" / "kernels" / "shadelab-test"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "shadelab test", "language": "python"}))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("IPYTHONDIR", str(tmp_path / "ipython"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    src = str(Path(shadelab.__file__).resolve().parents[1])
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([src] + [p for p in [os.environ.get("PYTHONPATH")] if p]))
    nb = nbformat.read(str(NOTEBOOK), as_version=4)
    client = nbclient.NotebookClient(nb, kernel_name="shadelab-test", timeout=300, allow_errors=False,
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()                                # raises CellExecutionError on any cell's error
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert all(c.execution_count for c in code)
    pngs = [o["data"]["image/png"] for c in code for o in c.outputs if "image/png" in o.get("data", {})]
    assert len(pngs) >= 10           # the scene, the render, five grids/plots, the strip, two of terms
    import base64
    first = _png(base64.b64decode(pngs[0]))
    assert first.shape == (256, 256, 3)              # the Scene's preview
    errors = [o for c in code for o in c.outputs if o.get("output_type") == "error"]
    assert errors == []
    # the kernel's figures are this process's: the scene of the first cell, its shading grid
    ns = {}
    exec(code[0].source.rsplit("\nscene", 1)[0], ns)
    from shadelab.grid import grid
    cell = next(c for c in code if 'cols="shading=flat,gouraud,phong"' in c.source)
    shown = _png(base64.b64decode(next(o["data"]["image/png"] for o in cell.outputs if "image/png" in o.get("data", {}))))
    np.testing.assert_array_equal(shown, grid(ns["scene"], cols="shading=flat,gouraud,phong"))
    probe_out = "".join(o.get("text", "") for c in code if "probe.probe" in c.source for o in c.outputs)
    assert "angle(r,v)" in probe_out and "angle(n,h)" in probe_out
