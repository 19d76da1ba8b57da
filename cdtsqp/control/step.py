"""One control tick Θ -> q̇: kinematics, CDTS, tasks, controller."""

from __future__ import annotations

from math import sqrt
from typing import NamedTuple

import numpy as np

from cdtsqp.cdts.space import Cdts, CdtsTracker
from cdtsqp.control.base import Command, ControlProblem
from cdtsqp.control.factory import make_controller
from cdtsqp.errors import SpecError
from cdtsqp.limits.velocity_box import VelocityBox
from cdtsqp.scenario.scenario import Scenario
from cdtsqp.scenario.spec import ChiSpec
from cdtsqp.tasks.base import Task
from cdtsqp.tasks.kernel import LevelKernel
from cdtsqp.tasks.terms import TaskTerms, stack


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
        # the levels' compiled kernels (cdtsqp/tasks/kernel.py) for the task list they were built from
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
