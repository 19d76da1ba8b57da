"""The robot end of the socket: a spec's simulator driven by a remote controller service.

:func:`run_via` is :func:`cdtsqp.run.runner.run` with the control step replaced by a round trip to
``cdtsqp serve``: the simulator plays the robot, sends its measured Θ each tick and applies the
q̇ it gets back. It fills the same :class:`~cdtsqp.run.runlog.RunLog` from the reply's diagnostics
(the service computes the same floats as the in-process controller, and MessagePack carries
float64 exactly), so a run through the service equals the in-process run tick for tick. Only
the timings differ, as between any two runs (``tick_us`` is the service's compute time).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from cdtsqp.run.runner import RunResult, StopRun, TickOutput, drive
from cdtsqp.run.summary import summarize
from cdtsqp.scenario.scenario import Scenario
from cdtsqp.service.client import Client, ServiceError
from cdtsqp.service.protocol import Status
from cdtsqp.sim import Simulator, make_simulator


def run_via(scenario: Scenario, controller: str, endpoint: str, simulator: Simulator | None = None,
            on_tick: Callable[[int], None] | None = None, timeout: float = 2.0) -> RunResult:
    """Run ``scenario`` with ``controller`` computed by the service at ``endpoint``.

    A service that cannot be reached or refuses the session raises ServiceError; a failure
    mid-run (timeout, refused tick, safe stop) stops the run, keeping the log, like a NaN does
    in :func:`~cdtsqp.run.runner.run`. The last event (level info) gives the round-trip times.
    """
    sim = simulator if simulator is not None else make_simulator(scenario.robot, scenario.spec.simulator,
                                                                 source=str(scenario.path))
    r = scenario.robot
    tasks = [t.name for t in scenario.tasks]
    dt = scenario.dt
    rtt: list[float] = []
    with Client(endpoint, timeout=timeout) as client:
        client.hello(r.name, r.joint_names, controller=controller)
        w = client.welcome
        if w["task_names"] != tasks or w["dt"] != dt:
            raise ServiceError(endpoint, None, f"the service runs tasks {w['task_names']} at dt {w['dt']} s; "
                                               f"{scenario.path} has {tasks} at dt {dt} s (serve the same spec)")

        def remote(theta: np.ndarray, k: int) -> TickOutput:
            t0 = time.perf_counter_ns()
            try:
                cmd = client.tick(theta, k * dt)
            except ServiceError as exc:
                raise StopRun(f"the service failed ({exc})") from None
            rtt.append((time.perf_counter_ns() - t0) * 1e-3)
            if cmd.status == Status.SAFE_STOP:
                raise StopRun(f"the control step failed in the service ({cmd.solver_status})")
            err = np.array([cmd.task_errors[n] for n in tasks])
            return TickOutput(cmd.qdot, err, cmd.sigma_min, cmd.damping, cmd.chi, cmd.compute_us, cmd.solve_us,
                              cmd.solver_status, cmd.fallback, cmd.x1, cmd.x2, cmd.x_a, cmd.x_r)

        result = drive(scenario, controller, remote, sim, on_tick)
    log = result.log
    if rtt:
        p50, p99 = np.percentile(rtt, [50, 99])
        log.event(max(log.ticks - 1, 0), "info", f"via {endpoint}: round trip p50 {p50:.0f} µs, "
                                                 f"p99 {p99:.0f} µs, max {max(rtt):.0f} µs")
    return result._replace(summary=summarize(log))
