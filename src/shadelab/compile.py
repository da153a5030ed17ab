"""Compiling the kernels: once per machine, said out loud, and ahead of time when asked.

Numba compiles a kernel on its first call and keeps it in its on-disk cache (``cache=True``), so
only the very first render on a machine (or after an upgrade) pays for it.  This module makes that
visible and controllable, with Numba's public API only:

- ``ensure_compiled()`` (called by the first render of a process) compiles or loads every kernel
  the renderer calls, by ``Dispatcher.compile(signature)``, with the signatures of KERNELS; when that
  finds the cache cold it says so on stderr, with progress, so a first run is never silent.
- ``compile_all(jobs)`` (``shadelab compile``, and a first render that finds the cache cold) builds
  the kernels in `jobs` child processes (each writes its own kernels' cache files), and
  ``cache_location()`` says where the cache went: for containers, CI images and cluster workers.

The signatures are those of the real calls: the example structures below have the same types as
what pipeline.py passes (tests/test_compile.py checks that a render of every mode adds none).
"""
from __future__ import annotations

import sys
import threading
import time

import numpy as np

#: the kernels a render calls, in pipeline order; the Fragments ones (tests, reference rasterizer)
#: come last and are compiled by ensure_compiled only when asked for
RENDER_KERNELS = ("transform_vertices", "prepare_faces", "snap_vertices", "count_slots", "emit_triangles",
                  "count_bins", "fill_bins", "light_points", "render_tiles", "resolve")
FRAGMENT_KERNELS = ("raster_fragments", "shade_fragments")
KERNELS = RENDER_KERNELS + FRAGMENT_KERNELS

_ready: set[str] = set()
_lock = threading.Lock()


#: Target.terms of a plain render: no columns
NO_TERMS = np.zeros((1, 0), np.float32)


def _examples() -> dict:
    """Example arguments of every kernel, of the very types pipeline.py passes (tiny arrays)."""
    from . import kernels as K
    i4, i8 = np.int32, np.int64
    z = np.zeros
    geom = K.Geometry(vtx=z((1, K.VTX_FIELDS)), vert_obj=z(1, i4), vert_mat=z(1, i4), fc=z((1, K.FC_FIELDS), i4))
    look = K.Look(materials=z((1, K.MAT_FIELDS)), lights=z((1, 1, K.LIGHT_FIELDS)), objs=z((1, K.OBJ_FIELDS)),
                  params=z(K.PARAM_FIELDS), tex_data=z((1, 3), np.float32), tex_info=z((1, 3), i8))
    screen = K.Screen(sv=z((1, 4)), tv=z((1, 3), i4), face=z(1, i4), clip_index=z(1, i4), clip_bary=z((1, 3, 3)))
    bins = K.Bins(bounds=z((1, 4), i4), starts=z(2, i8), items=z(1, i4), tiles_x=1, tiles_y=1, order=z((1, 1), i8))
    lit = z((1, 1, K.LIT_FIELDS))
    frame = (geom, look, lit)
    color, face = z((1, 1, 3), np.float32), z((1, 1), i4)
    target = K.Target(color=color, face=face, background=z(3), final=True, terms=NO_TERMS)
    src = (z((1, 3)), z((1, 3)), z((1, 4)), z((1, 2)), z(1, i4))
    code, pairs, share = z(1, i4), z((1, 2), i8), (z(3, i8), 0, 1)
    frags = (face, z((1, 1, 3), np.float32), z((1, 1), np.float32))
    return {
        "transform_vertices": (src, z((4, 4, 4)), 0, 0, (z((1, 4)), geom, z((1, 3))), share),
        "prepare_faces": (z((1, 3), i8), z(1, i4), 0, (0, 0), (True, True, z((1, 3))), geom, share),
        "snap_vertices": (z((1, 4)), (1, 1), code, z((1, 4)), share),
        "count_slots": (geom.fc, z(1, i8), code, pairs, share),
        "emit_triangles": (z((1, 4)), geom.fc, z(1, i8), code, (1, 1), pairs, screen, share),
        "count_bins": (screen, (1, 1), 1, z((1, 4), i4), z((1, 1), i8), share),
        "fill_bins": (z((1, 4), i4), 1, z((1, 1), i8), z(1, i4), share),
        "light_points": (geom, look, 0, lit, share),
        "render_tiles": (frame, screen, bins, target, share),
        "resolve": (color, face, z(3), 1, color, share),
        "raster_fragments": (screen, bins, frags, share),
        "shade_fragments": (frame, frags[:2], color, share),
    }


def signature(name: str, examples: dict | None = None) -> tuple:
    """The argument types of kernel `name` as pipeline.py calls it (numba.typeof of each)."""
    from numba import typeof
    return tuple(typeof(a) for a in (examples or _examples())[name])


def compile_kernel(name: str, examples: dict | None = None) -> float:
    """Compile (or load from the cache) kernel `name` for its signature; returns the seconds taken."""
    from . import kernels as K
    start = time.perf_counter()
    getattr(K, name).compile(signature(name, examples))
    return time.perf_counter() - start


