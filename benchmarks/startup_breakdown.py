#!/usr/bin/env python
"""Where a fresh ``shadelab render`` process spends its time, phase by phase.

    python benchmarks/startup_breakdown.py SCENE [-o OUT.png] [-n RUNS] [-- extra CLI args]

Each run is a fresh child process that runs the real command line (shadelab.cli.main, then a
fast exit like the console script, shadelab.cli.entry) with timing hooks: the first import of
numpy, numba, Pillow and shadelab's own modules, Scene.load, the mesh file, ensure_compiled's own
work (the kernels' signatures), each Numba kernel's cache load (Dispatcher.compile; the first also
pays Numba's one-time set-up), the frame itself, the PNG's pixel conversion, encode and write.  Interpreter start (to the child's first line) and
exit (after its last) are taken from the parent's wall clock.  Times are exclusive (a hooked
phase nested in another is subtracted from it); "other" is whatever no hook covered.
The table gives the median and the minimum over the runs.  Child processes inherit this
process's environment (set PYTHONPATH to time a source tree).  The cache should be warm (one
untimed run first, which compiles the kernels if it is not): a cache miss is timed as a "load".
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

CHILD = r'''
import json, os, sys, time
W0 = time.time()
T0 = time.perf_counter()
_clock = time.perf_counter
events = []          # (name, exclusive seconds)
_stack = []          # [start, nested seconds]


class _Timed:
    __slots__ = ("name", "t", "nested")

    def __init__(self, name):
        self.name = name

    def __enter__(self):
        self.t = _clock()
        _stack.append(self)
        self.nested = 0.0

    def __exit__(self, *exc):
        dt = _clock() - self.t
        _stack.pop()
        if _stack:
            _stack[-1].nested += dt
        events.append((self.name, dt - self.nested))


def wrap(owner, attr, name):
    fn = getattr(owner, attr)

    def timed(*a, **k):
        with _Timed(name(a) if callable(name) else name):
            return fn(*a, **k)
    timed.__wrapped__ = fn
    setattr(owner, attr, timed)


# --- module hooks: time the first import of chosen modules; patch functions once a module exists
import importlib.abc, importlib.machinery
IMPORTS = {"numpy": "import numpy", "numba": "import numba", "PIL.Image": "import Pillow (PIL.Image)",
           "PIL.PngImagePlugin": "import Pillow (PIL.Image)", "shadelab": "import shadelab (own modules)"}
PATCHES = {}


def patch_later(module, fn):
    PATCHES.setdefault(module, []).append(fn)


class _Loader(importlib.abc.Loader):
    def __init__(self, inner, name):
        self.inner, self.name = inner, name

    def create_module(self, spec):
        return self.inner.create_module(spec)

    def exec_module(self, module):
        label = IMPORTS.get(self.name) or ("import shadelab (own modules)" if self.name.startswith("shadelab")
                                           else None)
        if label:
            with _Timed(label):
                self.inner.exec_module(module)
        else:
            self.inner.exec_module(module)
        for fn in PATCHES.pop(self.name, ()):
            fn(module)


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name not in IMPORTS and name not in PATCHES and not name.startswith("shadelab"):
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path, target)
        if spec is not None and spec.loader is not None and hasattr(spec.loader, "exec_module"):
            spec.loader = _Loader(spec.loader, name)
        return spec


sys.meta_path.insert(0, _Finder())

loads = []
compiled = []       # kernels that were compiled, not loaded (a cold or stale cache)


def _dispatcher(m):
    fn = m.Dispatcher.compile

    def compile(self, sig):
        first = not loads
        loads.append(self.py_func.__name__)
        misses = sum(self.stats.cache_misses.values())
        with _Timed("first kernel load (+ Numba set-up)" if first else "other kernel loads"):
            result = fn(self, sig)
        if sum(self.stats.cache_misses.values()) > misses:
            compiled.append(self.py_func.__name__)
        return result
    m.Dispatcher.compile = compile


patch_later("numba.core.dispatcher", _dispatcher)
patch_later("shadelab.scene", lambda m: wrap(m.Scene, "load", "Scene.load (scene file)"))
patch_later("shadelab.io.meshes", lambda m: wrap(m, "_load_uncached", "mesh file"))
patch_later("shadelab.pipeline", lambda m: wrap(m, "render", "frame (kernels running, Python glue)"))
patch_later("shadelab.compile", lambda m: wrap(m, "ensure_compiled", "ensure_compiled (signatures)"))
patch_later("shadelab.conventions", lambda m: wrap(m, "to_png_bytes", "to 8-bit pixels"))
patch_later("shadelab.io.images", lambda m: wrap(m, "write_png", "PNG encode + write"))

args = json.loads(sys.argv[1])
T1 = _clock()
import shadelab.cli as cli
code = cli.main(args)
T2 = _clock()
total = T2 - T0
out = {}
for name, dt in events:
    out[name] = out.get(name, 0.0) + dt
out["other (Python glue, argparse, imports not listed)"] = total - sum(out.values())
sys.stdout.write(json.dumps({"phases": out, "loads": loads, "compiled": compiled, "code": code, "w0": W0,
                             "w1": time.time()}) + "\n")
sys.stdout.flush()
os._exit(code)
'''

ORDER = ["interpreter start (to first line)", "import numpy", "import numba", "import Pillow (PIL.Image)",
         "import shadelab (own modules)", "Scene.load (scene file)", "mesh file", "ensure_compiled (signatures)",
         "first kernel load (+ Numba set-up)", "other kernel loads", "frame (kernels running, Python glue)",
         "to 8-bit pixels", "PNG encode + write", "other (Python glue, argparse, imports not listed)",
         "process exit (after last line)"]


def run(cli_args, runs=5, cwd=None, env=None):
    """[{phase: seconds}] for `runs` fresh processes, plus the kernels loaded (names, in order)."""
    results, loads = [], []
    env = dict(os.environ if env is None else env)
    env.pop("PYTHONDONTWRITEBYTECODE", None)   # .pyc files, as an installed package has them
    for _ in range(runs):
        w0 = time.time()
        r = subprocess.run([sys.executable, "-c", CHILD, json.dumps(cli_args)], cwd=cwd, env=env,
                           capture_output=True, text=True)
        w1 = time.time()
        if r.returncode != 0 or not r.stdout.strip():
            raise SystemExit(f"breakdown run failed ({r.returncode}): {r.stderr.strip()[-2000:]}")
        d = json.loads(r.stdout.strip().splitlines()[-1])
        ph = {"interpreter start (to first line)": d["w0"] - w0, **d["phases"],
              "process exit (after last line)": w1 - d["w1"]}
        ph["whole process (wall)"] = w1 - w0
        if d["compiled"]:
            raise SystemExit(f"a run compiled {', '.join(d['compiled'])} (the cache was cold or stale: "
                             "kernels.py changed?); warm it and run again")
        results.append(ph)
        loads = d["loads"]
    return results, loads


def table(results, loads) -> str:
    keys = [k for k in ORDER if any(k in r for r in results)]
    keys += [k for k in results[0] if k not in keys and k != "whole process (wall)"] + ["whole process (wall)"]
    lines = [f"  {'phase':<52}{'median ms':>10}{'min ms':>9}", "  " + "-" * 71]
    for k in keys:
        vals = [r.get(k, 0.0) * 1e3 for r in results]
        label = k + (f" ({len(loads) - 1})" if k == "other kernel loads" else "")
        if k == "whole process (wall)":
            lines.append("  " + "-" * 71)
        lines.append(f"  {label:<52}{statistics.median(vals):>10.1f}{min(vals):>9.1f}")
    lines.append(f"  kernels loaded from Numba's cache, in order: {', '.join(loads)}")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("scene")
    p.add_argument("-o", "--output", default="breakdown.png")
    p.add_argument("-n", "--runs", type=int, default=7)
    p.add_argument("extra", nargs="*", help="more shadelab render arguments (after --)")
    a = p.parse_args(argv)
    cli = ["render", a.scene, "-o", a.output, *a.extra]
    try:
        run(cli, 1)                              # warm: Numba cache, page cache
    except SystemExit:
        pass                                     # it compiled: the cache is warm now
    results, loads = run(cli, a.runs)
    print(f"fresh `shadelab render {' '.join(cli[1:])}`, {a.runs} runs:")
    print(table(results, loads))
    return 0


if __name__ == "__main__":
    sys.exit(main())
