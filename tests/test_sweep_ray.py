"""cdtsqp sweep on Ray: 20 samples on the local pool and on a local Ray instance with 2 workers
give the same rows, bit for bit (wall-clock columns aside), though a Ray worker is killed while it
runs a sample. Needs the `ray` extra."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pytest

from cdtsqp.sweep.engines import ONE_THREAD, _env
from cdtsqp.sweep.sweep import run_sweep
from test_sweep import CONTROLLERS, parquet_rows, strip, sweep_spec

ray = pytest.importorskip("ray")


@pytest.fixture(scope="module")
def ray_instance():
    """One local Ray instance with 2 CPUs for this module (the sweep uses it, and leaves it running)."""
    with _env(ONE_THREAD):
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield
    ray.shutdown()


def _ray_task_pids() -> list[int]:
    """Ray workers running a sample now (Ray titles them ray::run_sample)."""
    pids = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and (d / "cmdline").read_bytes().startswith(b"ray::run_sample"):
                pids.append(int(d.name))
        except OSError:
            continue
    return pids


def test_local_and_ray_give_identical_results(ray_instance, tmp_path):
    spec = sweep_spec(tmp_path)
    local = run_sweep(spec, 20, seed=11, controllers=CONTROLLERS, out=tmp_path / "local", workers=2, report=False)
    killed = []

    def progress(p):
        if p.done >= 4 and not killed:
            for pid in _ray_task_pids()[:1]:
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)

    remote = run_sweep(spec, 20, seed=11, controllers=CONTROLLERS, out=tmp_path / "ray", engine="ray", report=False,
                       progress=progress)
    assert ray.is_initialized()  # a Ray instance the sweep did not start is left running
    assert killed  # a worker was killed while it ran a sample; Ray ran the sample again
    a, b = parquet_rows(local.out), parquet_rows(remote.out)
    assert len(a) == len(b) == 20 * len(CONTROLLERS)
    assert strip(a) == strip(b)
    assert sum(r["ok"] for r in a) == len(a)
