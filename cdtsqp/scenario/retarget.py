"""New task targets at runtime (the service's ``set_targets`` and ``tick.targets``).

A target arrives in the format of a spec's ``target:`` mapping and is converted exactly as the
spec's is (:func:`cdtsqp.scenario.scenario.task_target`). Tasks are never modified: a fresh task is
built with the new target, so each session keeps its own task list and a refused target leaves
every list as it was (all targets of a request apply, or none).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from pydantic import ValidationError

from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.cdts.space import Cdts
from cdtsqp.errors import InputError
from cdtsqp.scenario.scenario import Scenario, task_target
from cdtsqp.scenario.spec import Target, TaskSpec
from cdtsqp.tasks.base import Task
from cdtsqp.tasks.joint import PostureTask
from cdtsqp.tasks.manipulability import Manipulability
from cdtsqp.tasks.primitive import PrimitiveTask


class NonFiniteTarget(InputError):
    """A target holds NaN or ±inf."""


def _numbers(t: Target) -> list[float]:
    out: list[float] = []
    for name in ("position", "quaternion", "rpy"):
        out += list(getattr(t, name) or [])
    out += [v for v in (t.distance, t.value) if v is not None]
    if isinstance(t.joints, dict):
        out += list(t.joints.values())
    return out


def _validated(task: Task, primitive: str, target: Target, source: str) -> TaskSpec:
    try:
        return TaskSpec(name=task.name, primitive=primitive, target=target, gain=task.gain)
    except ValidationError as exc:
        msg = exc.errors()[0]["msg"].removeprefix("Value error, ")
        raise InputError(source, f"targets.{task.name}", f"a target for a {primitive} task ({msg})") from None


def retarget(task: Task, target: Target, scenario: Scenario, start: Callable[[], Cdts],
             source: str = "targets") -> Task:
    """A copy of ``task`` with ``target``; ``start()`` gives the CDTS relative targets refer to."""
    field = f"targets.{task.name}"
    if not all(math.isfinite(v) for v in _numbers(target)):
        raise NonFiniteTarget(source, field, "finite target values", "NaN or inf")
    common = dict(gain=task.gain, weight=task.weight, priority=task.priority, tolerance=task.tolerance)
    if isinstance(task, PrimitiveTask):
        name = task.primitive.name
        ts = _validated(task, name, target, source)
        prim = PRIMITIVES[name]()
        ref = prim.value(start()) if target.relative else np.zeros(prim.size)
        return PrimitiveTask(task.name, prim, task_target(ts, ref), **common)
    if isinstance(task, PostureTask):
        j = _validated(task, "posture", target, source).target.joints
        robot = scenario.robot
        if j == "home":
            q = robot.q_home.copy()
        elif j == "start":
            q = scenario.theta0.copy()
        else:
            q = robot.q_home.copy()
            for name, v in j.items():
                if name not in robot.joint_names:
                    raise InputError(source, f"{field}.joints.{name}", f"a joint of {robot.name}")
                q[robot.joint_names.index(name)] = v
        return PostureTask(task.name, q, **common)
    if isinstance(task, Manipulability):
        value = _validated(task, "manipulability", target, source).target.value
        return Manipulability(task.name, task.reference, value, step=task.step, **common)
    raise InputError(source, field, f"a task that takes a target; {task.name} ({type(task).__name__}) takes none")


def retargeted(tasks: Sequence[Task], targets: Mapping[str, Target], scenario: Scenario,
               start: Callable[[], Cdts], source: str = "targets") -> list[Task]:
    """A new task list with ``targets`` (task name -> Target) applied; InputError names the first bad one."""
    index = {t.name: i for i, t in enumerate(tasks)}
    out = list(tasks)
    for name, target in targets.items():
        if name not in index:
            raise InputError(source, f"targets.{name}", f"a task of the spec: {', '.join(index)}", repr(name))
        out[index[name]] = retarget(tasks[index[name]], target, scenario, start, source)
    return out


def target_coefficients(task: Task) -> list[float]:
    """The target a task drives to, as plain floats (for replies and logs)."""
    return [float(v) for v in np.atleast_1d(getattr(task, "target", np.array([])))]
