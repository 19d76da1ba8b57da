"""The task interface: an error and a task matrix per tick, and everything a task type owns.

Every task returns :class:`~cdtsqp.tasks.terms.TaskTerms` with ``ė = −N q̇`` (docs/design.md
§4). A task type is one class in one module of this package, and it owns all that is specific
to it — the ``primitive:`` names a spec uses for it (``spec_names``), which target fields it
takes (:meth:`Task.check_target`), how it is built from a spec (:meth:`Task.from_spec`), its
unit, how it is retargeted (:meth:`Task.with_target`) and its compiled plan (:meth:`Task.plan`,
or None: its level is then evaluated in Python). Other modules ask the task; they never branch
on its class. A subclass registers itself in :data:`TASK_TYPES` by defining ``spec_names``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from math import isfinite
from typing import TYPE_CHECKING, Any, ClassVar, NamedTuple

import numpy as np

from cdtsqp.errors import InputError
from cdtsqp.tasks.terms import TaskTerms

if TYPE_CHECKING:
    from cdtsqp.cdts.space import Cdts
    from cdtsqp.robot.model import Robot
    from cdtsqp.tasks.plan import Plan
    from cdtsqp.tasks.target import Target

TASK_TYPES: dict[str, type[Task]] = {}  # spec name (``primitive:``) -> task type


class BuildContext(NamedTuple):
    """What a task type may read when it is built from a spec or given a new target."""

    robot: Robot
    theta0: np.ndarray  # Θ at the start [rad] (posture target 'start')
    start: Callable[[], Cdts]  # the CDTS that relative targets refer to (computed on demand)
    main_matrix: Callable[[np.ndarray], tuple[np.ndarray, int]]  # the main level's N at Θ, its rank
    source: str  # the file (or "targets") errors name
    field: str  # the field errors name, e.g. "tasks[2].target"
    error: type[InputError] = InputError  # SpecError for specs
    frame: str | None = None  # the spec's ``frame:`` (frame_* tasks: a frame of the model)


class Task:
    """Base class: ``terms(c, theta)`` returns this tick's error and task matrix."""

    spec_names: ClassVar[tuple[str, ...]] = ()  # the spec's ``primitive:`` names this type builds
    derived: ClassVar[bool] = False  # computed from the main level's tasks (not part of that level's N)
    name: str
    gain: float  # K  [1/s]
    weight: float  # QP weight  [1]
    priority: int  # 1 = main task, 2 = secondary (null space / lower QP level)
    tolerance: float  # convergence threshold on ‖e‖, in the unit of e
    dof: int  # intrinsic rank of N
    target: Any  # what the task drives to (coefficients, Θ_des, a value)
    trajectory: Any = None  # a moving target (tasks/trajectory.py: at(t) -> h_des, ḣ_des), or None
    feedforward: bool = True  # with a reference: add the feed-forward f of docs/design.md §4.1

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for name in cls.__dict__.get("spec_names", ()):
            TASK_TYPES[name] = cls

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        raise NotImplementedError

    # ---------------------------------------------------------------- what the type owns
    @property
    def spec_name(self) -> str:
        """The ``primitive:`` name of this task in a spec."""
        return self.spec_names[0]

    @property
    def unit(self) -> str:
        """Unit of the error e and of ‖e‖ (also of ``tolerance``)."""
        return "1"

    @property
    def primitives(self) -> tuple[str, ...]:
        """The CDTS primitives this task reads (recorded in a run's metadata; empty for joint tasks)."""
        return ()

    def common(self) -> dict[str, float]:
        """Gain, weight, priority and tolerance, as the constructors take them."""
        return dict(gain=self.gain, weight=self.weight, priority=self.priority, tolerance=self.tolerance)

    def target_coefficients(self) -> list[float]:
        """The target as plain floats (for replies and logs)."""
        return [float(v) for v in np.atleast_1d(self.target)]

    def plan(self, n: int) -> Plan | None:
        """How the compiled level kernel evaluates this task for an ``n``-joint robot (None: it does not)."""
        return None

    @classmethod
    def check_target(cls, spec_name: str, target: Target | None) -> None:
        """Raise ValueError (the message says what is needed) if ``target`` does not fit this type."""
        if target is not None and target.given():
            raise ValueError(f"{spec_name} takes no target")

    @classmethod
    def from_spec(cls, spec_name: str, name: str, target: Target | None, common: dict[str, float],
                  ctx: BuildContext) -> Task:
        """Build the task a spec's entry describes (``common``: gain, weight, priority, tolerance)."""
        raise NotImplementedError

    def with_target(self, target: Target, ctx: BuildContext) -> Task:
        """A fresh copy of this task driven to ``target`` (the task itself is never changed)."""
        try:
            type(self).check_target(self.spec_name, target)
        except ValueError as exc:
            raise ctx.error(ctx.source, ctx.field, f"a target for a {self.spec_name} task ({exc})") from None
        fresh = type(self).from_spec(self.spec_name, self.name, target, self.common(), ctx)
        fresh.feedforward = self.feedforward  # the spec's switch, not the target's (docs/design.md §4.1)
        return fresh

    def feedforward_term(self, c: Cdts, theta: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """The feed-forward f [unit of e / s] of a target moving at ``rate`` = ḣ_des, with this
        task's target as h_des: ``ė = −N q̇ + f`` (docs/design.md §4.1)."""
        raise InputError("ControlStep", f"tasks.{self.name}", "a task type that takes a moving target")

    def with_coefficients(self, target: np.ndarray) -> Task:
        """A fresh copy of this task driven to ``target`` given as coefficients, in the form of
        ``self.target`` (InputError when they do not fit: shape, finiteness, unit norm)."""
        raise InputError("set_target", f"targets.{self.name}",
                         f"a task that takes a target; {self.name} ({type(self).__name__}) takes none")

    def _checked(self, target: np.ndarray, shape: tuple[int, ...], what: str) -> np.ndarray:
        """``target`` as a float array of ``shape`` (a copy: the caller may reuse its buffer), finite
        (InputError naming the task otherwise)."""
        v = np.array(target, dtype=float)
        # a finite sum (Python floats: no overflow warning) means every entry is finite; else check each
        if v.shape != shape or not (v.ndim == 1 and isfinite(sum(v.tolist())) or np.isfinite(v).all()):
            raise InputError("set_target", f"targets.{self.name}", f"{what}: {shape[0]} finite values",
                             f"shape {v.shape}" if v.shape != shape else "NaN or inf")
        return v


def task_type(spec_name: str) -> type[Task]:
    """The task type a spec's ``primitive:`` names (KeyError lists the known names)."""
    try:
        return TASK_TYPES[spec_name]
    except KeyError:
        raise KeyError(f"unknown task type {spec_name!r}; known: {', '.join(TASK_TYPES)}") from None


def task_levels(tasks: Sequence[Task], c: Cdts, theta: np.ndarray) -> list[list[TaskTerms]]:
    """Evaluate every task and group the terms by priority level (1 first)."""
    levels: dict[int, list[TaskTerms]] = {}
    for t in tasks:
        levels.setdefault(t.priority, []).append(t.terms(c, theta))
    return [levels[k] for k in sorted(levels)]
