"""Stale Numba cache files are dropped when any kernel source changes (inlined code included)."""
import os

from shadelab import _kernel_cache as kc


def _tree(tmp_path):
    for rel in kc.KERNEL_SOURCES:
        p = tmp_path / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(f"# {rel}\n")
    for folder in ("__pycache__", os.path.join("raster", "__pycache__")):
        (tmp_path / folder).mkdir(parents=True, exist_ok=True)
        (tmp_path / folder / "f-1.py311.nbi").write_text("index")
        (tmp_path / folder / "f-1.py311.1.nbc").write_text("data")
        (tmp_path / folder / "other.pyc").write_text("pyc")


def _count(tmp_path):
    return sum(len([f for f in os.listdir(tmp_path / d) if ".nb" in f])
               for d in ("__pycache__", os.path.join("raster", "__pycache__")))


def test_changed_source_drops_the_cache_and_unchanged_keeps_it(tmp_path, monkeypatch):
    _tree(tmp_path)
    monkeypatch.setattr(kc, "_ROOT", str(tmp_path))
    monkeypatch.setattr(kc, "_STAMP", str(tmp_path / "__pycache__" / "kernels.sha1"))
    kc.check()                                   # no stamp yet: dropped, stamp written
    assert _count(tmp_path) == 0 and (tmp_path / "__pycache__" / "other.pyc").exists()
    _tree(tmp_path)
    kc.check()                                   # same sources: kept
    assert _count(tmp_path) == 4
    (tmp_path / "raster" / "kernels.py").write_text("TILE = 64\n")
    kc.check()                                   # an inlined module changed: dropped
    assert _count(tmp_path) == 0
