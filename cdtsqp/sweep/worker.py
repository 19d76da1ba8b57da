"""One sample of a sweep, wherever it runs: the same function in a local process or a Ray worker.

A :class:`SweepJob` carries everything a worker needs by value (the spec as validated data, the
sweep, the controllers, the seed), so a worker on another machine needs cdtsqp and its shipped
robots, not the spec file. ``run_sample(job, i)`` draws sample i (cdtsqp/sweep/sampler.py), builds
its scenario and runs every controller (cdtsqp/run/runner.py) without a recording unless the
job asks for one. It never raises for a sample's failure: an invalid sample, an exception, a NaN
stop or a timeout is a row saying so (cdtsqp/sweep/rows.py).
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from cdtsqp.analysis.metrics import run_metrics
from cdtsqp.run.runner import run as run_scenario
from cdtsqp.scenario.scenario import Scenario, build_scenario, check_initial_limits
from cdtsqp.scenario.spec import Spec
from cdtsqp.scenario.sweep_spec import SweepSpec
from cdtsqp.sweep import rows
from cdtsqp.sweep.sampler import Sampler

TIMEOUT_CHECK = 25  # [ticks] between two looks at the wall clock


@dataclass(frozen=True)
class SweepJob:
    """A sweep as data (picklable, JSON-able): what every sample of it shares."""

    spec: dict[str, Any]  # the base spec, validated, as JSON data (its sweep block removed)
    spec_path: str  # where it was read (names the robot's relative path, errors)
    sweep: dict[str, Any]  # the SweepSpec as JSON data
    controllers: tuple[str, ...]
    seed: int
    timeout: float  # [s] wall time per run (sample × controller); 0 = none
    record_dir: str | None = None  # write each run's recording here (NNNNNN-controller.rrd)

    def fingerprint(self) -> str:
        """What makes two sweeps the same sweep (the recording folder aside)."""
        d = asdict(self)
        d.pop("record_dir")
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


class RunTimeout(Exception):
    """A run took longer than the job's timeout."""


@dataclass
class _Prepared:
    scenario: Scenario
    sampler: Sampler


_PREPARED: dict[str, _Prepared] = {}  # per process: fingerprint -> the base scenario and sampler


def prepare(job: SweepJob) -> _Prepared:
    """The job's base scenario and sampler, built once per process (SpecError on a bad sweep)."""
    key = job.fingerprint()
    if key not in _PREPARED:
        path = Path(job.spec_path)
        scenario = build_scenario(Spec.model_validate(job.spec), path)
        _PREPARED.clear()
        _PREPARED[key] = _Prepared(scenario, Sampler(scenario, SweepSpec.model_validate(job.sweep), str(path)))
    return _PREPARED[key]


def run_sample(job: SweepJob, index: int) -> dict[str, Any]:
    """Sample ``index``: ``{"index", "params", "rows"}`` with one row per controller."""
    prep = prepare(job)
    params = prep.sampler.draw(job.seed, index)
    t0 = time.perf_counter()
    try:
        scenario = build_scenario(prep.sampler.spec_for(params), prep.scenario.path, prep.scenario.robot)
        check_initial_limits(scenario)
    except Exception as exc:  # noqa: BLE001 -- a sample's failure is a row, never the sweep's end
        return _failed(index, params, job, "invalid", f"{type(exc).__name__}: {exc}", time.perf_counter() - t0)
    return {"index": index, "params": params, "rows": [_run_one(job, scenario, index, params, c)
                                                       for c in job.controllers]}


def _failed(index: int, params: dict, job: SweepJob, kind: str, text: str, wall: float) -> dict[str, Any]:
    return {"index": index, "params": params,
            "rows": [rows.row(index, c, params, wall, failure=kind, text=text) for c in job.controllers]}


def _run_one(job: SweepJob, scenario: Scenario, index: int, params: dict, controller: str) -> dict[str, Any]:
    t0 = time.perf_counter()

    def on_tick(k: int) -> None:
        if job.timeout and k % TIMEOUT_CHECK == 0 and time.perf_counter() - t0 > job.timeout:
            raise RunTimeout(f"tick {k}: more than {job.timeout:g} s of wall time")

    try:
        res = run_scenario(scenario, controller, on_tick=on_tick)
    except RunTimeout as exc:
        return rows.row(index, controller, params, time.perf_counter() - t0, failure="timeout", text=str(exc))
    except Exception as exc:  # noqa: BLE001 -- recorded, the sweep goes on
        return rows.row(index, controller, params, time.perf_counter() - t0, failure="exception",
                        text=f"{type(exc).__name__}: {exc}")
    wall = time.perf_counter() - t0
    if job.record_dir:
        from cdtsqp.recording.recorder import write_recording

        write_recording(res.log, Path(job.record_dir) / f"{index:06d}-{controller}.rrd",
                        model_path=scenario.robot.model_path)
    m = run_metrics(res.log, res.stopped)
    extra = {"converge_time": m.converge_time, "sigma_min_median": m.sigma_min_median}
    failure = None
    if res.failed:
        failure = "exception"
    elif res.stopped:
        failure = "nan" if "not finite" in res.stopped else "stopped"
    return rows.row(index, controller, params, wall, summary=res.summary.to_dict(), extra=extra,
                    failure=failure, text=res.stopped)
