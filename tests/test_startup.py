"""The command's quick start (shadelab._startup, the PNG encoder the command uses), in fresh processes.

- a `shadelab render` process loads its cached kernels without Numba's registry refresh and
  without importing scipy.linalg, and writes the same pixels as shadelab.render;
- a kernel's on-disk cache is set up when it is first used, not when its module is imported;
- code compiled after such a quick load (a cold cache, BLAS, np.convolve's lazy BLAS check, a
  function that inlines a quickly loaded kernel, one compiled eagerly from a signature) is
  still right, and loads again from the cache the quick way; the garbage collector is off
  only while nothing compiles;
- a quick load parses no bitcode, imports neither the Numba modules behind its environments
  nor numpy.ma, SciPy, PyYAML or importlib.metadata, and takes the NRT from its cache file;
- a cache file written after a quick load holds nothing of shadelab's (no patched function
  pickled by value);
- the symbols read from a cached kernel's ELF object are the ones Numba would list.
"""
import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
from PIL import Image

import shadelab

SRC = str(Path(shadelab.__file__).resolve().parents[1])

SCENE = """
[image]
width = 48
height = 40
[render]
shading = "phong"
[camera]
eye = [0, 0, 3]
[[lights]]
type = "point"
position = [2, 2, 2]
[[objects]]
primitive = "sphere"
radius = 0.8
[objects.material]
diffuse = [0.9, 0.4, 0.1]
specular = [0.5, 0.5, 0.5]
"""

# the real console-script path (cli.entry, which ends in os._exit), reporting what it imported
ENTRY = """
import json, os, sys
_exit = os._exit
def report(code):
    sys.stdout.write(json.dumps({"code": code, "modules": sorted(sys.modules)}) + "\\n")
    sys.stdout.flush()
    _exit(code)
os._exit = report
sys.argv = ["shadelab"] + sys.argv[1:]
from shadelab.cli import entry
entry()
"""


def _env(**extra):
    env = dict(os.environ, PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("SHADELAB_NO_FAST_START", None)
    env.update(extra)
    return env


def _run(code, *args, cwd, **env):
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], cwd=cwd, env=_env(**env),
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_cli_render_loads_cached_kernels_without_registries_or_scipy_linalg(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text(SCENE)
    want = shadelab.render(str(scene))          # compiles (if need be) and fills the cache in-process
    out = _run(ENTRY, "render", scene, "-o", tmp_path / "out.png", cwd=tmp_path)
    assert out["code"] == 0
    mods = set(out["modules"])
    assert "shadelab.tiles" in mods and "numba" in mods
    # Numba's full registry refresh imports these; the quick load does not
    assert "numba.np.random.generator_methods" not in mods
    assert "numba.typed.typeddict" not in mods
    if importlib.util.find_spec("scipy") is not None:
        assert "scipy.linalg" not in mods, "the command imported scipy.linalg"
    got = np.asarray(Image.open(tmp_path / "out.png"))
    np.testing.assert_array_equal(got, _png8(want))
    # and with the quick start off: the same image, the normal registries
    off = _run(ENTRY, "render", scene, "-o", tmp_path / "off.png", cwd=tmp_path, SHADELAB_NO_FAST_START="1")
    assert "numba.np.random.generator_methods" in set(off["modules"])
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "off.png")), got)


def _png8(img):
    from shadelab.conventions import to_png_bytes
    return to_png_bytes(img, "linear")


KERNELS = textwrap.dedent("""
    import numpy as np
    from numba import njit

    @njit(cache=True)
    def ramp(n):                      # np.empty and a.sum(): environments from numba.np.arrayobj/arraymath
        a = np.empty(n)
        for i in range(n):
            a[i] = i
        return a, a.sum()

    @njit(cache=True)
    def blas(a, b):                   # BLAS at code generation (np.dot), np.convolve asks _HAVE_BLAS
        return np.dot(a, b), np.convolve(a, b)

    @njit                             # no cache: compiled in every process, linking ramp's library
    def twice(n):
        a, s = ramp(n)
        return 2.0 * s + a[-1]
""")
HAVE_SCIPY = importlib.util.find_spec("scipy") is not None
if not HAVE_SCIPY:      # Numba's np.dot needs scipy: a cold compile of plain array code instead
    KERNELS = KERNELS.replace("return np.dot(a, b), np.convolve(a, b)", "return (a * b).sum(), a + b")

