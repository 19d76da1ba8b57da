"""Moving targets in one tick: each tracked reference's h_des(t), ḣ_des(t) and its feed-forward
(docs/design.md §4.1).

A task whose ``trajectory`` is set (``Task.trajectory``: tasks/trajectory.py) tracks
``h_des(t)``. At every tick :class:`MovingTargets` evaluates the references at the step's time and
writes ``h_des`` and, with feed-forward on, ``ḣ_des`` into the level kernels in place
(:meth:`cdtsqp.tasks.kernel.LevelKernel.set_reference`: no rebuild); the Python path gets the
same numbers from :meth:`terms` (the task at ``h_des``, and ``e + f/K`` so the controller's
``K e`` becomes ``K e + f``).
"""

from __future__ import annotations

from collections.abc import Sequence
from math import sqrt

import numpy as np

from cdtsqp.cdts.space import Cdts
from cdtsqp.errors import InputError
from cdtsqp.tasks.base import Task
from cdtsqp.tasks.terms import TaskTerms

Values = dict[int, tuple[np.ndarray, "np.ndarray | None"]]  # task index -> (h_des, ḣ_des or None: no feed-forward)


class MovingTargets:
    """The moving targets of a step's task list; ``levels``: the task indices of each level,
    ``feedforward``: the controller's switch (a task's own ``feedforward`` must be on too)."""

    def __init__(self, levels: Sequence[Sequence[int]], feedforward: bool = True):
        self._pos = {i: (lv, j) for lv, idx in enumerate(levels) for j, i in enumerate(idx)}
        self.feedforward = bool(feedforward)
        self._key: tuple = ()
        self._moving: list[int] = []

    def _scan(self, tasks: Sequence[Task]) -> None:
        key = tuple(tasks)
        if key == self._key:
            return
        self._key = key
        self._moving = [i for i, t in enumerate(tasks) if getattr(t, "trajectory", None) is not None]
        for i in self._moving:
            t = tasks[i]
            if self.feedforward and t.feedforward and not t.gain > 0:
                raise InputError("ControlStep", f"tasks.{t.name}.gain", "a gain > 0 [1/s] with feed-forward on",
                                 repr(t.gain))

    def evaluate(self, tasks: Sequence[Task], t: float) -> Values:
        """``{task index: (h_des(t), ḣ_des(t) or None)}`` for every moving task, at time t [s]."""
        self._scan(tasks)
        out: Values = {}
        for i in self._moving:
            task = tasks[i]
            h, rate = task.trajectory.at(t)
            out[i] = (h, rate if self.feedforward and task.feedforward else None)
        return out

    def write(self, kernels: Sequence, values: Values) -> None:
        """Write the values into the level kernels (a level without one reads them in :meth:`terms`)."""
        for i, (h, rate) in values.items():
            lv, j = self._pos[i]
            kern = kernels[lv]
            if kern is not None:
                kern.set_reference(j, h, rate)

    @staticmethod
    def terms(tasks: Sequence[Task], c: Cdts, theta: np.ndarray, values: Values) -> tuple[list[TaskTerms], np.ndarray]:
        """Every task's terms on the Python path, and ‖e‖ per task: a moving task at h_des, its
        ``e`` the error plus f/K (‖e‖ is the error's own norm)."""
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
                    tt = tt._replace(e=tt.e + now.feedforward_term(c, v[1]) / tt.gain)
            terms.append(tt)
        return terms, err
