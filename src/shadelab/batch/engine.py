"""Spreading a sweep's jobs over a concurrent.futures.Executor: a local process pool or Dask.

submit() knows nothing of either: it hands chunks of jobs to ``executor.submit(render_chunk, ...)``,
keeps a bounded number of chunks in flight, retries what failed, and when the executor breaks (a
local worker killed) asks `restart` for a new one and sends again what was not finished.  run()
is the whole command: expand, skip the finished (--resume), build the kernel cache once, fan out,
write manifest.json.
"""
from __future__ import annotations

import os
import sys
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, Executor, wait
from typing import Callable

from ..errors import ShadelabError
from .sweep import Job, Sweep, expand, load_sweep
from .worker import clean_temp, init_local_worker, is_done, job_spec, render_chunk, write_json

#: a local worker process is replaced after about this many jobs (whatever memory a long run gathers;
#: its start-up, ~1.5 s here, is then ~1.5 ms a job)
RECYCLE_JOBS = 1000
#: a job whose worker died (killed, out of memory, a crash) this many times fails (as Dask's
#: distributed.scheduler.allowed-failures); these tries are not counted against --retries
LOST_LIMIT = 3
#: the most jobs handed to a worker at once; fewer when the sweep is small (every worker busy to the end)
MAX_CHUNK = 8


