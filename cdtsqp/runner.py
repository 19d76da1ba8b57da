"""The control loop: Θ → kinematics → CDTS → tasks → controller → q̇ → simulator, tick after tick.

:class:`ControlStep` is one control tick (also used by ``cdtsqp tick`` and the service);
:func:`run` drives a simulator with it, fills a :class:`~cdtsqp.runlog.RunLog` and returns it
with its summary. The recorded tick time covers kinematics to q̇ and excludes logging and the
simulator.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from math import sqrt
from typing import NamedTuple

import numpy as np

from cdtsqp.cdts import Cdts, CdtsTracker
from cdtsqp.controller import Command, ControlProblem, make_controller
from cdtsqp.errors import NumericalError, SpecError
from cdtsqp.level_kernel import LevelKernel
from cdtsqp.limits import VelocityBox
from cdtsqp.runlog import RunLog, RunMeta
from cdtsqp.scenario import Scenario
from cdtsqp.spec import ChiSpec
from cdtsqp.sim import Simulator, make_simulator
from cdtsqp.summary import Summary, summarize
from cdtsqp.tasks import PrimitiveTask, Task
from cdtsqp.terms import TaskTerms, stack


class StepResult(NamedTuple):
    """One control tick: the command and what it was computed from."""

    command: Command
    cdts: Cdts
    levels: list[list[TaskTerms]]  # what the controller saw (the main level may be one merged task)
    chi: float  # [1]
    err_norms: np.ndarray  # (k,) ‖e‖ per task, in the order of the spec


class ControlStep:
    """One controller bound to one scenario, with its own state (x_r branch, warm start)."""

    def __init__(self, scenario: Scenario, controller: str):
        if controller not in scenario.spec.controllers:
            raise SpecError(scenario.path, "controllers",
                            f"one of the spec's controllers: {', '.join(scenario.spec.controllers)}", repr(controller))
        self.scenario, self.name = scenario, controller
        self.config = scenario.spec.controllers[controller]
        self.controller = make_controller(controller, self.config)
        self.tracker = CdtsTracker()
        r = scenario.robot
        self.box = VelocityBox(r.q_min, r.q_max, r.v_max, scenario.dt, float(getattr(self.config, "limit_gain", 0.5)))
        # Per priority level, the positions of its tasks in the spec's order (fixed for a scenario:
        # new targets replace tasks in place, keeping their priorities).
        prios = sorted({t.priority for t in scenario.tasks})
        self._levels = [[i for i, t in enumerate(scenario.tasks) if t.priority == p] for p in prios]
        groups = scenario.groups
        self._grouping = [k > 0 and len({groups[scenario.tasks[i].name] for i in idx}) < len(idx)
                          for k, idx in enumerate(self._levels)]
        self._chi = None if isinstance(scenario.spec.chi, ChiSpec) else float(scenario.spec.chi)
        # One level holding every task in the spec's order, ungrouped: the terms list is the level.
        self._flat = self._levels == [list(range(len(scenario.tasks)))] and not self._grouping[0]
        self._level_index = [np.array(idx, dtype=np.intp) for idx in self._levels]
        # the levels' compiled kernels (cdtsqp/level_kernel.py) for the task list they were built from
        self._kernels: tuple[tuple, list[LevelKernel] | None] = ((), None)
        self._weighted = bool(self.controller.weighted)  # how the kernels merge the main level

    def _grouped(self, terms: list[TaskTerms]) -> list[TaskTerms]:
        """Stack the tasks of each secondary group into one TaskTerms (√w-scaled, gains folded in)."""
        groups = self.scenario.groups
        out: dict[str, list[TaskTerms]] = {}
        for t in terms:
            out.setdefault(groups[t.name], []).append(t)
        merged = []
        for g, ts in out.items():
            if len(ts) == 1:
                merged.append(ts[0])
                continue
            st = stack(ts, weighted=True)
            merged.append(TaskTerms(g, st.Ke, st.N, 1.0, 1.0, st.dof))
        return merged

    def reset(self) -> None:
        """Forget controller state (warm starts, x_r branch)."""
        self.tracker.reset()
        self.controller.reset()

    def _level_kernels(self, tasks: list[Task]) -> list[LevelKernel] | None:
        """One compiled kernel per level for this task list, or None if a level has a task the
        kernels do not evaluate; rebuilt when the list's tasks change (new targets)."""
        key = tuple(tasks)
        if key != self._kernels[0]:
            n = self.scenario.robot.n
            ks = [LevelKernel.build([tasks[i] for i in idx], n, self._weighted) for idx in self._levels]
            self._kernels = (key, None if any(k is None for k in ks) else ks)
        return self._kernels[1]

    def _compiled(self, kernels: list[LevelKernel], tick: tuple, theta: np.ndarray) -> tuple[list, np.ndarray] | None:
        """(levels, ‖e‖ per task) from the compiled kernels, or None if a value is not finite (the
        Python path then builds the terms, and the controller reports them). The main level is one
        merged task; lower levels go task by task (eq. 9 and the QP's χ weights blend them), with
        secondary groups merged as in the Python path."""
        if self._flat:  # one level, the spec's order
            out = kernels[0](tick, theta)
            return None if out is None else ([[out.merged]], out.err)
        outs = [k(tick, theta) for k in kernels]
        if None in outs:
            return None
        levels = [[outs[0].merged]]
        for kern, o, grouped in zip(kernels[1:], outs[1:], self._grouping[1:]):
            levels.append(self._grouped(kern.split(o)) if grouped else kern.split(o))
        err = np.empty(len(self.scenario.tasks))
        for idx, o in zip(self._level_index, outs):
            err[idx] = o.err
        return levels, err

    def problem(self, c: Cdts, theta: np.ndarray) -> tuple[ControlProblem, np.ndarray]:
        """The tick's ControlProblem from the CDTS ``c`` at Θ [rad], and ‖e‖ per task (spec order)."""
        s = self.scenario
        chi = self._chi if self._chi is not None else s.chi(theta)
        lb, ub = self.box(theta) if self.controller.uses_bounds else (None, None)  # (the closed form ignores it)
        kernels = self._level_kernels(s.tasks) if c.tick is not None else None
        if kernels is not None:
            compiled = self._compiled(kernels, c.tick, theta)
            if compiled is not None:
                return ControlProblem(compiled[0], lb, ub, chi), compiled[1]
        terms = [task.terms(c, theta) for task in s.tasks]  # the list object each tick (replaced in place)
        err = np.array([sqrt(t.e.dot(t.e)) for t in terms])
        if self._flat:
            ordered = [terms]
        else:
            ordered = [self._grouped([terms[i] for i in idx]) if grouped else [terms[i] for i in idx]
                       for idx, grouped in zip(self._levels, self._grouping)]
        return ControlProblem(ordered, lb, ub, chi), err

    def __call__(self, theta: np.ndarray) -> StepResult:
        """Compute q̇ [rad/s] at measured Θ [rad]."""
        c = self.tracker.track(self.scenario.robot, theta)
        problem, err = self.problem(c, theta)
        cmd = self.controller.compute(problem)
        return StepResult(cmd, c, problem.levels, problem.chi, err)


