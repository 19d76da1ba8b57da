"""cdtsqp sweep on Ray: 20 samples on the local pool and on a local Ray instance with 2 workers
give the same rows, bit for bit (wall-clock columns aside). Needs the `ray` extra."""

from __future__ import annotations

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


def test_local_and_ray_give_identical_results(ray_instance, tmp_path):
    spec = sweep_spec(tmp_path)
    local = run_sweep(spec, 20, seed=11, controllers=CONTROLLERS, out=tmp_path / "local", workers=2, report=False)
    remote = run_sweep(spec, 20, seed=11, controllers=CONTROLLERS, out=tmp_path / "ray", engine="ray", report=False)
    assert ray.is_initialized()  # a Ray instance the sweep did not start is left running
    a, b = parquet_rows(local.out), parquet_rows(remote.out)
    assert len(a) == len(b) == 20 * len(CONTROLLERS)
    assert strip(a) == strip(b)
    assert sum(r["ok"] for r in a) == len(a)
