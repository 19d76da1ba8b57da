"""The control loop: Θ → kinematics → CDTS → tasks → controller → q̇ → simulator, tick after tick.

:class:`ControlStep` is one control tick (also used by ``cdtsqp tick`` and the service);
:func:`run` drives a simulator with it, fills a :class:`~cdtsqp.run.runlog.RunLog` and returns it
with its summary. The recorded tick time covers kinematics to q̇ and excludes logging and the
simulator.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from cdtsqp.control.step import ControlStep
from cdtsqp.errors import NumericalError
from cdtsqp.run.runlog import RunLog, RunMeta
from cdtsqp.run.summary import Summary, summarize
from cdtsqp.run.tracking import tracking
from cdtsqp.scenario.scenario import Scenario
from cdtsqp.sim import Simulator, make_simulator


class RunResult(NamedTuple):
    log: RunLog
    summary: Summary
    stopped: str | None  # why the run stopped early (a NaN), or None
    simulator: Simulator  # the simulator as it ended (e.g. for render_frames)
    failed: str | None = None  # the controller (or simulator) raised: the tick and the cause, or None


class RunInterrupted(KeyboardInterrupt):
    """A run cut short by SIGINT (Ctrl-C) or SIGTERM; ``result`` holds the log computed so far,
    marked incomplete (docs/design.md §7). A KeyboardInterrupt, so callers that do not look at
    ``result`` stop as on any Ctrl-C."""

    def __init__(self, result: RunResult, signal_name: str):
        super().__init__(signal_name)
        self.result, self.signal_name = result, signal_name


class Terminated(KeyboardInterrupt):
    """Raised by a SIGTERM handler (the CLI installs one) so a run ends as on Ctrl-C."""

    def __init__(self, signal_name: str = "SIGTERM"):
        super().__init__(signal_name)
        self.signal_name = signal_name


def run_meta(scenario: Scenario, controller: str, simulator: str) -> RunMeta:
    """The metadata of a run of ``scenario`` under ``controller``."""
    r, spec = scenario.robot, scenario.spec
    tasks = scenario.tasks
    targets = {t.name: t.target_coefficients() for t in tasks if t.target is not None}
    prims = {t.name: list(t.primitives) for t in tasks if t.primitives}
    return RunMeta(
        spec_name=scenario.name, spec_path=str(scenario.path), controller=controller,
        controller_config=spec.controllers[controller].model_dump(mode="json"),
        robot=r.name, descriptor_path=str(r.descriptor_path), model_path=str(r.model_path),
        joint_names=r.joint_names, task_names=tuple(t.name for t in scenario.tasks),
        tolerances={t.name: float(t.tolerance) for t in scenario.tasks},
        dt=spec.dt, duration=spec.duration, simulator=simulator,
        q_min=r.q_min, q_max=r.q_max, v_max=r.v_max, targets=targets, task_primitives=prims,
        task_units={t.name: t.unit for t in tasks},
        constraints={k.name: constraint_info(k) for k in scenario.constraints},
        constraints_enforced=spec.controllers[controller].type == "qp", payload=_payload(spec, simulator),
        payload_grasp=spec.simulator.disturbance.payload.grasp if _payload(spec, simulator) else "rigid")


def constraint_info(k) -> dict:
    """What a recording keeps of a constraint: its kind, the unit of its margin, its influence."""
    damper = getattr(k, "damper", None)
    return {"kind": type(k).__name__, "unit": getattr(k, "value_unit", k.unit),
            "influence": float(damper.influence) if damper is not None else None}


def constraint_margins(step: ControlStep) -> np.ndarray | None:
    """Each constraint's smallest margin at the last tick (NaN for a constraint without margins)."""
    cons = getattr(step, "constraints", ())  # (a wrapped step, e.g. in tests, may have none)
    if not cons:
        return None
    return np.array([k.min_margin() if hasattr(k, "min_margin") else np.nan for k in cons])


def _payload(spec, simulator: str) -> list[float] | None:
    """Half sizes [m] of the payload the simulator carries between the hands (None: none)."""
    dist = getattr(spec.simulator, "disturbance", None)
    if simulator != "mujoco" or dist is None or dist.payload is None:
        return None
    return [float(v) for v in dist.payload.size]


class TickOutput(NamedTuple):
    """What the loop logs of one control tick, wherever it was computed."""

    qdot: np.ndarray  # [rad/s] (n,)
    err: np.ndarray  # ‖e‖ per task, spec order (k,)
    sigma_min: float
    damping: float
    chi: float
    tick_us: float  # [µs] kinematics → q̇ (excludes logging and the simulator)
    solve_us: float  # [µs]
    status: str
    fallback: bool
    x1: np.ndarray
    x2: np.ndarray
    x_a: np.ndarray
    x_r: np.ndarray
    margins: np.ndarray | None = None  # each constraint's smallest margin (meta.constraints order), or None


class StopRun(Exception):
    """The source of commands cannot go on; the message says why (the run keeps its log)."""


TickSource = Callable[[np.ndarray, int], TickOutput]  # (measured Θ [rad], tick) -> TickOutput


