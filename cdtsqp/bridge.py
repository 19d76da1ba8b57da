"""The robot end of the socket: a spec's simulator driven by a remote controller service.

:func:`run_via` is :func:`cdtsqp.runner.run` with the control step replaced by a round trip to
``cdtsqp serve``: the simulator plays the robot, sends its measured Θ each tick and applies the
q̇ it gets back. It fills the same :class:`~cdtsqp.runlog.RunLog` from the reply's diagnostics
(the service computes the same floats as the in-process controller, and MessagePack carries
float64 exactly), so a run through the service equals the in-process run tick for tick. Only
the timings differ, as between any two runs (``tick_us`` is the service's compute time).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from cdtsqp.client import Client, ServiceError
from cdtsqp.errors import NumericalError
from cdtsqp.protocol import Status
from cdtsqp.runlog import RunLog
from cdtsqp.runner import RunResult, run_meta
from cdtsqp.scenario import Scenario
from cdtsqp.sim import Simulator, make_simulator
from cdtsqp.summary import summarize


def run_via(scenario: Scenario, controller: str, endpoint: str, simulator: Simulator | None = None,
            on_tick: Callable[[int], None] | None = None, timeout: float = 2.0) -> RunResult:
    """Run ``scenario`` with ``controller`` computed by the service at ``endpoint``.

    A service that cannot be reached or refuses the session raises ServiceError; a failure
    mid-run (timeout, refused tick, safe stop) stops the run, keeping the log, like a NaN does
    in :func:`~cdtsqp.runner.run`. The last event (level info) gives the round-trip times.
    """
    sim = simulator if simulator is not None else make_simulator(scenario.robot, scenario.spec.simulator,
                                                                 source=str(scenario.path))
    log = RunLog(run_meta(scenario, controller, sim.name), scenario.ticks)
    r = scenario.robot
    names, tasks = r.joint_names, [t.name for t in scenario.tasks]
    dt, stopped, events_seen = scenario.dt, None, 0
    rtt = np.empty(scenario.ticks)
    with Client(endpoint, timeout=timeout) as client:
        client.hello(r.name, names, controller=controller)
        w = client.welcome
        if w["task_names"] != tasks or w["dt"] != dt:
            raise ServiceError(endpoint, None, f"the service runs tasks {w['task_names']} at dt {w['dt']} s; "
                                               f"{scenario.path} has {tasks} at dt {dt} s (serve the same spec)")
        theta = sim.reset(scenario.theta0)
        k = 0
        for k in range(scenario.ticks):
            t0 = time.perf_counter_ns()
            try:
                cmd = client.tick(theta, k * dt)
            except ServiceError as exc:
                stopped = f"tick {k}: the service failed ({exc})"
                log.event(k, "error", stopped)
                break
            rtt[k] = (time.perf_counter_ns() - t0) * 1e-3
            if cmd.status == Status.SAFE_STOP:
                stopped = f"tick {k}: the control step failed in the service ({cmd.solver_status})"
                log.event(k, "error", stopped)
                break
            if cmd.fallback:
                log.event(k, "warn", f"solver status '{cmd.solver_status}': fallback command used")
            try:
                theta_next = sim.step(cmd.qdot, dt)
            except NumericalError as exc:
                stopped = f"tick {k}: {exc}"
                log.event(k, "error", stopped)
                break
            err = np.array([cmd.task_errors[n] for n in tasks])
            log.append(k * dt, theta, cmd.qdot, err, cmd.sigma_min, cmd.damping, cmd.chi, cmd.compute_us,
                       cmd.solve_us, cmd.solver_status, cmd.fallback, sim.at_stop,
                       cmd.x1, cmd.x2, cmd.x_a, cmd.x_r)
            if sim.stop_events > events_seen:
                hit = ", ".join(n for n, s in zip(names, sim.at_stop) if s)
                log.event(k, "warn", f"mechanical stop: {hit}")
                events_seen = sim.stop_events
            theta = theta_next
            if on_tick is not None:
                on_tick(k)
    done = rtt[: log.ticks]
    if done.size:
        p50, p99 = np.percentile(done, [50, 99])
        log.event(max(log.ticks - 1, 0), "info", f"via {endpoint}: round trip p50 {p50:.0f} µs, "
                                                 f"p99 {p99:.0f} µs, max {done.max():.0f} µs")
    return RunResult(log, summarize(log), stopped, sim)