QUICK = """
import gc, json, sys
sys.path.insert(0, sys.argv[1])
from shadelab._startup import fast_cache_loads
assert fast_cache_loads()
import llvmlite.binding as ll
parsed = []
_parse = ll.parse_bitcode
ll.parse_bitcode = lambda data, *a, **k: parsed.append(len(data)) or _parse(data, *a, **k)
import numpy as np, kmod
from numba.core.runtime import rtsys
lazy = type(kmod.blas._cache).__name__           # the on-disk cache is set up on first use
a, s = kmod.ramp(5)
after_load = sorted(sys.modules)
parsed_at_load = len(parsed)
nrt_from_file = "_shadelab_bitcode" in vars(rtsys.library)
gc_after_load = gc.isenabled()
x = np.arange(4.0)
d, c = kmod.blas(x, x)
t = kmod.twice(5)
from shadelab import _lazy_libraries
from numba.core.environment import Environment
arrayobj_envs = [len(e.globals) for e in list(Environment._memo.values()) if e.globals.get("__name__") == "numba.np.arrayobj"]
print(json.dumps({"caches": [lazy, type(kmod.blas._cache).__name__], "gc": [gc_after_load, gc.isenabled()],
                  "ramp": a.tolist(), "sum": s, "after_load": after_load, "twice": t,
                  "parsed": [parsed_at_load, len(parsed)], "nrt_from_file": nrt_from_file,
                  "stand_ins_left": len(_lazy_libraries._stand_in_envs), "arrayobj_envs": arrayobj_envs,
                  "dot": d, "conv": c.tolist(), "hits": {k: sum(f.stats.cache_hits.values())
                                                          for k, f in (("ramp", kmod.ramp), ("blas", kmod.blas))}}))
"""


EAGER = """
import gc, json, sys
sys.path.insert(0, sys.argv[1])
from shadelab._startup import fast_cache_loads
assert fast_cache_loads()
import kmod
from numba import njit
kmod.ramp(5)
before = gc.isenabled()
g = njit("float64(int64)")(lambda n: kmod.ramp(n)[1] * 2.0)
from shadelab import _lazy_libraries
print(json.dumps({"gc": [before, gc.isenabled()], "g": g(5), "stand_ins_left": len(_lazy_libraries._stand_in_envs)}))
"""


def test_compiling_after_a_quick_load_still_works_and_caches(tmp_path):
    (tmp_path / "kmod.py").write_text(KERNELS)
    warm = "import sys; sys.path.insert(0, sys.argv[1]); import kmod; kmod.ramp(3); print('{}')"
    _run(warm, tmp_path, cwd=tmp_path)                            # ramp in the cache, blas not
    first = _run(QUICK, tmp_path, cwd=tmp_path)                   # ramp: quick load; blas: cold compile
    x = np.arange(4.0)
    second = _run(QUICK, tmp_path, cwd=tmp_path)                  # loads ramp and blas from the cache
    for r in (first, second):
        assert r["ramp"] == [0.0, 1.0, 2.0, 3.0, 4.0] and r["sum"] == 10.0
        assert r["twice"] == 24.0                         # compiled against ramp's deferred module
        assert r["caches"] == ["_LazyFunctionCache", "FunctionCache"]
        assert r["dot"] == float(np.dot(x, x))
        np.testing.assert_allclose(r["conv"], np.convolve(x, x) if HAVE_SCIPY else x + x)
        after_load = set(r["after_load"])
        for name in ("numba.np.random.generator_methods", "numba.np.arrayobj", "numba.np.arraymath",
                     "numpy.ma", "scipy", "yaml", "importlib.metadata"):
            assert name not in after_load, f"a quick load imported {name}"
        assert r["parsed"][0] == 0 and r["parsed"][1] >= 1    # bitcode: none at load, some to link `twice`
        assert r["stand_ins_left"] == 0                     # filled before compiling
        assert r["arrayobj_envs"] and min(r["arrayobj_envs"]) > 100   # ...with numba.np.arrayobj's globals
    assert first["hits"] == {"ramp": 1, "blas": 0}
    assert first["gc"] == [False, True]             # collector off for quick loads, on for compiling
    assert not first["nrt_from_file"] and second["nrt_from_file"]   # written by the first, read by the second
    assert list(tmp_path.glob("__pycache__/numba-nrt-*.nbo"))
    written = list(tmp_path.glob("__pycache__/kmod.blas-*.nbc"))        # compiled after a quick load
    patched = (b"shadelab._lazy_libraries", b"shadelab._startup", b"_stand_in_envs")   # a patch pickled by value
    assert written and not any(m in f.read_bytes() for f in written for m in patched)
    assert second["hits"]["blas"] >= 1 and second["gc"] == [False, True]     # `twice` compiles
    third = _run(QUICK.replace("t = kmod.twice(5)", "t = 24.0"), tmp_path, cwd=tmp_path)   # no `twice`
    assert third["gc"] == [False, False] and third["parsed"] == [0, 0]       # nothing compiled at all
    eager = _run(EAGER, tmp_path, cwd=tmp_path)     # njit("signature") compiles at once, not on a call
    assert eager == {"gc": [False, True], "g": 20.0, "stand_ins_left": 0}