def ensure_compiled(names=RENDER_KERNELS, out=None) -> None:
    """Every kernel in `names` compiled or loaded in this process.

    The first one tells whether the cache is warm (its dispatcher's cache_misses; Numba's public
    ``Dispatcher.stats``).  When it is cold, the
    rest are compiled ahead in child processes, one per core (compile_all), which write the cache;
    this process then loads them.  With a cold cache, what is happening and the progress go to `out`
    (stderr), with a line at least every HEARTBEAT seconds; a warm one says nothing."""
    with _lock:
        todo = [n for n in names if n not in _ready]
        if not todo:
            return
        out = out or sys.stderr
        start = time.perf_counter()
        examples = _examples()
        from . import kernels as K
        compile_kernel(todo[0], examples)
        _ready.add(todo[0])
        rest = todo[1:]
        if not rest:
            return
        jobs = min(len(rest), _cores())
        cold = sum(getattr(K, todo[0]).stats.cache_misses.values()) > 0
        if cold:
            print("shadelab: compiling the CPU kernels; this happens once, later runs load them from "
                  f"the cache (`shadelab compile` builds them ahead): {len(rest)} more on {jobs} "
                  f"{'processes' if jobs > 1 else 'process'}", file=out, flush=True)
            if jobs > 1:
                try:
                    compile_all(jobs, out, rest)
                except (OSError, RuntimeError) as e:      # no child processes here: compile below
                    print(f"shadelab:   (compiling in this process instead: {e})", file=out, flush=True)
        with _heartbeat(out, start, cold):
            for name in rest:
                compile_kernel(name, examples)
                _ready.add(name)
        if cold:
            print(f"shadelab: kernels ready in {time.perf_counter() - start:.0f} s (cache: {cache_location()})",
                  file=out, flush=True)


#: while compiling, a line at least this often (seconds)
HEARTBEAT = 3.0


class _heartbeat:
    """A thread that prints the elapsed time every HEARTBEAT seconds until the block ends, when `on`
    (a cold cache): a long compile is never silent."""

    def __init__(self, out, start: float, on: bool = True):
        self.out, self.start, self.on, self.done = out, start, on, threading.Event()

    def _run(self):
        while not self.done.wait(HEARTBEAT):
            print(f"shadelab:   ... {time.perf_counter() - self.start:.0f} s", file=self.out, flush=True)

    def __enter__(self):
        if self.on:
            self.thread = threading.Thread(target=self._run, daemon=True)
            self.thread.start()
        return self

    def __exit__(self, *exc):
        self.done.set()
        if self.on:
            self.thread.join()


def _cores() -> int:
    from .threads import count
    return count()


#: rough compile seconds of the big kernels (bm_compile.py), to share them out evenly; others ~1
_COST = {"render_tiles": 22.0, "light_points": 8.0, "emit_triangles": 2.5, "shade_fragments": 2.0}


def compile_all(jobs: int | None = None, out=None, names=KERNELS) -> list[tuple[str, float]]:
    """Build the kernels `names` into the on-disk cache, shared among `jobs` child processes (default:
    one per core; each runs ``python -m shadelab.compile NAME...`` and writes its kernels' cache
    files).  Returns (kernel, seconds), process by process; progress goes to `out`."""
    import subprocess
    out = out or sys.stderr
    names = list(names)
    jobs = max(1, min(jobs or _cores(), len(names)))
    order = sorted(names, key=lambda n: -_COST.get(n, 1.0))
    groups, load = [[] for _ in range(jobs)], [0.0] * jobs
    for name in order:                  # the biggest first, each to the least loaded process
        i = load.index(min(load))
        groups[i].append(name)
        load[i] += _COST.get(name, 1.0)
    start = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-m", "shadelab.compile", *g], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for g in groups]
    done = []
    with _heartbeat(out, start):
        for group, proc in zip(groups, procs):
            for line in proc.stdout:
                name, seconds = line.split()
                done.append((name, float(seconds)))
                print(f"shadelab:   [{len(done)}/{len(order)}] {name} ({float(seconds):.1f} s)", file=out,
                      flush=True)
            if proc.wait() != 0:
                tail = proc.stderr.read().strip().splitlines()[-1:]
                raise RuntimeError(f"compiling {' '.join(group)} failed: {' '.join(tail)}")
    return done


def _main(names: list[str]) -> int:
    """``python -m shadelab.compile NAME...``: compile those kernels, a line each (name, seconds)."""
    examples = _examples()
    for name in names:
        print(name, f"{compile_kernel(name, examples):.2f}", flush=True)
    return 0


def cache_location() -> str:
    """The folder where Numba keeps shadelab's compiled kernels (NUMBA_CACHE_DIR when set, else the
    package's __pycache__ when writable, else a per-user folder): Numba's own ``Dispatcher.stats``."""
    from . import kernels as K
    return K.transform_vertices.stats.cache_path

if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
