"""One robot's session with the controller service: its own controller state, tasks and log.

A session owns a :class:`~cdtsqp.run.runner.ControlStep` (x_r branch, solver warm start) on its own
copy of the scenario's task list, so sessions never share state. Every request is checked in
full before anything changes: a refused request (:class:`Refused`) leaves the session exactly
as it was. Accepted ticks are appended to a :class:`~cdtsqp.run.runlog.RunLog` (no allocation); the
service writes the log to a Rerun recording when the session closes.

Memory is bounded per session (docs/protocol.md, "Limits"): the log starts small and grows with
the ticks actually received, a log handed to the writer is a compact copy of its rows only, a
log with no tick is never written (no file), and at most ``MAX_EVENTS`` text events are kept per
log segment (the rest are counted in one closing event).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from cdtsqp.cdts.space import cdts
from cdtsqp.errors import InputError
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.run.runlog import RunLog
from cdtsqp.run.runner import run_meta
from cdtsqp.scenario.retarget import NonFiniteTarget, retargeted
from cdtsqp.scenario.scenario import Scenario
from cdtsqp.scenario.spec import Target
from cdtsqp.service.fastpath import FastTick
from cdtsqp.service.protocol import MAX_TARGET_VALUE, MAX_TIME_S, WORKSPACE_M, Status, Tick
from cdtsqp.service.stats import StepTimes
from cdtsqp.service.warmup import Pace, WarmStep
from cdtsqp.tasks.base import Task
from cdtsqp.tasks.primitive import PrimitiveTask, target_coefficients
from cdtsqp.tasks.trajectory import Held, Shifted

_NAN8 = [math.nan] * 8
#: Rows a session's log starts with; it doubles when full (a session's memory follows its ticks).
INITIAL_ROWS = 256
#: Text events kept per log segment (fallbacks, safe stops, target changes); later ones are counted.
MAX_EVENTS = 1000


def compact(log: RunLog) -> RunLog:
    """A copy of ``log`` holding exactly its rows (what is pickled to the writer, not the capacity)."""
    arrays = {name: getattr(log, name) for name in RunLog._ARRAYS}
    return RunLog.from_arrays(log.meta, arrays, list(log.status_names), list(log.events))


def _bounded(target: Target, field: str) -> None:
    """Refuse (OUT_OF_RANGE) a finite target beyond the workspace bound (docs/protocol.md)."""
    if target.position is not None and math.hypot(*target.position) > WORKSPACE_M:
        raise Refused(Status.OUT_OF_RANGE, f"targets.{field}.position: a translation of at most {WORKSPACE_M:g} m "
                                           f"(the workspace bound), got {math.hypot(*target.position):.6g} m")
    if target.distance is not None and target.distance > WORKSPACE_M:
        raise Refused(Status.OUT_OF_RANGE, f"targets.{field}.distance: at most {WORKSPACE_M:g} m (the workspace "
                                           f"bound), got {target.distance:.6g} m")
    big = [v for v in target.numbers() if abs(v) > MAX_TARGET_VALUE]
    if big:
        raise Refused(Status.OUT_OF_RANGE, f"targets.{field}: values of magnitude at most {MAX_TARGET_VALUE:g}, "
                                           f"got {big[0]:.6g}")


def _finite(a: np.ndarray) -> bool:
    """Every entry of the 1-D ``a`` is finite (a finite sum of Python floats says so at once)."""
    return math.isfinite(sum(a.tolist())) or bool(np.isfinite(a).all())


class Refused(Exception):
    """A request the service answers with an error reply (and no state change)."""

    def __init__(self, status: Status, why: str):
        self.status = status
        super().__init__(why)


class Session:
    """Controller state of one robot connection (see the module docstring)."""

    def __init__(self, sid: str, scenario: Scenario, controller: str, recording: Path | None,
                 segment_ticks: int, now: float, warm: bool = False):
        self.id, self.controller = sid, controller
        self.client = b""  # key of the client that opened it (the service's per-client limit)
        self.scenario = dataclasses.replace(scenario, tasks=list(scenario.tasks))  # own task list
        self.step = self.scenario.control_step(controller)
        self.recording, self.segment_ticks = recording, max(int(segment_ticks), 1)
        self.segments: list[tuple[RunLog, Path | None]] = []  # full logs waiting to be written
        self.segment_no = 0  # index of the current log segment
        self.log = self._new_log()
        self.n = scenario.robot.n
        self.task_names = [t.name for t in scenario.tasks]
        self._task_index = {name: i for i, name in enumerate(self.task_names)}
        self.last_seq: int | None = None
        self.last_q: np.ndarray | None = None
        self.last_x_r: np.ndarray | None = None
        self.last_seen = now  # [s] monotonic time of the last accepted request
        self.ticks = 0
        self._no_stop = np.zeros(self.n, dtype=bool)
        self._dropped_events = 0  # events of the current segment not kept (beyond MAX_EVENTS)
        self.step_times = StepTimes()  # compute times [µs] of the segments finished so far
        # warm-up steps (service/warmup.py): the tick period, and a ControlStep of their own
        self.pace, self.warm_step = (Pace(), WarmStep(self.scenario.control_step(controller))) if warm else (None, None)
        self._streamed: tuple[str, int, int] | None = None  # (tasks, first, last tick) of targets changed tick after tick

    def _new_log(self) -> RunLog:
        cap = min(self.scenario.ticks, self.segment_ticks, INITIAL_ROWS)
        return RunLog(run_meta(self.scenario, self.controller, "remote"), cap)

    def _event(self, tick: int, level: str, text: str) -> None:
        if len(self.log.events) < MAX_EVENTS:
            self.log.event(tick, level, text)
        else:
            self._dropped_events += 1

    def _finished(self, log: RunLog) -> RunLog:
        """The current segment's log, compact, with the count of events not kept (its step times
        counted in ``step_times``)."""
        self._end_stream()
        self.step_times.add(log.tick_us)
        if self._dropped_events:
            log.event(max(log.ticks - 1, 0), "warn", f"{self._dropped_events} more events not recorded "
                                                     f"(at most {MAX_EVENTS} per recording)")
            self._dropped_events = 0
        return compact(log)

    def segment_path(self, index: int) -> Path | None:
        """Recording path of log segment ``index`` (0: the announced path; then ``stem.1.rrd``...)."""
        if self.recording is None or index == 0:
            return self.recording
        return self.recording.with_name(f"{self.recording.stem}.{index}{self.recording.suffix}")

    # ------------------------------------------------------------------ checks (no state change)

    def _targets(self, targets: Mapping[str, Target], q: np.ndarray | None) -> list[Task]:
        r = self.scenario.robot

        def start():
            theta = q if q is not None else (self.last_q if self.last_q is not None else self.scenario.theta0)
            return cdts(arm_poses(r, theta), self.last_x_r)

        for name, target in targets.items():
            _bounded(target, name)
            if target.samples is not None:  # the service reads no file a client names
                raise Refused(Status.BAD_TARGET, f"targets.{name}.samples: a CSV file is for specs; send "
                                                 "waypoints (or a target with its rate) instead")
        try:
            tasks = retargeted(self.scenario.tasks, targets, self.scenario, start, source="targets")
        except NonFiniteTarget as exc:
            raise Refused(Status.NON_FINITE, str(exc)) from None
        except InputError as exc:
            raise Refused(Status.BAD_TARGET, str(exc)) from None
        except (ArithmeticError, ValueError) as exc:  # a target the task's arithmetic cannot take
            raise Refused(Status.OUT_OF_RANGE, f"a target the task can compute ({type(exc).__name__}: {exc})") from None
        for t, old in zip(tasks, self.scenario.tasks):
            if t is not old and not all(math.isfinite(v) for v in t.target_coefficients()):
                raise Refused(Status.OUT_OF_RANGE, f"targets.{t.name}: a target whose coefficients are finite "
                                                   "(it overflows; stay inside the workspace bound)")
        return tasks

    def _checked_q(self, msg: Tick) -> np.ndarray:
        q = np.array(msg.q, dtype=np.float64)
        if q.shape != (self.n,):
            raise Refused(Status.BAD_LENGTH, f"q has {q.size} values; expected {self.n}, one per joint: "
                                             f"{', '.join(self.scenario.robot.joint_names)}")
        if not (math.isfinite(msg.t + sum(msg.q)) or np.isfinite(q).all() and math.isfinite(msg.t)):
            bad = np.flatnonzero(~np.isfinite(q)).tolist()
            raise Refused(Status.NON_FINITE, f"finite q [rad] and t [s]; non-finite q at joints {bad}"
                          if bad else f"a finite t [s], got {msg.t}")
        if abs(msg.t) > MAX_TIME_S:
            raise Refused(Status.OUT_OF_RANGE, f"a tick time |t| ≤ {MAX_TIME_S:g} s (recordings store time in "
                                               f"int64 nanoseconds), got {msg.t:.6g} s")
        if self.last_seq is not None and msg.seq <= self.last_seq:
            what = "repeated" if msg.seq == self.last_seq else "out of order"
            raise Refused(Status.BAD_SEQUENCE, f"seq {msg.seq} is {what}: the last accepted tick had seq "
                                               f"{self.last_seq}; seq must increase")
        return q

    # ------------------------------------------------------------------ requests

    def _plain_targets(self, targets: Mapping[str, Target]) -> list[Task] | None:
        """The task list with ``targets`` applied through their coefficients (``with_coefficients``,
        as ``ControlStep.set_target`` streams them, docs/design.md §4.1) when every target is a
        constant absolute one of a primitive task that :meth:`_targets` accepts unchanged; None
        otherwise (then :meth:`_targets` decides, with its error replies). The same coefficients
        (``target_coefficients``) as the full path, without rebuilding the task from the spec."""
        tasks = self.scenario.tasks
        out = list(tasks)
        for name, target in targets.items():
            i = self._task_index.get(name)
            old = tasks[i] if i is not None else None
            if not isinstance(old, PrimitiveTask) or target.relative or target.trajectory() is not None \
                    or target.rate is not None or target.samples is not None:
                return None
            if target.position is not None and math.hypot(*target.position) > WORKSPACE_M:
                return None  # OUT_OF_RANGE: _targets words it
            try:
                type(old).check_target(old.spec_name, target)
                out[i] = old.with_coefficients(target_coefficients(old.primitive, target, None))
            except (InputError, ValueError, ArithmeticError):
                return None
        return out

    def _apply(self, tasks: list[Task], tick: int) -> list[Task]:
        """Put ``tasks`` in place (the ControlStep reads the list); returns the changed ones."""
        changed = [t for t, old in zip(tasks, self.scenario.tasks) if t is not old]
        for t in changed:  # a new trajectory starts now (docs/design.md §4.1)
            if t.trajectory is not None and not isinstance(t.trajectory, Held):
                t.trajectory = Shifted(t.trajectory, self.step.time)
        self.scenario.tasks[:] = tasks
        names = ", ".join(t.name for t in changed)
        run = self._streamed
        if run is not None and run[0] == names and tick == run[2] + 1:  # streamed tick after tick: one event per run
            self._streamed = (names, run[1], tick)
        else:
            self._end_stream()
            self._event(tick, "info", "targets changed: " + names)
            self._streamed = (names, tick, tick)
        return changed

    def _end_stream(self) -> None:
        """Close the current run of ticks that changed the same targets (one event for all of it)."""
        run, self._streamed = self._streamed, None
        if run is not None and run[2] > run[1]:
            self._event(run[2], "info", f"targets changed on every tick from {run[1]} to {run[2]}: {run[0]}")

    def set_targets(self, targets: Mapping[str, Target], now: float) -> dict:
        """The ``ack`` reply; targets apply from the next tick on."""
        tasks = self._targets(targets, None)
        changed = {t.name: t.target_coefficients() for t in self._apply(tasks, self.log.ticks)}
        self.last_seen = now
        return {"type": "ack", "status": int(Status.OK), "session": self.id, "targets": changed}

    def tick(self, msg: Tick | FastTick, now: float) -> dict:
        """The ``command`` reply to a tick (Refused if the tick is bad; then nothing changed).
        A FastTick's targets (plain ones, fastpath.fast_targets) go through their coefficients."""
        arrived = time.perf_counter()  # [s] (the warm-up's clock: service/warmup.py)
        q = self._checked_q(msg)
        tasks = None
        if msg.targets:
            tasks = (self._plain_targets(msg.targets) if type(msg) is FastTick else None) or self._targets(msg.targets, q)
        # ---- accepted: from here on the session changes
        if self.log.ticks >= self.segment_ticks:
            self.segments.append((self._finished(self.log), self.segment_path(self.segment_no)))
            self.segment_no += 1
            self.log = self._new_log()
        k = self.log.ticks
        if tasks is not None:
            self._apply(tasks, k)
        t0 = time.perf_counter_ns()
        try:
            res = self.step(q)
            cmd = res.command
            why = None if _finite(cmd.qdot) else "q̇ is not finite"
            if why is None and not _finite(res.err_norms):
                why = "a task error is not finite"
        except Exception as exc:  # noqa: BLE001 — any failure of the step becomes a safe stop
            res, cmd, why = None, None, f"{type(exc).__name__}: {exc}"
        compute_us = (time.perf_counter_ns() - t0) * 1e-3
        self.last_seq, self.last_q, self.last_seen = msg.seq, q, now
        self.ticks += 1
        if self.pace is not None:
            self.pace.arrived(arrived)
        if why is None:
            c = res.cdts
            qdot, err, chi = cmd.qdot, res.err_norms, res.chi
            status = Status.FALLBACK if cmd.fallback else Status.OK
            solver, sigma, damping = cmd.status, cmd.sigma_min, cmd.damping
            poses = (c.x1, c.x2, c.x_a, c.x_r)
            self.last_x_r = c.x_r
            if cmd.fallback:
                self._event(k, "warn", f"solver status '{cmd.status}': fallback command used")
        else:
            status, solver = Status.SAFE_STOP, f"safe stop (q̇ = 0): the control step failed ({why})"
            qdot, err, chi = np.zeros(self.n), np.full(len(self.task_names), np.nan), math.nan
            sigma = damping = math.nan
            poses = (np.array(_NAN8),) * 4
            self._event(k, "error", f"tick seq {msg.seq}: {solver}")
        solve_us = cmd.solve_us if cmd is not None else 0.0
        self.log.append(msg.t, q, qdot, err, sigma, damping, chi, compute_us, solve_us, solver,
                        status != Status.OK, self._no_stop, *poses)
        return {
            "type": "command", "status": int(status), "session": self.id, "seq": msg.seq,
            "qdot": qdot.tolist(), "fallback": status != Status.OK,
            "diagnostics": {
                "task_errors": dict(zip(self.task_names, err.tolist())),
                "sigma_min": float(sigma), "damping": float(damping), "chi": float(chi),
                "solver_status": solver, "compute_us": compute_us, "service_us": compute_us, "solve_us": float(solve_us),
                "iterations": int(cmd.iterations) if cmd is not None else 0,
                "x1": poses[0].tolist(), "x2": poses[1].tolist(), "x_a": poses[2].tolist(),
                "x_r": poses[3].tolist()},
            "ref": msg.ref}

    def full_segments(self) -> list[tuple[RunLog, Path]]:
        """Log segments that reached ``segment_ticks`` (to be written now, freeing their memory)."""
        out, self.segments = self.segments, []
        return [(log, p) for log, p in out if p is not None]

    @property
    def warm_ups(self) -> int:
        """Warm-up steps run for this session (serve --warm-us)."""
        return self.warm_step.count if self.warm_step is not None else 0

    @property
    def written(self) -> bool:
        """True when the session has a recording (it records and computed at least one tick)."""
        return self.recording is not None and self.ticks > 0

    def close(self) -> list[tuple[RunLog, Path]]:
        """Every log segment not yet written, with its recording path (empty when not recording);
        a segment without ticks is left out: a session with no tick writes no file. The session
        keeps no log afterwards."""
        last = (self._finished(self.log), self.segment_path(self.segment_no)) if self.log.ticks else None
        out = self.segments + ([last] if last else [])
        self.segments = []
        self.log = None  # type: ignore[assignment] — closed: nothing retained
        return [(log, p) for log, p in out if p is not None]
