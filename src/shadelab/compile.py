"""Compiling the kernels: once per machine, said out loud, and ahead of time when asked.

Numba compiles a kernel on its first call and keeps it in its on-disk cache (``cache=True``), so
only the very first render on a machine (or after an upgrade) pays for it.  This module makes that
visible and controllable, with Numba's public API only:

- ``ensure_compiled()`` (called by the first render of a process) compiles or loads every kernel
  the renderer calls, by ``Dispatcher.compile(signature)``, with the signatures of KERNELS; when that
  finds the cache cold it says so on stderr, with progress, so a first run is never silent.
- ``compile_all(jobs)`` (``shadelab compile``, and a first render that finds the cache cold) builds
  the kernels in `jobs` child processes, the big ones' parts (PARTS) first: a kernel compiled after
  its parts loads them from the cache (Numba looks there for a called kernel too), so the work
  spreads over the cores and nothing is compiled twice.  ``cache_location()`` says where the cache
  went: for containers, CI images and cluster workers.

The signatures are those of the real calls: the example structures below have the same types as
what pipeline.py passes, and the parts' examples those of their callers' calls (tests/test_compile.py
checks that a render of every mode adds none, to the kernels or to the parts).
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

#: what a kernel calls that is compiled before it, on its own: Numba's Dispatcher.compile looks in
#: the on-disk cache for a called kernel too, so a caller compiled after its parts (in any process)
#: loads them instead of compiling them again.  The parts (shade_points: the lighting; color_samples:
#: the pixel paths; raster_tile, tile_samples) are the biggest pieces of the big kernels, so split out they spread
#: a cold compile over the cores (compile_all) and are compiled once, not once per caller.
PARTS = {"shade_points": ("light_rows", "shading_normals", "view_vectors", "_light_columns", "_point_columns"),
         "raster_tile": (), "color_samples": ("shade_points",),
         "light_points": ("shade_points",), "tile_samples": ("raster_tile",),
         "render_tiles": ("color_samples", "tile_samples"),
         "raster_fragments": ("raster_tile",), "shade_fragments": ("color_samples",)}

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
    u, f3 = np.uint64(0), (0.0, 0.0, 0.0)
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
        "claim": (share, 0),
        "raster_fragments": (screen, bins, frags, share),
        "shade_fragments": (frame, frags[:2], color, share),
        # the parts (PARTS), with the types of their callers' calls
        "shade_points": (z(1), u, look, z((1, 1))),
        "light_rows": (z(1), (u, u), (0.0, f3, f3, f3, (0.0, 0.0), 0.0), (0.0, False, False, 0)),
        "shading_normals": (z(1), (u, u), 0, look.tex_data, look.tex_info, (False, 0)),
        "view_vectors": (z(1), (u, u), f3, (False, False, 0)),
        "_light_columns": (z(1), (u, u), (0, 0, False, False, 0), ((f3, f3, f3), (f3, f3, f3)), z((1, 1))),
        "_point_columns": (z(1), (u, u), ((f3, f3, f3, f3), f3), (False, False, 0, 0), z((1, 1))),
        "color_samples": (z(1), (u, u), frame, z(1), z((1, 1))),
        "raster_tile": (screen, bins, 0, (1, 1), (z(1), z(1, i4))),
        "tile_samples": (0, (screen, bins), target, 0.0, (z(1), z(1, i4), z(1, i4), z(1), z((1, 14)), z(1, i4))),
    }


def plan(names) -> dict[str, tuple[str, ...]]:
    """The kernels `names` and the parts they call (PARTS, transitively), each with the parts it
    waits for, parts first (a dict in an order that compiles each after its parts)."""
    out: dict[str, tuple[str, ...]] = {}

    def add(name):
        if name not in out:
            for part in PARTS.get(name, ()):
                add(part)
            out[name] = PARTS.get(name, ())
    for name in names:
        add(name)
    return out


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

    A small kernel (CHECK) tells quickly whether the cache is warm (its dispatcher's cache_misses;
    Numba's public ``Dispatcher.stats``): every kernel is in one source file, whose change
    invalidates them all.  When it is cold, the kernels are compiled ahead in child processes, one
    per core (compile_all), which write the cache; this process then loads them.  With a cold
    cache, what is happening and the progress go to `out` (stderr), with a line at least every
    HEARTBEAT seconds; a warm one says nothing, unless loading takes over LATE seconds (a cache
    that holds only some kernels: the others compile here), when it says so then."""
    with _lock:
        todo = [n for n in names if n not in _ready]
        if not todo:
            return
        out = out or sys.stderr
        start = time.perf_counter()
        examples = _examples()
        from . import kernels as K
        compile_kernel(CHECK, examples)
        cold = sum(getattr(K, CHECK).stats.cache_misses.values()) > 0
        jobs = min(len(todo), _cores())
        built = False
        if cold:
            print("shadelab: compiling the CPU kernels; this happens once, later runs load them from "
                  f"the cache (`shadelab compile` builds them ahead): {len(plan(todo))} kernels on {jobs} "
                  f"{'processes' if jobs > 1 else 'process'}", file=out, flush=True)
            if jobs > 1:
                try:
                    compile_all(jobs, out, todo)
                    built = True
                except (OSError, RuntimeError) as e:      # no child processes here: compile below
                    print(f"shadelab:   (compiling in this process instead: {e})", file=out, flush=True)
        with _heartbeat(out, start, late=0.0 if cold else LATE) as beat:   # load them (or compile: parts first)
            for name in (plan(todo) if cold and not built else todo):
                compile_kernel(name, examples)
                _ready.add(name)
        if cold or beat.spoke:
            print(f"shadelab: kernels ready in {time.perf_counter() - start:.0f} s (cache: {cache_location()})",
                  file=out, flush=True)