def test_elf_symbols_are_the_defined_symbols_numba_lists():
    import llvmlite.binding as ll
    from numba import njit
    from shadelab._lazy_libraries import elf_defined_symbols

    @njit
    def f(n):
        a = np.empty(n)
        a[:] = 2.0
        return a.sum()

    assert f(3) == 6.0
    cres = next(iter(f.overloads.values()))
    name, kind, (obj, bitcode) = cres.library.serialize_using_object_code()
    assert kind == "object"
    elf = elf_defined_symbols(obj)
    if obj[:4] != b"\x7fELF":
        assert elf is None
        return
    mod = ll.parse_bitcode(bitcode)
    listed = {g.name for gs in (mod.functions, mod.global_variables) for g in gs if not g.is_declaration}
    assert cres.fndesc.llvm_func_name in elf and cres.fndesc.llvm_cpython_wrapper_name in elf
    assert elf <= listed                  # never claims a symbol Numba would not
    external = {fn.name for fn in mod.functions if not fn.is_declaration and fn.linkage != ll.Linkage.internal
                and fn.linkage != ll.Linkage.private}
    assert external <= elf
    assert elf_defined_symbols(b"not an object file") is None
    assert elf_defined_symbols(obj[:40]) is None


HELPERS = textwrap.dedent("""
    from numba import njit, prange

    @njit(cache=True, inline="always")
    def square(x):
        return x * x

    @njit(cache=True, inline="always")
    def plus_square(x, y):            # an inlined helper calling another
        return x + square(y)

    @njit(parallel=True, cache=True)
    def kernel(a):                    # the kind the command calls: loaded from the cache when warm
        out = a.copy()
        for i in prange(a.size):
            out[i] = plus_square(a[i], a[i])
        return out
""")

# the helpers' module is named inside the shadelab package, as _lazy_helpers only treats those
LAZY = """
import json, sys, importlib.util
from shadelab._startup import fast_cache_loads
assert fast_cache_loads()
spec = importlib.util.spec_from_file_location("shadelab._helpers_for_test", sys.argv[1] + "/hmod.py")
hmod = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = hmod
spec.loader.exec_module(hmod)
import numpy as np
kinds = lambda: [type(hmod.square).__name__, type(hmod.plus_square).__name__]
at_import = kinds()
out = hmod.kernel(np.arange(4.0))
after_kernel = kinds()
direct = hmod.plus_square(2.0, 3.0)              # a helper called from Python
from numba.np.ufunc import parallel
print(json.dumps({"at_import": at_import, "after_kernel": after_kernel, "out": out.tolist(), "direct": direct,
                  "hits": sum(hmod.kernel.stats.cache_hits.values()), "kernel": type(hmod.kernel).__name__,
                  "mp": "multiprocessing.synchronize" in sys.modules, "layer": parallel.threading_layer()}))
"""


def test_inlined_helpers_get_their_dispatcher_before_a_compile_and_never_for_a_cache_load(tmp_path):
    (tmp_path / "hmod.py").write_text(HELPERS)
    cold = _run(LAZY, tmp_path, cwd=tmp_path)        # kernel compiles: the helpers must be real by then
    warm = _run(LAZY, tmp_path, cwd=tmp_path)        # kernel from the cache: the helpers stay stand-ins
    for r in (cold, warm):
        assert r["out"] == [0.0, 2.0, 6.0, 12.0] and r["direct"] == 11.0
        assert r["at_import"] == ["_LazyDispatcher", "_LazyDispatcher"] and r["kernel"] == "CPUDispatcher"
        assert not r["mp"] and r["layer"]            # threads launched under a threading lock
    assert cold["hits"] == 0 and cold["after_kernel"] == ["CPUDispatcher", "CPUDispatcher"]
    assert warm["hits"] == 1 and warm["after_kernel"] == ["_LazyDispatcher", "_LazyDispatcher"]
    off = _run(LAZY.replace("assert fast_cache_loads()", "pass"), tmp_path, cwd=tmp_path)
    assert off["at_import"] == ["CPUDispatcher", "CPUDispatcher"] and off["out"] == cold["out"]
