"""``shadelab batch SWEEP.toml --out DIR [--workers N | --scheduler ADDRESS] [--retries K] [--resume]``.

Exit status 0 when every job is done, 1 when some failed (after the retries; each is reported on
stderr with its one-line error), 2 on a bad sweep file (cli.main prints its one line).
"""
from __future__ import annotations

import argparse
import sys


def add_parser(subparsers) -> argparse.ArgumentParser:
    from ..cli import _positive_int, whole_number
    p = subparsers.add_parser("batch", help="render every job of a sweep file (axes of scene values) into a "
                              "folder, on every core or a Dask cluster; resumable")
    p.add_argument("sweep", metavar="SWEEP.toml", help="the sweep: a base scene and the axes to vary")
    p.add_argument("--out", required=True, metavar="DIR", help="the folder for NAME.png, NAME.json and manifest.json")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, metavar="N",
                       help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, e.g. tcp://host:8786 "
                       "(pip install 'shadelab[dask]')")
    p.add_argument("--retries", type=whole_number(0), default=2, metavar="K",
                   help="send a failed job again up to K times (default 2)")
    p.add_argument("--resume", action="store_true", help="render only the jobs without a finished sidecar; "
                   "leave the finished ones untouched")
    p.add_argument("--backend", choices=("cpu", "gl"), default="cpu")
    p.add_argument("--aov", action="append", metavar="NAME[,NAME...]",
                   help="also write each job's per-term images, as `shadelab render --aov` does: NAME.TERM.exr "
                   "(and a PNG preview of colour terms)")
    p.add_argument("--aov-format", dest="aov_format", choices=("exr", "npy"), default="exr")
    p.set_defaults(run=run_batch)
    return p


def run_batch(a: argparse.Namespace) -> int:
    import os
    from ..cli import one_line
    from .engine import run
    m = run(a.sweep, a.out, workers=a.workers, scheduler=a.scheduler, retries=a.retries, resume=a.resume,
            backend=a.backend, aovs=a.aov or (), aov_format=a.aov_format)
    for job in m.failed:
        print(f"shadelab: error: job {job['name']}: {one_line(job['error'])}", file=sys.stderr)
    total = len(m["jobs"])
    print(f"shadelab batch: {total} jobs: {m['done']} done ({m.rendered - m['failed']} rendered now, "
          f"{m.skipped} finished before), {m['failed']} failed; {m.seconds:.1f} s; "
          f"{os.path.join(a.out, 'manifest.json')}")
    return 1 if m["failed"] else 0