#: the small kernel whose cache entry says whether the cache is warm
CHECK = "claim"
#: while compiling, a line at least this often (seconds)
HEARTBEAT = 3.0
#: a warm start that is still loading after this long is compiling what the cache lacks: said then
LATE = 2.0


class _heartbeat:
    """A thread that prints the elapsed time every HEARTBEAT seconds until the block ends: a long
    compile is never silent.  late > 0: silent for that long first, then it says that kernels are
    compiling (spoke), then the heartbeat; a block that ends sooner says nothing."""

    def __init__(self, out, start: float, late: float = 0.0):
        self.out, self.start, self.late, self.done, self.spoke = out, start, late, threading.Event(), False

    def _run(self):
        if self.late > 0:
            if self.done.wait(self.late):
                return
            self.spoke = True
            print("shadelab: compiling the CPU kernels that the cache lacks; this happens once", file=self.out,
                  flush=True)
        while not self.done.wait(HEARTBEAT):
            print(f"shadelab:   ... {time.perf_counter() - self.start:.0f} s", file=self.out, flush=True)

    def __enter__(self):
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.done.set()
        self.thread.join()


def _cores() -> int:
    from .threads import count
    return count()


#: rough compile seconds of each kernel on its own, its parts (PARTS) already built (bm_compile.py);
#: others ~1.  They decide which ready kernel a free process takes: the longest chain first.
_COST = {"light_rows": 8.0, "shading_normals": 3.0, "view_vectors": 2.0, "_light_columns": 3.0,
         "_point_columns": 2.0, "shade_points": 10.0, "color_samples": 12.0, "render_tiles": 9.0, "raster_tile": 11.0,
         "tile_samples": 5.0,
         "light_points": 12.0, "emit_triangles": 3.0, "shade_fragments": 3.0, "raster_fragments": 2.0}


def _chains(todo: dict[str, tuple[str, ...]]) -> dict[str, float]:
    """Each kernel's cost plus that of the longest chain of kernels that wait for it (its priority)."""
    chain: dict[str, float] = {}
    for name in reversed(list(todo)):        # (plan order: a kernel after its parts)
        after = [chain[n] for n, parts in todo.items() if name in parts]
        chain[name] = _COST.get(name, 1.0) + max(after, default=0.0)
    return chain


def compile_all(jobs: int | None = None, out=None, names=KERNELS) -> list[tuple[str, float]]:
    """Build the kernels `names` and their parts (plan) into the on-disk cache, in `jobs` child
    processes (default: one per core).  Each child runs ``python -m shadelab.compile`` and compiles
    the kernels it is sent, a name a line; a free child gets the ready kernel (its parts built) with
    the longest chain behind it.  Returns (kernel, seconds) in the order they finished; progress
    goes to `out`."""
    import queue
    import subprocess
    import tempfile
    out = out or sys.stderr
    todo = plan(names)
    chain = _chains(todo)
    jobs = max(1, min(jobs or _cores(), len(todo)))
    errors = [tempfile.TemporaryFile("w+") for _ in range(jobs)]
    procs = [subprocess.Popen([sys.executable, "-m", "shadelab.compile"], stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, stderr=err, text=True) for err in errors]
    lines: queue.Queue = queue.Queue()

    def read(i):
        for line in procs[i].stdout:
            lines.put((i, line))
        lines.put((i, None))
    for i in range(jobs):
        threading.Thread(target=read, args=(i,), daemon=True).start()
    start, done, running, idle = time.perf_counter(), [], {}, list(range(jobs))
    waiting = dict(todo)
    try:
        with _heartbeat(out, start):
            while waiting or running:
                built = {name for name, _ in done}
                ready = sorted((n for n, parts in waiting.items() if built.issuperset(parts)), key=lambda n: -chain[n])
                for name in ready[:len(idle)]:
                    i = idle.pop()
                    del waiting[name]
                    running[i] = name
                    procs[i].stdin.write(name + "\n")
                    procs[i].stdin.flush()
                if not running:
                    raise RuntimeError(f"compiling: parts that never come: {sorted(waiting)}")
                i, line = lines.get()
                if line is None:
                    procs[i].wait()
                    errors[i].seek(0)
                    tail = errors[i].read().strip().splitlines()[-1:]
                    raise RuntimeError(f"compiling {running.get(i, '?')} failed: {' '.join(tail)}")
                name, seconds = line.split()
                done.append((name, float(seconds)))
                del running[i]
                idle.append(i)
                print(f"shadelab:   [{len(done)}/{len(todo)}] {name} ({float(seconds):.1f} s)", file=out, flush=True)
    finally:                                 # idle children end when their stdin closes (not waited
        for i, proc in enumerate(procs):     # for: their cache files are written); busy ones are stopped
            if i in running:
                proc.kill()
                proc.wait()
            proc.stdin.close()
        for err in errors:
            err.close()
    return done


def _main() -> int:
    """``python -m shadelab.compile``: compile the kernels named on standard input, a name a line,
    and answer each with a line (name, seconds)."""
    examples = _examples()
    for name in map(str.strip, sys.stdin):
        if name:
            print(name, f"{compile_kernel(name, examples):.2f}", flush=True)
    return 0


def cache_location() -> str:
    """The folder where Numba keeps shadelab's compiled kernels (NUMBA_CACHE_DIR when set, else the
    package's __pycache__ when writable, else a per-user folder): Numba's own ``Dispatcher.stats``."""
    from . import kernels as K
    return K.transform_vertices.stats.cache_path

if __name__ == "__main__":
    sys.exit(_main())
