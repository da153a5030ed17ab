"""What runs on a worker: render a chunk of jobs, each to NAME.png and then its sidecar NAME.json.

Both files go to a temporary name in DIR (TEMP_PREFIX) and are renamed into place, the sidecar
last, so a job is done exactly when its sidecar exists and holds its key.  The functions here take
and return plain data (tuples, dicts), so that any concurrent.futures.Executor (a local process
pool, Dask) can carry them.
"""
from __future__ import annotations

import json
import os
import threading
import time

from ..errors import ShadelabError

#: the temporary files of a batch in DIR: io.images.write_png's and io.aovs's prefix, also the sidecars'
from ..io.images import TEMP_PREFIX  # noqa: E402  (the prefix of every temporary file shadelab writes)
#: how often a local worker checks that its client is still alive (seconds)
PARENT_POLL = 0.25


def job_spec(job, file: str) -> tuple:
    """What a worker needs of a Job (plain data): index, name, key, values, scene tree, sweep file."""
    return (job.index, job.name, job.key, job.values, job.scene, file)


def sidecar_path(out: str, name: str) -> str:
    return os.path.join(out, name + ".json")


def is_done(out: str, name: str, key: str) -> bool:
    """Whether the job `name` is finished in `out`: its PNG and its sidecar, holding `key`, exist."""
    try:
        with open(sidecar_path(out, name), "rb") as f:
            done = json.load(f).get("key") == key
    except (OSError, ValueError, AttributeError):
        return False
    return done and os.path.isfile(os.path.join(out, name + ".png"))


def render_chunk(specs: list, out: str, backend: str = "cpu", threads: int | None = None, skip_done: bool = False,
                 aovs: tuple = (), aov_format: str = "exr") -> list[tuple[int, str | None, bool]]:
    """Render each job of `specs` (job_spec tuples) into `out`; returns (index, error, retry) per
    job: error None when done, else its one-line message; retry False for a user's mistake
    (ShadelabError: the same every time), True for anything else.  skip_done: a job already
    finished (a chunk run again after its worker died) is not rendered again.  aovs, aov_format:
    per-term images beside each PNG, as `shadelab render --aov` writes them."""
    if threads:
        os.environ["SHADELAB_THREADS"] = str(threads)      # threads.count() reads it per frame
    return [render_job(spec, out, backend, skip_done, aovs, aov_format) for spec in specs]


def render_job(spec: tuple, out: str, backend: str, skip_done: bool = False, aovs: tuple = (),
               aov_format: str = "exr") -> tuple[int, str | None, bool]:
    from ..cli import one_line
    index, name, key, values, tree, file = spec
    if skip_done and is_done(out, name, key):
        return index, None, False
    try:
        write_job(spec, out, backend, aovs, aov_format)
    except ShadelabError as e:
        return index, one_line(str(e)), False
    except Exception as e:  # noqa: BLE001 - out of memory, a full disk, a bug: reported, retried
        return index, one_line(f"{type(e).__name__}: {e}"), True
    return index, None, False


def write_job(spec: tuple, out: str, backend: str, aovs: tuple = (), aov_format: str = "exr") -> None:
    """Render one job as `shadelab render` does (cli.write_render) and write NAME.png (and its
    per-term images NAME.TERM.exr/.npy), then NAME.json {"index", "key", "values", "scene"}."""
    from ..cli import write_render
    from ..scenefile import parse_tree
    index, name, key, values, tree, file = spec
    scene = parse_tree(tree, file, os.path.dirname(os.path.abspath(file)))
    write_render(scene, os.path.join(out, name + ".png"), backend, None, list(aovs), aov_format)
    write_json(sidecar_path(out, name), {"index": index, "key": key, "values": values, "scene": tree})


def write_json(path: str, data) -> None:
    """JSON to a temporary file beside `path`, then renamed onto it (never a partial file): the
    temporary-file-and-rename of every file shadelab writes (io.images.replacing)."""
    from ..io.images import replacing
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    with replacing(path) as tmp, open(tmp, "w", encoding="utf-8") as f:
        f.write(text)


def clean_temp(out: str) -> int:
    """Remove the temporary files a killed run left in `out`; returns how many."""
    n = 0
    try:
        names = os.listdir(out)
    except OSError:
        return 0
    for entry in names:
        if entry.startswith(TEMP_PREFIX) and entry.endswith((".png", ".json", ".exr", ".npy")):
            try:
                os.unlink(os.path.join(out, entry))
                n += 1
            except OSError:
                pass
    return n


def init_local_worker(threads: int | None, backend: str) -> None:
    """A local pool's worker: its kernel threads, the kernels loaded from the cache the client built
    (once per process, not per job), and an exit as soon as its client is gone (a kill -9 of the
    client leaves no worker writing into DIR)."""
    if threads:
        os.environ["SHADELAB_THREADS"] = str(threads)
    _exit_with_parent()
    if backend == "cpu":
        from ..compile import ensure_compiled
        ensure_compiled()


def warm_worker() -> str:
    """Load (or on a cold cache, compile) the CPU kernels in this process; returns the cache folder.
    Run once per machine of a Dask cluster before the jobs (engine.warm_dask)."""
    from ..compile import cache_location, ensure_compiled
    ensure_compiled()
    return cache_location()


def _exit_with_parent() -> None:
    parent = os.getppid()

    def watch():
        while True:
            time.sleep(PARENT_POLL)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="shadelab-parent-watch", daemon=True).start()
