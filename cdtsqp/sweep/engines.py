"""Where samples run: ``local`` (a process pool on this machine) or ``ray`` (a local Ray instance,
or a cluster). Both call the same ``worker.run_sample`` and yield each sample's result as it
finishes; the driver writes it (cdtsqp/sweep/store.py), so a cluster's workers write nothing.

A worker that dies (killed, out of memory, a crash in compiled code) does not stop the sweep: the
local engine starts a new pool, runs the samples that were in flight one at a time (so a death is
then the sample's own), and the rest as before; Ray retries the task. A sample whose worker died
MAX_STRIKES times is recorded as failed ("worker").
Workers use one BLAS thread each (the samples are the parallelism), on both engines.

On Linux the local pool forks from the driver after it has built the base scenario, so a new
worker starts warm (modules imported, compiled kernels loaded: ~10 s saved per worker on a busy
2-core machine); elsewhere it spawns. The numbers are the same either way: the same code runs on
the same inputs (tests/test_sweep.py, tests/test_sweep_ray.py).
"""

from __future__ import annotations

import os
import sys
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from cdtsqp.errors import InputError
from cdtsqp.sweep import rows
from cdtsqp.sweep.worker import SweepJob, prepare, run_sample

ENGINES = ("local", "ray")
MAX_STRIKES = 3  # a sample in flight during this many worker deaths is recorded as failed
POLL_S = 0.5  # [s] the longest wait between two progress callbacks
ONE_THREAD = {k: "1" for k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}

Idle = Callable[[], None]


def _worker_died(job: SweepJob, index: int, text: str, kind: str = "worker") -> dict[str, Any]:
    """The rows of a sample that gave no result (its worker died, or run_sample itself raised)."""
    params = prepare(job).sampler.draw(job.seed, index)  # (drawn here too: a failure map shows where)
    return {"index": index, "params": params,
            "rows": [rows.row(index, c, params, 0.0, failure=kind, text=text) for c in job.controllers]}


@contextmanager
def _env(values: dict[str, str]) -> Iterator[None]:
    """Set environment variables for the child processes started inside (restored after)."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def run_local(job: SweepJob, todo: list[int], workers: int, idle: Idle | None = None) -> Iterator[dict[str, Any]]:
    """Samples ``todo`` on a pool of ``workers`` spawned processes, results as they finish."""
    import multiprocessing as mp
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    queue, suspects, strikes = deque(todo), deque(), {}
    fork = sys.platform.startswith("linux")
    if fork:
        prepare(job)  # built here, inherited by every forked worker
    with _env(ONE_THREAD):
        while queue or suspects:
            pool = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("fork" if fork else "spawn"))
            outstanding: dict[Any, int] = {}  # future -> sample, in submission order
            broken = finished = alone = False
            try:
                while queue or suspects or outstanding:
                    if suspects:  # after a worker died: its suspects one at a time, so a death is theirs
                        if not outstanding:
                            i = suspects.popleft()
                            outstanding[pool.submit(run_sample, job, i)] = i
                            alone = True
                    else:
                        alone = False
                        while queue and len(outstanding) < 2 * workers:
                            i = queue.popleft()
                            outstanding[pool.submit(run_sample, job, i)] = i
                    done, _ = wait(list(outstanding), timeout=POLL_S, return_when=FIRST_COMPLETED)
                    for f in [f for f in outstanding if f in done]:
                        try:
                            result = f.result()
                        except BrokenProcessPool:
                            broken = True
                            break
                        except Exception as exc:  # noqa: BLE001 -- run_sample raised: a row, not the sweep's end
                            result = _worker_died(job, outstanding[f], f"{type(exc).__name__}: {exc}", "exception")
                        del outstanding[f]
                        yield result
                    if broken:
                        break
                    if idle is not None:
                        idle()
                finished = True
            finally:  # interrupted (the caller stopped): do not wait for the samples in flight
                pool.shutdown(wait=finished and not broken, cancel_futures=True)
            if not broken:
                continue
            again = list(outstanding.values())
            if alone:  # the sample ran alone: the death was its own
                i = again[0]
                strikes[i] = strikes.get(i, 0) + 1
                if strikes[i] >= MAX_STRIKES:
                    yield _worker_died(job, i, f"its worker died each of the {MAX_STRIKES} times it ran alone")
                else:
                    suspects.appendleft(i)
            else:  # the pool runs samples in submission order: the first `workers` were in flight
                suspects.extend(again[:workers])
                queue.extendleft(reversed(again[workers:]))


def run_ray(job: SweepJob, todo: list[int], workers: int | None, address: str | None,
            idle: Idle | None = None) -> Iterator[dict[str, Any]]:
    """Samples ``todo`` as Ray tasks: on the Ray instance already initialised in this process, on
    the cluster at ``address``, or on a local instance with ``workers`` CPUs started (and stopped)
    here. At most two tasks per CPU are pending at once."""
    try:
        import ray
        from ray.exceptions import RayError, RayTaskError
    except ImportError:
        raise InputError("--engine", "", "Ray installed for --engine ray: pip install 'cdtsqp[ray]'", "ray") from None
    started = False
    if not ray.is_initialized():
        kw: dict[str, Any] = dict(include_dashboard=False, log_to_driver=False, logging_level="ERROR")
        if address is None:
            kw["num_cpus"] = workers or os.cpu_count() or 1
        else:  # a cluster's workers do not inherit this process's environment
            kw["runtime_env"] = {"env_vars": ONE_THREAD}
        try:
            with _env(ONE_THREAD):  # a local instance's workers do
                ray.init(address=address, **kw)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise InputError("--address", "", "a reachable Ray cluster (ray://HOST:10001, or auto on a node)",
                             f"{address!r} ({exc})") from None
        started = True
    try:
        task = ray.remote(num_cpus=1, max_retries=MAX_STRIKES - 1)(run_sample)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        job_ref = ray.put(job)
        queue, outstanding = deque(todo), {}
        while queue or outstanding:
            while queue and len(outstanding) < 2 * max(cpus, 1):
                i = queue.popleft()
                outstanding[task.remote(job_ref, i)] = i
            ready, _ = ray.wait(list(outstanding), num_returns=1, timeout=POLL_S)
            for ref in ready:
                i = outstanding.pop(ref)
                try:
                    yield ray.get(ref)
                except RayError as exc:  # run_sample raised, or its worker died MAX_STRIKES times
                    first = str(exc).splitlines()[0] if str(exc) else ""
                    kind = "exception" if isinstance(exc, RayTaskError) else "worker"
                    yield _worker_died(job, i, f"{type(exc).__name__}: {first}", kind)
            if idle is not None:
                idle()
    finally:
        if started:
            ray.shutdown()


def execute(job: SweepJob, todo: list[int], engine: str = "local", workers: int | None = None,
            address: str | None = None, idle: Idle | None = None) -> Iterator[dict[str, Any]]:
    """Each sample of ``todo`` on ``engine``; results in the order they finish."""
    if engine == "local":
        if address is not None:
            raise InputError("--address", "", "--engine ray with --address", address)
        n = workers or os.cpu_count() or 1
        return run_local(job, todo, min(n, max(len(todo), 1)), idle)
    if engine == "ray":
        return run_ray(job, todo, workers, address, idle)
    raise InputError("--engine", "", f"one of {', '.join(ENGINES)}", repr(engine))
