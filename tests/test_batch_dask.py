"""shadelab batch on a Dask cluster (a LocalCluster of 2 worker processes): the same bytes as the
local pool, and a worker killed mid-run loses and duplicates nothing."""
from __future__ import annotations

import os
import signal
import time

import pytest

distributed = pytest.importorskip("distributed",
                                  reason="Dask distributed is not installed (pip install 'shadelab[dask]')")

from shadelab import batch  # noqa: E402
from shadelab.cli import main  # noqa: E402
from test_batch import done_jobs, files, reference  # noqa: E402,F401  (the fixture)


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(processes=True, n_workers=2, threads_per_worker=1, dashboard_address=None,
                                  silence_logs=40) as c:
        yield c


def test_dask_gives_the_same_bytes(reference, cluster, tmp_path, capsys):  # noqa: F811
    sweep, ref = reference
    assert main(["batch", sweep, "--out", str(tmp_path), "--scheduler", cluster.scheduler_address]) == 0
    assert files(tmp_path) == files(ref)
    assert "12 jobs: 12 done" in capsys.readouterr().out


def test_dask_worker_killed_mid_run(reference, cluster, tmp_path):  # noqa: F811
    import threading
    sweep, ref = reference
    outcome = {}
    t = threading.Thread(target=lambda: outcome.update(
        m=batch.run(sweep, str(tmp_path), scheduler=cluster.scheduler_address, chunk_size=1)))
    t.start()
    killed, left = None, 0
    deadline = time.monotonic() + 60
    while killed is None and t.is_alive() and time.monotonic() < deadline:
        if done_jobs(tmp_path):
            with distributed.Client(cluster.scheduler_address, timeout="10s") as client:
                workers = sorted(client.scheduler_info()["workers"])
                left = 12 - len(done_jobs(tmp_path))
                pid = client.run(os.getpid, workers=workers[:1])[workers[0]]
            os.kill(pid, signal.SIGKILL)          # its nanny starts a new one; Dask sends its task again
            killed = workers[0]
        time.sleep(0.005)
    t.join(120)
    assert killed is not None and left > 0, "the run ended before a worker could be killed"
    assert outcome["m"]["failed"] == 0 and files(tmp_path) == files(ref)