def local_source(step: ControlStep) -> TickSource:
    """Ticks computed in this process by ``step``, timed from Θ to q̇."""

    def compute(theta: np.ndarray, k: int) -> TickOutput:
        t0 = time.perf_counter_ns()
        try:
            res = step(theta)
        except (FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
            raise StopRun(f"the control step failed ({exc})") from None
        tick_us = (time.perf_counter_ns() - t0) * 1e-3
        cmd, c = res.command, res.cdts
        return TickOutput(cmd.qdot, res.err_norms, cmd.sigma_min, cmd.damping, res.chi, tick_us,
                          cmd.solve_us, cmd.status, cmd.fallback, c.x1, c.x2, c.x_a, c.x_r,
                          constraint_margins(step))

    return compute


def drive(scenario: Scenario, controller: str, source: TickSource, sim: Simulator,
          on_tick: Callable[[int], None] | None = None) -> RunResult:
    """The loop: measure Θ, get a command from ``source``, step ``sim``, log; for the duration.

    A non-finite measurement, command or error, a StopRun from the source, or a NumericalError
    from the simulator stops the run at that tick with an error event; the log so far is kept.
    Any other exception of the source or the simulator (ZeroDivisionError, OverflowError, ...)
    does too, and the result's ``failed`` names the tick and the cause (the log is marked
    incomplete). Ctrl-C (KeyboardInterrupt) or SIGTERM (:class:`Terminated`) raises
    :class:`RunInterrupted` carrying the log so far, marked incomplete (docs/design.md §7).
    """
    log = RunLog(run_meta(scenario, controller, sim.name), scenario.ticks)
    theta = sim.reset(scenario.theta0)
    for text in getattr(sim, "reset_warnings", ()):  # e.g. MuJoCo bodies in contact at the start
        log.event(0, "warn", text)
    try:
        return _loop(scenario, source, sim, log, theta, on_tick)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: keep what was computed, then stop
        signame = getattr(exc, "signal_name", "SIGINT")
        k = log.ticks
        where = f"tick {k} (t = {k * scenario.dt:.3f} s)"
        reason = f"{where}: interrupted by {signame}; run stopped, log kept"
        log.event(k, "error", reason)
        log.meta.incomplete, log.meta.incomplete_reason = True, reason
        raise RunInterrupted(RunResult(log, summarize(log), reason, sim, reason), signame) from None


def _loop(scenario: Scenario, source: TickSource, sim: Simulator, log: RunLog, theta: np.ndarray,
          on_tick: Callable[[int], None] | None) -> RunResult:
    dt, stopped, failed, events_seen = scenario.dt, None, None, 0
    names = scenario.robot.joint_names
    for k in range(scenario.ticks):
        where = f"tick {k} (t = {sim.time:.3f} s)"
        if not np.isfinite(theta.sum()):
            bad = ", ".join(n for n, v in zip(names, theta) if not np.isfinite(v))
            stopped = f"{where}: the measured joint positions are not finite ({bad}); run stopped, log kept"
            log.event(k, "error", stopped)
            break
        try:
            out = source(theta, k)
        except StopRun as exc:
            stopped = f"{where}: {exc}"
            log.event(k, "error", stopped)
            break
        except Exception as exc:  # the runner never dies on arithmetic: this run stops, the next ones run
            _reraise_interrupt(exc)
            stopped = failed = f"{where}: the controller failed ({_cause(exc)}); run stopped, log kept"
            log.event(k, "error", stopped)
            break
        if not np.isfinite(out.qdot.sum() + out.err.sum()):
            what = "q̇" if not np.isfinite(out.qdot.sum()) else "a task error"
            stopped = f"{where}: {what} is not finite; run stopped, log kept"
            log.event(k, "error", stopped)
            break
        if out.fallback:
            log.event(k, "warn", f"solver status '{out.status}': fallback command used")
        try:
            theta_next = sim.step(out.qdot, dt)
        except NumericalError as exc:
            stopped = f"{where}: {exc}"
            log.event(k, "error", stopped)
            break
        except Exception as exc:
            _reraise_interrupt(exc)
            stopped = failed = f"{where}: the simulator failed ({_cause(exc)}); run stopped, log kept"
            log.event(k, "error", stopped)
            break
        log.append(k * dt, theta, out.qdot, out.err, out.sigma_min, out.damping, out.chi, out.tick_us,
                   out.solve_us, out.status, out.fallback, sim.at_stop, out.x1, out.x2, out.x_a, out.x_r,
                   out.margins)
        if sim.stop_events > events_seen:
            hit = ", ".join(n for n, s in zip(names, sim.at_stop) if s)
            log.event(k, "warn", f"mechanical stop: {hit}")
            events_seen = sim.stop_events
        theta = theta_next
        if on_tick is not None:
            on_tick(k)
    if failed:
        log.meta.incomplete, log.meta.incomplete_reason = True, failed
    log.meta.tracking, log.meta.reference_paths = tracking(log, scenario.tasks, scenario.spec.settle)
    return RunResult(log, summarize(log), stopped, sim, failed)


def _reraise_interrupt(exc: BaseException) -> None:
    """A signal that lands inside compiled code comes back as a SystemError ("returned a result
    with an exception set") whose context is the KeyboardInterrupt: an interrupt, not a failure."""
    seen, e = set(), exc
    while e is not None and id(e) not in seen:
        if isinstance(e, KeyboardInterrupt):
            raise e from None
        seen.add(id(e))
        e = e.__cause__ or e.__context__


def _cause(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def run(scenario: Scenario, controller: str, simulator: Simulator | None = None,
        on_tick: Callable[[int], None] | None = None) -> RunResult:
    """Run ``scenario`` for its duration under ``controller``, computed in this process."""
    sim = simulator if simulator is not None else make_simulator(scenario.robot, scenario.spec.simulator,
                                                                 source=str(scenario.path))
    return drive(scenario, controller, local_source(scenario.control_step(controller)), sim, on_tick)
