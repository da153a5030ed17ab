#!/usr/bin/env python
"""shadelab batch: throughput against workers (local process pool, Dask LocalCluster), parallel
efficiency, and the overhead per job.

    python benchmarks/bm_batch.py                    # 24 frames of ~0.1-0.2 s, 1 and 2 workers; 400 tiny jobs
    python benchmarks/bm_batch.py --quick            # smoke run
    python benchmarks/bm_batch.py --jobs 48 --size 512 --samples 4 --repeat 3 --workers 1,2

Tables:
1. Throughput.  The same sweep (a Phong sphere under a point light, the shininess varied) rendered by
   - "serial": this process, one kernel thread, write_job() per job (render + PNG + sidecar, no
     executor): the work itself;
   - "pool": batch.submit() on a local pool (batch.local_executor) of N workers, one kernel thread
     each, the pool started and its kernels loaded before the clock starts (steady state);
   - "pool, cold": batch.run() end to end (expand, the pool's start-up, manifest), as the command runs
     but with one kernel thread per worker (the command gives a lone worker every core);
   - "dask": batch.submit() on a Dask LocalCluster of N worker processes, one thread each, warmed.
   Efficiency = T(1 worker) / (N x T(N workers)) within a row kind; "vs serial" = serial time / time.
   CPU s: the CPU time the client and its workers spent (not the wall time): on a machine shared with
   other work the wall-clock efficiency falls with the load, while serial CPU / CPU (the share of the
   batch's CPU time that is the rendering itself) does not.
2. Overhead per job.  Tiny jobs (16x16, 1 sample) on 1 warm local worker: the batch's time per job
   minus the serial render + PNG time per job = what the batch adds (expand, key, sidecar, IPC,
   bookkeeping); expand() per job shown apart.
Minimum of --repeat runs per cell (the machine is shared: the minimum is the least disturbed run).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from _common import cpu_times, source_state, steal_share  # noqa: E402

SCENE = """
[image]
width = {size}
height = {size}
samples = {samples}
[camera]
eye = [0, 0.4, 3.2]
[[lights]]
type = "point"
position = [2, 2.5, 4]
[[objects]]
primitive = "sphere"
[objects.material]
diffuse = [0.8, 0.55, 0.35]
specular = [0.5, 0.5, 0.5]
shininess = 32
"""


def make_sweep(folder: str, jobs: int, size: int, samples: int) -> str:
    with open(os.path.join(folder, "scene.toml"), "w") as f:
        f.write(SCENE.format(size=size, samples=samples))
    shininess = ", ".join(str(4 + k) for k in range(jobs))
    path = os.path.join(folder, "sweep.toml")
    with open(path, "w") as f:
        f.write(f'base = "scene.toml"\nname = "{{index:05d}}"\n[axes]\n'
                f'"objects.0.material.shininess" = [{shininess}]\n')
    return path


def fresh(folder: str) -> str:
    shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(folder)
    return folder


#: CPU seconds of the last timed run (client + workers), by serial / pool_warm / dask_warm
CPU = {}


def proc_cpu(pid: int) -> float:
    """User + system CPU seconds of process `pid` so far (/proc/PID/stat)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def serial(jobs, file: str, out: str) -> float:
    from shadelab.batch.worker import job_spec, write_job
    os.environ["SHADELAB_THREADS"] = "1"
    start, cpu = time.perf_counter(), time.process_time()
    for job in jobs:
        write_job(job_spec(job, file), out, "cpu")
    CPU["serial"] = time.process_time() - cpu
    return time.perf_counter() - start


def serial_render_png(jobs, file: str, out: str) -> float:
    """render + PNG only (what `shadelab render` does per scene in a warm process)."""
    from shadelab.conventions import to_png_bytes
    from shadelab.io.images import write_png
    from shadelab.pipeline import render
    from shadelab.scenefile import parse_tree
    os.environ["SHADELAB_THREADS"] = "1"
    scenes = [parse_tree(j.scene, file, out) for j in jobs]
    start = time.perf_counter()
    for job, scene in zip(jobs, scenes):
        write_png(os.path.join(out, job.name + ".png"), to_png_bytes(render(scene), scene.image.transfer), fast=True)
    return time.perf_counter() - start


