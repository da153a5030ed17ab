#!/usr/bin/env python
"""How long compiling the CPU kernels takes: each kernel in a fresh cache, then loading them all.

    python benchmarks/bm_compile.py               # one process compiles, a second loads, then compile_all
    python benchmarks/bm_compile.py --jobs 0      # without compile_all

Every measurement runs in a child process whose NUMBA_CACHE_DIR is a fresh temporary folder, set
in its environment before anything imports numba (this process imports neither numba nor
shadelab):

1. compile: shadelab.compile.compile_kernel(name) for each kernel of shadelab.compile.KERNELS and
   its parts (compile.plan: a part before the kernels that call it, on a row of its own), one
   process; the first row also pays Numba's one-time set-up, and a small @njit helper (claim,
   edge, ...) is compiled with the first kernel that calls it;
2. load: a second process with the same cache folder loads the kernels (every one a cache hit);
3. --jobs N (default: the usable cores; 0: skip): shadelab.compile.compile_all(N), what `shadelab
   compile` and a cold first render run, in another fresh folder (N processes).

The children run this checkout's src/ (first on their PYTHONPATH; --src picks another tree, ''
the installed shadelab). Do not run it beside another benchmark: it keeps a core busy.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from importlib import metadata

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.normpath(os.path.join(HERE, "..", "src"))
sys.path.insert(0, HERE)
from _common import source_state  # noqa: E402  (NumPy only: shadelab is imported in the children)


# ------------------------------------------------------------------------------------------- child
def child(mode: str, jobs: int) -> None:
    """Runs in the child process (NUMBA_CACHE_DIR already set); prints one JSON line."""
    t0 = time.perf_counter()
    import numba
    from shadelab import compile as C
    from shadelab import kernels as K
    result = {"import_s": time.perf_counter() - t0, "cache_dir": numba.config.CACHE_DIR,
              "shadelab": os.path.dirname(C.__file__)}
    try:
        import llvmlite.binding as ll
        ll.initialize_native_target()
        result["cpu"] = ll.get_host_cpu_name()
    except Exception:  # noqa: BLE001 - only reported
        result["cpu"] = "unknown"
    if mode == "jobs":
        t = time.perf_counter()
        with open(os.devnull, "w") as quiet:
            done = C.compile_all(jobs, out=quiet)
        result["kernels"] = [[n, s] for n, s in done]
        result["total_s"] = time.perf_counter() - t
    else:
        examples = C._examples() if hasattr(C, "_examples") else None
        rows, misses = [], 0
        # compiling: each part (compile.PARTS) before the kernels that call it, a row of its own;
        # loading: the kernels alone (their cache files hold their parts)
        names = list(C.plan(C.KERNELS)) if mode == "compile" and hasattr(C, "plan") else C.KERNELS
        t = time.perf_counter()
        for name in names:
            rows.append([name, C.compile_kernel(name, examples)])
            misses += sum(getattr(K, name).stats.cache_misses.values())
        result["total_s"] = time.perf_counter() - t
        result["kernels"] = rows
        result["cache_misses"] = misses
    result["cache_location"] = C.cache_location()
    print(json.dumps(result), flush=True)


# ------------------------------------------------------------------------------------------ parent
def run_child(mode: str, cache_dir: str, jobs: int = 1) -> dict:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    t = time.perf_counter()
    r = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", mode, "--jobs", str(jobs)],
                       env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode != 0 or not r.stdout.strip():
        raise SystemExit(f"the {mode} child failed ({r.returncode}):\n{r.stderr.strip()[-3000:]}")
    out = json.loads(r.stdout.strip().splitlines()[-1])
    out["wall_s"] = wall
    if os.path.abspath(out["cache_dir"] or "") != os.path.abspath(cache_dir):
        raise SystemExit(f"the {mode} child used the cache {out['cache_dir']!r}, not {cache_dir!r}")
    return out


def folder_size(path: str) -> tuple[int, int]:
    files = size = 0
    for root, _, names in os.walk(path):
        for n in names:
            files += 1
            size += os.path.getsize(os.path.join(root, n))
    return files, size


def version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--jobs", type=int, default=None,
                   help="also time compile_all(N) in a fresh cache (N processes; default: the usable cores; 0: skip)")
    p.add_argument("--src", default=SRC if os.path.isdir(os.path.join(SRC, "shadelab")) else "",
                   help="a source tree for the children's PYTHONPATH (default: this checkout's src/; "
                        "'' for the installed shadelab)")
    p.add_argument("--child", choices=("compile", "load", "jobs"), help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child:
        child(a.child, a.jobs)
        return 0
    if a.src:
        os.environ["PYTHONPATH"] = os.pathsep.join([os.path.abspath(a.src)] + [
            x for x in os.environ.get("PYTHONPATH", "").split(os.pathsep) if x])
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    load = f"{os.getloadavg()[0]:.1f}" if hasattr(os, "getloadavg") else "?"
    if a.jobs is None:
        a.jobs = usable
    print(f"# bm_compile: python {platform.python_version()}, numba {version('numba')}, llvmlite "
          f"{version('llvmlite')}, numpy {version('numpy')}; {os.cpu_count()} CPUs ({usable} usable); "
          f"{source_state()}; load average {load}")

    tmp = tempfile.mkdtemp(prefix="shadelab-bm-compile-")
    try:
        cache = os.path.join(tmp, "cache")
        os.mkdir(cache)
        first = run_child("compile", cache)
        files, size = folder_size(cache)
        again = run_child("load", cache)
        print(f"# cpu {first['cpu']}; shadelab from {first['shadelab']}; fresh NUMBA_CACHE_DIR per run")
        print()
        w = max(len(n) for n, _ in first["kernels"]) + 2
        print(f"{'kernel':<{w}}{'compile s':>10}{'load s':>9}")
        print("-" * (w + 19))
        loads = dict((n, s) for n, s in again["kernels"])
        for name, s in first["kernels"]:
            load_s = f"{loads[name]:>9.3f}" if name in loads else f"{'(part)':>9}"
            print(f"{name:<{w}}{s:>10.2f}{load_s}")
        print("-" * (w + 19))
        print(f"{'total':<{w}}{first['total_s']:>10.2f}{again['total_s']:>9.3f}")
        print()
        print(f"compile, one process: {first['total_s']:.1f} s for {len(first['kernels'])} kernels "
              f"(the process {first['wall_s']:.1f} s, importing shadelab.kernels {first['import_s']:.2f} s); "
              f"cache {files} files, {size / 2 ** 20:.1f} MiB")
        print(f"load, a second process: {again['total_s']:.3f} s (the process {again['wall_s']:.1f} s), "
              f"{again['cache_misses']} cache misses")
        if a.jobs:
            cache_j = os.path.join(tmp, "cache-jobs")
            os.mkdir(cache_j)
            par = run_child("jobs", cache_j, a.jobs)
            slowest = max(par["kernels"], key=lambda r: r[1])
            print(f"compile_all({a.jobs}) (shadelab compile -j {a.jobs}), fresh cache: {par['total_s']:.1f} s "
                  f"(the process {par['wall_s']:.1f} s; slowest kernel {slowest[0]} {slowest[1]:.1f} s)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
