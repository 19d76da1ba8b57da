"""New task targets at runtime (the service's ``set_targets`` and ``tick.targets``).

A target arrives in the format of a spec's ``target:`` mapping and is converted by the task's own
type exactly as the spec's is (:meth:`cdtsqp.tasks.base.Task.with_target`). Tasks are never
modified: a fresh task is built with the new target, so each session keeps its own task list and
a refused target leaves every list as it was (all targets of a request apply, or none).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

from cdtsqp.cdts.space import Cdts
from cdtsqp.errors import InputError
from cdtsqp.scenario.scenario import Scenario
from cdtsqp.tasks import Target, Task


class NonFiniteTarget(InputError):
    """A target holds NaN or ±inf."""


def retarget(task: Task, target: Target, scenario: Scenario, start: Callable[[], Cdts],
             source: str = "targets") -> Task:
    """A copy of ``task`` with ``target``; ``start()`` gives the CDTS relative targets refer to."""
    field = f"targets.{task.name}"
    if not all(math.isfinite(v) for v in target.numbers()):
        raise NonFiniteTarget(source, field, "finite target values", "NaN or inf")
    return task.with_target(target, scenario.context(start, source, field))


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