def chunk_size_for(jobs: int, parallelism: int) -> int:
    """Jobs sent to a worker at a time: about a quarter of its share, 1 to MAX_CHUNK."""
    return max(1, min(MAX_CHUNK, jobs // (4 * parallelism)))


class Manifest(dict):
    """manifest.json's content ({"jobs": [...], "done": n, "failed": m}), with how this run went:
    ``rendered`` (jobs rendered now), ``skipped`` (finished before, --resume) and ``seconds``."""

    rendered: int = 0
    skipped: int = 0
    seconds: float = 0.0

    @property
    def failed(self) -> list[dict]:
        return [j for j in self["jobs"] if j["status"] == "failed"]


def submit(jobs: list[Job], executor: Executor, out: str, *, file: str = "sweep", backend: str = "cpu",
           retries: int = 2, parallelism: int | None = None, chunk_size: int | None = None,
           threads: int | None = None, skip_done: bool = False, aovs=(), aov_format: str = "exr",
           restart: Callable[[], Executor] | None = None,
           on_result: Callable[[Job, str | None], None] | None = None) -> dict[int, str | None]:
    """Render `jobs` into `out` on `executor`; returns {job index: None (done) or its one-line error}.

    parallelism: how many jobs can run at once (default: the cores here); 2 x that many chunks are
    kept in flight.  A job that fails for a reason other than a ShadelabError (which would fail the
    same way again) is sent again up to `retries` times; one whose worker died, up to LOST_LIMIT
    times (it may be the job that kills its worker).  restart: when the
    executor breaks (BrokenExecutor), a new one from restart() takes over (the jobs that were in
    flight and are not finished go again); without it the broken jobs fail.  aovs, aov_format: the
    per-term images each job writes (expand() must have been given the same: they are in the key)."""
    from ..cli import one_line
    from ..threads import count
    from .sweep import aov_names
    aovs = aov_names(aovs, aov_format)
    os.makedirs(out, exist_ok=True)
    parallelism = max(1, parallelism or count())
    if chunk_size is None:
        chunk_size = chunk_size_for(len(jobs), parallelism)
    by_index = {j.index: j for j in jobs}
    pending = deque(jobs)
    attempts = {j.index: 0 for j in jobs}
    lost = {j.index: 0 for j in jobs}
    results: dict[int, str | None] = {}
    inflight: dict = {}

    def finish(job: Job, error: str | None) -> None:
        results[job.index] = error
        if on_result:
            on_result(job, error)

    def again(job: Job, error: str, retry: bool) -> None:
        if retry and attempts[job.index] < retries:
            attempts[job.index] += 1
            pending.appendleft(job)
        else:
            finish(job, error)

    def lost_(job: Job, error: str) -> None:
        lost[job.index] += 1
        if lost[job.index] < LOST_LIMIT:
            pending.appendleft(job)
        else:
            finish(job, f"its worker died {LOST_LIMIT} times; the last time: {error}")

    def send(chunk: list[Job]) -> None:
        nonlocal executor
        again_ = skip_done or any(attempts[j.index] or lost[j.index] for j in chunk)
        args = ([job_spec(j, file) for j in chunk], out, backend, threads, again_, aovs, aov_format)
        while True:
            try:
                inflight[executor.submit(render_chunk, *args)] = chunk
                return
            except BrokenExecutor:
                if restart is None:
                    raise
                executor = _replace(executor, restart)

    def settle(future, chunk: list[Job]) -> bool:
        """Take a finished chunk's outcome; True when its worker died with the executor broken."""
        try:
            outcome = future.result()
        except Exception as e:  # noqa: BLE001 - the worker died, or the call itself failed
            died = isinstance(e, BrokenExecutor) or type(e).__name__ == "KilledWorker"   # pool / Dask
            error = one_line(f"{type(e).__name__}: {e}")
            for job in reversed(chunk):
                if is_done(out, job.name, job.key):
                    finish(job, None)
                elif died:
                    lost_(job, error)
                else:
                    again(job, error, True)
            return isinstance(e, BrokenExecutor)
        for index, error, retry in reversed(outcome):
            job = by_index[index]
            if error is None:
                finish(job, None)
            else:
                again(job, error, retry)
        return False

    try:
        while pending or inflight:
            while pending and len(inflight) < 2 * parallelism:
                send([pending.popleft() for _ in range(min(chunk_size, len(pending)))])
            done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
            broken = False
            for future in done:
                broken |= settle(future, inflight.pop(future))
            if broken and restart is not None:
                # every other chunk on the broken executor fails too (or has just finished)
                for future in list(inflight):
                    wait([future])
                    settle(future, inflight.pop(future))
                executor = _replace(executor, restart)
    except BaseException:
        for future in inflight:
            future.cancel()
        raise
    return results


def _replace(executor: Executor, restart: Callable[[], Executor]) -> Executor:
    executor.shutdown(wait=False, cancel_futures=True)
    return restart()


def local_executor(workers: int, threads: int | None = None, backend: str = "cpu",
                   recycle_jobs: int = RECYCLE_JOBS, chunk_size: int = 1) -> Executor:
    """A pool of `workers` spawned processes, each replaced after about `recycle_jobs` jobs (Python
    3.11's max_tasks_per_child, counted in chunks of `chunk_size`), each with `threads` kernel
    threads, loading the kernels once when it starts."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    kw = {}
    if sys.version_info >= (3, 11):
        kw["max_tasks_per_child"] = max(1, recycle_jobs // max(1, chunk_size))
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                               initializer=init_local_worker, initargs=(threads, backend), **kw)


def dask_client(address: str):
    """A dask.distributed Client of the scheduler at `address` (ShadelabError when Dask is missing or
    the scheduler cannot be reached)."""
    try:
        from distributed import Client
    except ImportError:
        raise ShadelabError("needs Dask: pip install 'shadelab[dask]'", field="--scheduler") from None
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as e:
        raise ShadelabError(f"cannot reach the scheduler {address!r}: {e}", field="--scheduler") from None


def warm_dask(client) -> dict:
    """The kernels loaded (or compiled, where a machine's cache is cold) by one worker per machine
    first, then by the others: no two processes of a machine compile at once.  Returns
    {worker address: cache folder}."""
    from .worker import warm_worker
    workers = client.scheduler_info(n_workers=-1)["workers"] if _takes_n_workers(client) else \
        client.scheduler_info()["workers"]
    first: dict[str, str] = {}
    for address, info in sorted(workers.items()):
        first.setdefault(info.get("host", address), address)
    where = client.run(warm_worker, workers=list(first.values()))
    rest = [a for a in workers if a not in where]
    if rest:
        where.update(client.run(warm_worker, workers=rest))
    return where


def _takes_n_workers(client) -> bool:
    import inspect
    return "n_workers" in inspect.signature(client.scheduler_info).parameters


def run(sweep: "Sweep | str | os.PathLike", out: str, *, workers: int | None = None, scheduler: str | None = None,
        executor: Executor | None = None, parallelism: int | None = None, threads: int | None = None, retries: int = 2,
        resume: bool = False, backend: str = "cpu", aovs=(), aov_format: str = "exr", progress: bool | None = None,
        chunk_size: int | None = None, recycle_jobs: int = RECYCLE_JOBS) -> Manifest:
    """Render a sweep into the folder `out` and write out/manifest.json; returns the manifest.

    Where: `executor` (any concurrent.futures.Executor, with `parallelism` jobs at once), or the
    Dask scheduler at `scheduler`, or a local pool of `workers` processes (default one per core) of
    `threads` kernel threads each (default cores / workers; 1 on Dask and given executors).
    resume: jobs whose sidecar holds their key are left alone (their files are not touched).
    aovs, aov_format: per-term images beside each PNG (NAME.TERM.exr or .npy, and .png previews of
    the colour terms), as `shadelab render --aov` writes them.
    progress: a tqdm bar on stderr (default: when stderr is a terminal)."""
    start = time.perf_counter()
    if not isinstance(sweep, Sweep):
        sweep = load_sweep(sweep)
    jobs = expand(sweep, backend=backend, aovs=aovs, aov_format=aov_format)
    try:
        os.makedirs(out, exist_ok=True)
    except OSError as e:
        raise ShadelabError(f"cannot make the output folder: {e.strerror or e}", file=out) from None
    clean_temp(out)
    todo = [j for j in jobs if not (resume and is_done(out, j.name, j.key))]
    results: dict[int, str | None] = {}
    if todo:
        bar = _progress(len(jobs), len(jobs) - len(todo), progress)
        try:
            results = _fan_out(sweep, todo, out, workers=workers, scheduler=scheduler, executor=executor,
                               parallelism=parallelism, threads=threads, retries=retries, backend=backend,
                               chunk_size=chunk_size, recycle_jobs=recycle_jobs, aovs=aovs, aov_format=aov_format,
                               on_result=lambda job, error: bar.update(1))
        finally:
            bar.close()
    clean_temp(out)           # what a worker of an earlier, killed run wrote since the start
    manifest = write_manifest(out, jobs, results)
    manifest.rendered = len(todo)
    manifest.skipped = len(jobs) - len(todo)
    manifest.seconds = time.perf_counter() - start
    return manifest


def _fan_out(sweep: Sweep, todo: list[Job], out: str, *, workers, scheduler, executor, parallelism, threads, retries,
             backend, chunk_size, recycle_jobs, aovs, aov_format, on_result) -> dict[int, str | None]:
    from ..threads import count
    common = dict(file=sweep.file, backend=backend, retries=retries, aovs=aovs, aov_format=aov_format,
                  on_result=on_result)
    if scheduler is None and backend == "cpu":
        from ..compile import ensure_compiled
        ensure_compiled()      # the kernel cache built here, once, before a local worker starts (Dask: warm_dask)
    if executor is not None:
        return submit(todo, executor, out, parallelism=parallelism, chunk_size=chunk_size, threads=threads or 1,
                      **common)
    if scheduler is not None:
        client = dask_client(scheduler)
        try:
            if backend == "cpu":
                warm_dask(client)
            slots = sum(client.nthreads().values()) or 1
            with client.get_executor(pure=False) as ex:
                return submit(todo, ex, out, parallelism=slots, chunk_size=chunk_size, threads=threads or 1,
                              **common)
        finally:
            client.close()
    cores = count()
    workers = max(1, min(workers or cores, len(todo)))
    threads = threads or max(1, cores // workers)
    if chunk_size is None:
        chunk_size = chunk_size_for(len(todo), workers)

    def make() -> Executor:
        return local_executor(workers, threads, backend, recycle_jobs, chunk_size)

    pool = make()
    holder = [pool]

    def restart() -> Executor:
        holder[0] = make()
        return holder[0]

    try:
        return submit(todo, pool, out, parallelism=workers, chunk_size=chunk_size, threads=threads,
                      restart=restart, **common)
    finally:
        holder[0].shutdown(wait=True, cancel_futures=True)


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def _progress(total: int, initial: int, on: bool | None):
    """A tqdm bar on stderr counting jobs (finished ones included), when `on` (default: stderr is a
    terminal) and tqdm is installed."""
    if on is None:
        on = sys.stderr.isatty()
    try:
        from tqdm import tqdm
    except ImportError:
        on = False
    if not on:
        return _NoBar()
    return tqdm(total=total, initial=initial, unit="job", desc="shadelab batch", file=sys.stderr, dynamic_ncols=True)


def write_manifest(out: str, jobs: list[Job], results: dict[int, str | None]) -> Manifest:
    """manifest.json rebuilt from the sidecars: every job in order with its name, key and status
    ("done" when its sidecar holds its key, else "failed" with this run's one-line error)."""
    entries = []
    for job in jobs:
        entry = {"index": job.index, "name": job.name, "key": job.key}
        if is_done(out, job.name, job.key):
            entry["status"] = "done"
        else:
            entry["status"] = "failed"
            entry["error"] = results.get(job.index) or "not rendered"
        entries.append(entry)
    done = sum(e["status"] == "done" for e in entries)
    manifest = Manifest(jobs=entries, done=done, failed=len(entries) - done)
    write_json(os.path.join(out, "manifest.json"), dict(manifest))
    return manifest