def pool_warm(jobs, file: str, out: str, workers: int) -> float:
    from shadelab import batch
    chunk = max(1, min(8, len(jobs) // (4 * workers)))
    with batch.local_executor(workers, threads=1, chunk_size=chunk) as ex:
        for f in [ex.submit(os.getpid) for _ in range(4 * workers)]:     # every worker started and warm
            f.result()
        import multiprocessing
        pids = [p.pid for p in multiprocessing.active_children()]
        cpu = time.process_time() + sum(proc_cpu(p) for p in pids)
        start = time.perf_counter()
        results = batch.submit(jobs, ex, out, file=file, parallelism=workers, chunk_size=chunk, threads=1)
        t = time.perf_counter() - start
        CPU["pool"] = time.process_time() + sum(proc_cpu(p) for p in pids) - cpu
    assert all(e is None for e in results.values()), results
    return t


def pool_cold(sweep: str, out: str, workers: int) -> float:
    from shadelab import batch
    start = time.perf_counter()
    m = batch.run(sweep, out, workers=workers, threads=1, progress=False)
    t = time.perf_counter() - start
    assert m["failed"] == 0
    return t


def dask_warm(jobs, file: str, out: str, workers: int) -> float | None:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        return None
    from shadelab import batch
    from shadelab.batch.engine import warm_dask
    with LocalCluster(processes=True, n_workers=workers, threads_per_worker=1, dashboard_address=None,
                      silence_logs=40) as cluster, Client(cluster) as client:
        warm_dask(client)
        with client.get_executor(pure=False) as ex:
            cpu = time.process_time() + sum(client.run(time.process_time).values())
            start = time.perf_counter()
            results = batch.submit(jobs, ex, out, file=file, parallelism=workers, threads=1)
            t = time.perf_counter() - start
            CPU["dask LocalCluster"] = time.process_time() + sum(client.run(time.process_time).values()) - cpu
    assert all(e is None for e in results.values()), results
    return t


def best(fn, repeat: int, *args, kind=None):
    """The least time of `repeat` runs (and its CPU seconds where measured, in CPU[kind, args])."""
    runs = []
    for _ in range(repeat):
        CPU.pop(kind, None)
        t = fn(*args)
        if t is not None:
            runs.append((t, CPU.get(kind)))
    if not runs:
        return None
    t, cpu = min(runs, key=lambda r: r[0])
    CPU[(kind, args)] = cpu
    return t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=24)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--tiny-jobs", dest="tiny", type=int, default=400)
    ap.add_argument("--no-dask", dest="dask", action="store_false")
    ap.add_argument("--quick", action="store_true", help="8 frames of 256x256, 100 tiny jobs, 1 repeat")
    a = ap.parse_args()
    if a.quick:
        a.jobs, a.size, a.samples, a.repeat, a.tiny = 8, 256, 2, 1, 100
    counts = [int(w) for w in a.workers.split(",")]

    from shadelab import batch
    from shadelab.compile import ensure_compiled
    ensure_compiled()
    tmp = tempfile.mkdtemp(prefix="bm_batch-")
    steal0 = cpu_times()
    print(f"bm_batch: {a.jobs} frames {a.size}x{a.size}, {a.samples}x{a.samples} samples; workers {counts}; "
          f"{os.cpu_count()} CPUs; {source_state()}; load average {os.getloadavg()[0]:.1f}")
    try:
        sweep = make_sweep(fresh(os.path.join(tmp, "in")), a.jobs, a.size, a.samples)
        jobs = batch.expand(sweep)
        out = os.path.join(tmp, "out")
        rows = []
        t_serial = best(lambda: serial(jobs, sweep, fresh(out)), a.repeat, kind="serial")
        rows.append(("serial (this process)", 1, t_serial, CPU[("serial", ())]))
        for kind, fn in (("pool", lambda n: pool_warm(jobs, sweep, fresh(out), n)),
                         ("pool, cold (batch.run)", lambda n: pool_cold(sweep, fresh(out), n)),
                         ("dask LocalCluster", (lambda n: dask_warm(jobs, sweep, fresh(out), n)) if a.dask else None)):
            if fn is None:
                continue
            for n in counts:
                t = best(fn, a.repeat, n, kind=kind)
                if t is not None:
                    rows.append((kind, n, t, CPU.get((kind, (n,)))))
        print(f"\nframe: {t_serial / a.jobs * 1e3:.0f} ms a job in this process (render + PNG + sidecar, 1 thread)\n")
        print("| executor | workers | wall s | jobs/s | vs serial | parallel efficiency | CPU s (client + workers) "
              "| serial CPU / CPU |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|")
        one = {kind: t for kind, n, t, _ in rows if n == 1}
        cpu_serial = rows[0][3]
        for kind, n, t, cpu in rows:
            eff = f"{one[kind] / (n * t) * 100:.0f} %" if kind in one and n > 1 else "-"
            cpu_text = (f"{cpu:.2f} | {cpu_serial / cpu * 100:.0f} %" if cpu else "- | -")
            print(f"| {kind} | {n} | {t:.2f} | {a.jobs / t:.2f} | {t_serial / t:.2f} | {eff} | {cpu_text} |")

        # overhead per job: tiny frames on one warm worker, against the same frames rendered here
        tiny = make_sweep(fresh(os.path.join(tmp, "tiny")), a.tiny, 16, 1)
        start = time.perf_counter()
        tjobs = batch.expand(tiny)
        t_expand = time.perf_counter() - start
        t_png = best(lambda: serial_render_png(tjobs, tiny, fresh(out)), a.repeat)
        t_side = best(lambda: serial(tjobs, tiny, fresh(out)), a.repeat)
        t_pool = best(lambda: pool_warm(tjobs, tiny, fresh(out), 1), a.repeat)
        t_cold = best(lambda: pool_cold(tiny, fresh(out), 1), a.repeat)
        n = a.tiny
        print(f"\noverhead per job ({n} jobs of 16x16, 1 sample; 1 worker):\n")
        print("| what | ms a job | vs render + PNG |")
        print("|---|---:|---:|")
        for what, t in (("render + PNG, this process", t_png), ("+ sidecar (write_job), this process", t_side),
                        ("expand (scene, name, key)", t_expand), ("batch.submit, 1 warm worker", t_pool),
                        ("batch.run, cold (pool start-up, manifest)", t_cold)):
            print(f"| {what} | {t / n * 1e3:.2f} | {t / t_png:.2f} |")
        print(f"\nbatch overhead a job (submit on a warm worker + expand - render + PNG): "
              f"{(t_pool + t_expand - t_png) / n * 1e3:.2f} ms; with the pool's start-up (run, cold): "
              f"{(t_cold - t_png) / n * 1e3:.2f} ms")
        steal = steal_share(steal0, cpu_times())
        print(f"load average {os.getloadavg()[0]:.1f} at the end" +
              (f"; {steal * 100:.0f} % of CPU time stolen by the hypervisor" if steal is not None else ""))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
