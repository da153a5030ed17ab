"""shadelab batch: a sweep of scenes rendered on every core or on a Dask cluster, resumable and exact.

    from shadelab import batch
    jobs = batch.expand("sweep.toml")                 # [Job(index, name, values, scene, key), ...]
    manifest = batch.run("sweep.toml", "out/", workers=2, resume=True)
    with ProcessPoolExecutor(...) as ex:              # or any concurrent.futures.Executor
        results = batch.submit(jobs, ex, "out/")      # {index: None or the one-line error}

The sweep file and what lands in the output folder: ../shared/spec/batch.md; the command line:
``shadelab batch SWEEP.toml --out DIR``.
"""
from __future__ import annotations

_WHERE = {"run": "engine", "submit": "engine", "local_executor": "engine", "write_manifest": "engine",
          "Manifest": "engine", "expand": "sweep", "load_sweep": "sweep", "apply_value": "sweep", "Sweep": "sweep",
          "Axis": "sweep", "Job": "sweep"}


def __getattr__(name: str):
    # looked up on first use: `shadelab --help` and `shadelab render` do not import the engine
    if name in _WHERE:
        import importlib
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["expand", "submit", "run", "load_sweep", "apply_value", "local_executor", "write_manifest",
           "Sweep", "Axis", "Job", "Manifest"]