class RunResult(NamedTuple):
    log: RunLog
    summary: Summary
    stopped: str | None  # why the run stopped early (a NaN), or None
    simulator: Simulator  # the simulator as it ended (e.g. for render_frames)


def run_meta(scenario: Scenario, controller: str, simulator: str) -> RunMeta:
    """The metadata of a run of ``scenario`` under ``controller``."""
    r, spec = scenario.robot, scenario.spec
    targets, prims = {}, {}
    for t in scenario.tasks:
        if isinstance(t, PrimitiveTask):
            targets[t.name], prims[t.name] = list(t.target), [t.primitive.name]
        elif hasattr(t, "target"):
            targets[t.name] = list(np.atleast_1d(t.target))
    return RunMeta(
        spec_name=scenario.name, spec_path=str(scenario.path), controller=controller,
        controller_config=spec.controllers[controller].model_dump(mode="json"),
        robot=r.name, descriptor_path=str(r.descriptor_path), model_path=str(r.model_path),
        joint_names=r.joint_names, task_names=tuple(t.name for t in scenario.tasks),
        tolerances={t.name: float(t.tolerance) for t in scenario.tasks},
        dt=spec.dt, duration=spec.duration, simulator=simulator,
        q_min=r.q_min, q_max=r.q_max, v_max=r.v_max, targets=targets, task_primitives=prims)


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
                          cmd.solve_us, cmd.status, cmd.fallback, c.x1, c.x2, c.x_a, c.x_r)

    return compute


def drive(scenario: Scenario, controller: str, source: TickSource, sim: Simulator,
          on_tick: Callable[[int], None] | None = None) -> RunResult:
    """The loop: measure Θ, get a command from ``source``, step ``sim``, log; for the duration.

    A non-finite measurement, command or error, a StopRun from the source, or a NumericalError
    from the simulator stops the run at that tick with an error event; the log so far is kept.
    """
    log = RunLog(run_meta(scenario, controller, sim.name), scenario.ticks)
    theta = sim.reset(scenario.theta0)
    dt, stopped, events_seen = scenario.dt, None, 0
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
        log.append(k * dt, theta, out.qdot, out.err, out.sigma_min, out.damping, out.chi, out.tick_us,
                   out.solve_us, out.status, out.fallback, sim.at_stop, out.x1, out.x2, out.x_a, out.x_r)
        if sim.stop_events > events_seen:
            hit = ", ".join(n for n, s in zip(names, sim.at_stop) if s)
            log.event(k, "warn", f"mechanical stop: {hit}")
            events_seen = sim.stop_events
        theta = theta_next
        if on_tick is not None:
            on_tick(k)
    return RunResult(log, summarize(log), stopped, sim)


def run(scenario: Scenario, controller: str, simulator: Simulator | None = None,
        on_tick: Callable[[int], None] | None = None) -> RunResult:
    """Run ``scenario`` for its duration under ``controller``, computed in this process."""
    sim = simulator if simulator is not None else make_simulator(scenario.robot, scenario.spec.simulator,
                                                                 source=str(scenario.path))
    return drive(scenario, controller, local_source(ControlStep(scenario, controller)), sim, on_tick)
