"""Moving targets in one tick: each tracked reference's h_des(t), ḣ_des(t) and its feed-forward
(docs/design.md §4.1).

A task whose ``trajectory`` is set (``Task.trajectory``: tasks/trajectory.py) tracks
``h_des(t)``. At every tick :class:`MovingTargets` evaluates the references at the step's time and
writes ``h_des`` and, with feed-forward on, ``ḣ_des`` into the level kernels in place, one
compiled call per task (:meth:`cdtsqp.tasks.kernel.LevelKernel.track`: no rebuild); the Python
path gets the same numbers from :meth:`terms` (the task at ``h_des``, and ``e + f/K`` so the
controller's ``K e`` becomes ``K e + f``).
"""

from __future__ import annotations

from collections.abc import Sequence
from math import sqrt

import numpy as np

from cdtsqp.cdts.space import Cdts
from cdtsqp.errors import InputError
from cdtsqp.tasks.base import Task
from cdtsqp.tasks.terms import TaskTerms
from cdtsqp.tasks.plan import INVARIANT
from cdtsqp.tasks.trajectory_kernel import pack

Values = dict[int, tuple[np.ndarray, "np.ndarray | None"]]  # task index -> (h_des, ḣ_des or None: no feed-forward)


class MovingTargets:
    """The moving targets of a step's task list; ``levels``: the task indices of each level,
    ``feedforward``: the controller's switch (a task's own ``feedforward`` must be on too)."""

    def __init__(self, levels: Sequence[Sequence[int]], feedforward: bool = True):
        self._pos = {i: (lv, j) for lv, idx in enumerate(levels) for j, i in enumerate(idx)}
        self.feedforward = bool(feedforward)
        self._key: tuple = ()
        self._moving: list[int] = []
        self._packed: dict[int, np.ndarray | None] = {}  # each moving task's reference, packed for its kernel

    def scan(self, tasks: Sequence[Task]) -> list[int]:
        """The indices of the moving tasks (recomputed when the task list changes)."""
        key = tuple(tasks)
        if key == self._key:
            return self._moving
        self._key = key
        self._moving = [i for i, t in enumerate(tasks) if getattr(t, "trajectory", None) is not None]
        self._packed = {i: _packed(tasks[i]) for i in self._moving}
        for i in self._moving:
            t = tasks[i]
            if self.feedforward and t.feedforward and not t.gain > 0:
                raise InputError("ControlStep", f"tasks.{t.name}.gain", "a gain > 0 [1/s] with feed-forward on",
                                 repr(t.gain))
        return self._moving

    def _ff(self, task: Task) -> bool:
        return self.feedforward and task.feedforward

    def values(self, tasks: Sequence[Task], t: float) -> Values:
        """``{task index: (h_des(t), ḣ_des(t) or None)}`` for every moving task, at time t [s]."""
        out: Values = {}
        for i in self.scan(tasks):
            h, rate = tasks[i].trajectory.at(t)
            out[i] = (h, rate if self._ff(tasks[i]) else None)
        return out

    def write(self, kernels: Sequence, tasks: Sequence[Task], t: float) -> None:
        """Make each level kernel track its moving tasks: a packed reference is installed once
        (the kernel evaluates it at each call's t), any other is evaluated here and written
        (a level without a kernel reads them in :meth:`terms`)."""
        for i in self.scan(tasks):
            lv, j = self._pos[i]
            kern = kernels[lv]
            if kern is None:
                continue
            row = self._packed[i]
            if row is None:
                h, rate = tasks[i].trajectory.at(t)
                kern.set_reference(j, h, rate if self._ff(tasks[i]) else None)
            elif kern.installed(j) is not row:
                kern.install(j, row, self._ff(tasks[i]))

    def terms(self, tasks: Sequence[Task], c: Cdts, theta: np.ndarray, t: float) -> tuple[list[TaskTerms], np.ndarray]:
        """Every task's terms on the Python path at time t [s], and ‖e‖ per task: a moving task
        at h_des(t), its ``e`` the error plus f/K (‖e‖ is the error's own norm)."""
        values = self.values(tasks, t) if self.scan(tasks) else {}
        terms, err = [], np.empty(len(tasks))
        for i, task in enumerate(tasks):
            v = values.get(i)
            if v is None:
                tt = task.terms(c, theta)
                err[i] = sqrt(tt.e.dot(tt.e))
            else:
                now = task.with_coefficients(v[0])
                tt = now.terms(c, theta)
                err[i] = sqrt(tt.e.dot(tt.e))
                if v[1] is not None:
                    tt = tt._replace(e=tt.e + now.feedforward_term(c, theta, v[1]) / tt.gain)
            terms.append(tt)
        return terms, err


def _packed(task: Task) -> np.ndarray | None:
    """The task's reference packed for its level kernel, or None (no plan, or a reference that
    does not pack or does not fit the plan's rows: then it is evaluated in Python)."""
    plan = task.plan(0) if hasattr(task, "plan") else None
    if plan is None:
        return None
    row = pack(task.trajectory, plan.kind == INVARIANT)
    return row if row is not None and int(row[4]) == plan.rows else None
