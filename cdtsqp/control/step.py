"""One control tick Θ → q̇: kinematics, CDTS, tasks, constraints, controller (docs/design.md §1).

:class:`ControlStep` is built from code — a robot, tasks, a controller (or its config), the
control period and χ — and holds the state of one run (the x_r branch, warm starts). It knows
nothing of YAML specs: :meth:`cdtsqp.scenario.scenario.Scenario.control_step` builds one from a
spec. Targets are inputs of the compiled level kernels, so :meth:`ControlStep.set_target` may be
called every tick.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from math import isfinite, sqrt
from typing import Any, NamedTuple

import numpy as np

from cdtsqp.cdts.space import Cdts, CdtsTracker, cdts
from cdtsqp.control.base import Command, ControlProblem, Controller
from cdtsqp.control.factory import make_controller
from cdtsqp.control.moving import MovingTargets
from cdtsqp.errors import InputError
from cdtsqp.limits.proximity import ProximityChi
from cdtsqp.limits.velocity_box import VelocityBox
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import Robot
from cdtsqp.tasks.base import BuildContext, Task
from cdtsqp.tasks.grouping import Grouping
from cdtsqp.tasks.kernel import LevelKernel
from cdtsqp.tasks.target import Target
from cdtsqp.tasks.trajectory import Held, Shifted
from cdtsqp.tasks.terms import TaskTerms, stack

SOURCE = "ControlStep"  # what errors name as the source of a bad argument given in code


class StepResult(NamedTuple):
    """One control tick: the command and what it was computed from."""

    command: Command
    cdts: Cdts
    levels: list[list[TaskTerms]]  # what the controller saw (the main level may be one merged task)
    chi: float  # [1]
    err_norms: np.ndarray  # (k,) ‖e‖ per task, in the order of the tasks


class ControlStep:
    """One controller driving a robot's tasks: ``step(Θ)`` → :class:`StepResult` with q̇ [rad/s].

    Args:
        robot: the robot (:func:`cdtsqp.robot.model.load_robot`).
        tasks: the tasks; priority 1 is the main level, 2 the secondary one (null space / lower
            QP level). The list object is kept: replacing a task in it (or :meth:`set_target`)
            changes what the next tick drives to.
        controller: a controller object, or a config (:class:`~cdtsqp.control.config.ClosedFormConfig`,
            :class:`~cdtsqp.control.config.QpConfig`, or a mapping such as ``{"type": "qp"}``).
        dt: control period  # [s]
        chi: χ of eq. (9), a number in [0, 1] or a function of Θ (a
            :class:`~cdtsqp.limits.proximity.ProximityChi`: in the velocity box's compiled call)  # [1]
        groups: task name -> secondary group (priority-2 tasks of a group are stacked as one).
        constraints: linear inequalities on q̇ (cdtsqp/limits/), enforced by the QP path only.
        name: labels the controller's outputs when ``controller`` is a config.
    """

    def __init__(self, robot: Robot, tasks: Sequence[Task], controller: Controller | Any, dt: float, *,
                 chi: float | Callable[[np.ndarray], float] = 1.0, groups: Mapping[str, str] | None = None,
                 constraints: Sequence[Any] = (), name: str = "controller"):
        if not (isinstance(dt, (int, float)) and isfinite(dt) and dt > 0):
            raise InputError(SOURCE, "dt", "a finite control period > 0 [s]", repr(dt))
        self.robot, self.dt = robot, float(dt)
        self.tasks: list[Task] = tasks if isinstance(tasks, list) else list(tasks)
        _check_tasks(self.tasks)
        if not hasattr(controller, "compute"):
            controller = make_controller(name, controller)
        self.controller: Controller = controller
        self.name = controller.name
        self.config = getattr(controller, "config", None)
        self.tracker = CdtsTracker()
        self.box = VelocityBox(robot.q_min, robot.q_max, robot.v_max, self.dt,
                               float(getattr(self.config, "limit_gain", 0.5)))
        self.constraints = tuple(constraints)
        self._box_chi = chi if isinstance(chi, ProximityChi) else None  # (VelocityBox.with_chi)
        if callable(chi):
            self._chi, self._chi_of = None, chi
        else:
            if not (0.0 <= float(chi) <= 1.0):
                raise InputError(SOURCE, "chi", "χ in [0, 1] or a function of Θ", repr(chi))
            self._chi, self._chi_of = float(chi), None
        # Per priority level, the positions of its tasks (fixed: new targets replace tasks in
        # place, keeping their priorities).
        prios = sorted({t.priority for t in self.tasks})
        self._levels = [[i for i, t in enumerate(self.tasks) if t.priority == p] for p in prios]
        self.groups = {t.name: t.name for t in self.tasks} | dict(groups or {})
        self._grouping = [k > 0 and len({self.groups[self.tasks[i].name] for i in idx}) < len(idx)
                          for k, idx in enumerate(self._levels)]
        # One level holding every task in order, ungrouped: the terms list is the level.
        self._flat = self._levels == [list(range(len(self.tasks)))] and not self._grouping[0]
        self._level_index = [np.array(idx, dtype=np.intp) for idx in self._levels]
        self._in_order = sum(self._levels, []) == list(range(len(self.tasks)))  # ‖e‖ per task = levels' ‖e‖ in turn
        self._offsets = [idx[0] for idx in self._levels]  # (where each level's norms go when in order)
        self._slot = {i: (lv, j) for lv, idx in enumerate(self._levels) for j, i in enumerate(idx)}  # task -> level, place
        self._slot_of: dict[str, int] = {}  # task name -> its position, as last found (set_target)
        # the levels' compiled kernels (cdtsqp/tasks/kernel.py) for the task list they hold
        self._kernels: tuple[tuple, list[LevelKernel | None] | None] = ((), None)
        self._groupings: dict[int, tuple[LevelKernel, Grouping]] = {}  # per grouped level: its kernel's regrouping
        self._weighted = bool(self.controller.weighted)  # how the kernels merge the main level
        self._last: np.ndarray | None = None  # Θ of the last tick [rad] (relative targets refer to it)
        self.time = 0.0  # [s] of the next tick: moving targets are evaluated at it (docs/design.md §4.1)
        self._moving = MovingTargets(self._levels, bool(getattr(self.config, "feedforward", True)))

    # ---------------------------------------------------------------- targets
    def task(self, name: str) -> Task:
        """The task called ``name`` (InputError lists the names)."""
        return self.tasks[self._index(name)]

    def _index(self, task: str | Task) -> int:
        name = task if isinstance(task, str) else task.name
        i = self._slot_of.get(name)  # where it was last found (the list may have been edited since)
        if i is not None and i < len(self.tasks) and self.tasks[i].name == name:
            return i
        for i, t in enumerate(self.tasks):
            if t.name == name:
                self._slot_of[name] = i
                return i
        raise InputError(SOURCE, "task", f"a task of this step: {', '.join(t.name for t in self.tasks)}", repr(name))

    def set_target(self, task: str | Task, target: Any, theta: np.ndarray | None = None,
                   rate: Any = None) -> Task:
        """Drive ``task`` (its name) to ``target`` from the next tick on; returns the new task.

        ``target`` is either the task's target coefficients (a unit dual quaternion for a pose,
        a unit quaternion, a translation ``[0, x, y, z]`` [m], a squared distance [m²], Θ_des
        [rad]...) or a spec-style :class:`~cdtsqp.tasks.target.Target` (or a mapping of one),
        whose relative targets refer to the CDTS at ``theta`` (default: the last tick's). A
        Target may be a trajectory (waypoints, samples, circle): its time 0 is the next tick.
        ``rate``: with coefficients, their rate ḣ_des [unit/s] for the feed-forward
        (docs/design.md §4.1), held until the next call."""
        k = self._index(task)
        old = self.tasks[k]
        if not isinstance(target, np.ndarray) and isinstance(target, (Target, Mapping)):
            try:
                t = target if isinstance(target, Target) else Target.model_validate(dict(target))
            except Exception as exc:  # pydantic's ValidationError: say what the target lacks
                raise InputError(SOURCE, f"targets.{old.name}", "a target in the spec's format", str(exc)) from None
            new = old.with_target(t, self._context(theta, f"targets.{old.name}"))
            if new.trajectory is not None:
                new.trajectory = Shifted(new.trajectory, self.time)
            if rate is not None:
                raise InputError(SOURCE, f"targets.{old.name}.rate", "a rate only with target coefficients")
        else:
            new = old.with_coefficients(target)
            if rate is not None:
                new.trajectory = held(new, rate)
        new.feedforward = old.feedforward
        self.tasks[k] = new
        self._retarget_kernel(k, old, new)
        return new

    def _retarget_kernel(self, k: int, old: Task, new: Task) -> None:
        """Write ``new`` (replacing ``old`` at position k) into its level's kernel now, so the next
        tick finds its kernels current; when it does not fit (another kind, gain or weight), the
        next tick's ``_level_kernels`` rebuilds that level as before."""
        key, kernels = self._kernels
        if kernels is None or len(key) != len(self.tasks) or key[k] is not old:
            return
        lv, j = self._slot[k]
        kern = kernels[lv]
        if kern is not None and kern.retarget(j, new):
            self._kernels = (key[:k] + (new,) + key[k + 1:], kernels)

    def _context(self, theta: np.ndarray | None, field: str) -> BuildContext:
        """Relative targets refer to the CDTS at ``theta``, else at the last tick's Θ."""
        if theta is None and self._last is None:
            raise InputError(SOURCE, field, "a tick before a relative or 'start' target, or theta=")
        q = np.asarray(theta, dtype=float) if theta is not None else self._last

        def main_matrix(_: np.ndarray) -> tuple[np.ndarray, int]:
            raise InputError(SOURCE, field, "a task that is retargeted without the main level's matrix")

        start = lambda: cdts(arm_poses(self.robot, q), self.tracker.reference)  # noqa: E731
        return BuildContext(self.robot, q, start, main_matrix, SOURCE, field)

    # ---------------------------------------------------------------- the tick
    def _grouped(self, terms: list[TaskTerms]) -> list[TaskTerms]:
        """Stack the tasks of each secondary group into one TaskTerms (√w-scaled, gains folded in)."""
        groups = self.groups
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
        """Forget controller state (warm starts, x_r branch) and restart the clock of moving targets."""
        self.tracker.reset()
        self.controller.reset()
        self.time = 0.0

    def _level_kernels(self, tasks: list[Task]) -> list[LevelKernel | None] | None:
        """One compiled kernel per level (None for a level with a task that has no plan: that
        level alone goes through Python). A task replaced by one of the same kind (a new target)
        is written into its kernel in place; any other change rebuilds that level's kernel."""
        key = tuple(tasks)
        old_key, kernels = self._kernels
        if key != old_key:
            n = self.robot.n
            if kernels is None or len(old_key) != len(key):
                kernels = [LevelKernel.build([tasks[i] for i in idx], n, self._weighted) for idx in self._levels]
            else:
                for lv, idx in enumerate(self._levels):
                    changed = [(j, i) for j, i in enumerate(idx) if key[i] is not old_key[i]]
                    kern = kernels[lv]
                    if changed and (kern is None or not all(kern.retarget(j, key[i]) for j, i in changed)):
                        kernels[lv] = LevelKernel.build([tasks[i] for i in idx], n, self._weighted)
            self._kernels = (key, kernels)
        return kernels

    def _group(self, lv: int, kern: LevelKernel, out) -> list[TaskTerms]:
        """Level ``lv``'s secondary groups from its kernel's output: one compiled regrouping
        (tasks/grouping.py ``Grouping``), or ``_grouped`` of the split tasks when a feed-forward is on."""
        if kern._ff:
            return self._grouped(kern.split(out))
        cached = self._groupings.get(lv)
        if cached is None or cached[0] is not kern:
            cached = self._groupings[lv] = (kern, Grouping(kern, [self.groups[self.tasks[i].name] for i in self._levels[lv]]))
        return cached[1](out)

    def _python_level(self, lv: int, terms: list[TaskTerms]) -> list[TaskTerms]:
        idx = self._levels[lv]
        level = [terms[i] for i in idx]
        return self._grouped(level) if self._grouping[lv] else level

    def problem(self, c: Cdts, theta: np.ndarray) -> tuple[ControlProblem, np.ndarray]:
        """The tick's ControlProblem from the CDTS ``c`` at Θ [rad], and ‖e‖ per task (task order).

        A level whose kernel exists is one compiled call (the main level merged into one task,
        lower levels split task by task for eq. (9) and the QP's χ weights); any other level, or
        one whose compiled values are not finite, is evaluated task by task in Python (which
        then reports the non-finite value)."""
        if self._box_chi is not None and self.controller.uses_bounds:  # χ and the box in one compiled call
            lb, ub, chi = self.box.with_chi(theta, self._box_chi)
        else:
            chi = self._chi if self._chi_of is None else float(self._chi_of(theta))
            lb, ub = self.box(theta) if self.controller.uses_bounds else (None, None)  # (the closed form ignores it)
        rows = _nonempty(k.rows(c, theta) for k in self.constraints) if self.constraints else ()
        tasks = self.tasks
        moving = self._moving.scan(tasks)
        kernels = self._level_kernels(tasks) if c.tick is not None else None
        if moving and kernels is not None:
            self._moving.write(kernels, tasks, self.time)
        if kernels is not None and self._flat and kernels[0] is not None:  # one level, in order
            out = kernels[0](c.tick, theta, self.time)
            if out is not None:
                return ControlProblem([[out.merged]], lb, ub, chi, rows), out.err
        elif kernels is not None:
            norms = np.empty(len(tasks)) if self._in_order else None  # (written by the kernels in turn)
            if len(kernels) == 2 and kernels[0] is not None and kernels[1] is not None:  # one compiled call
                outs = kernels[0].pair(kernels[1], c.tick, theta, self.time, norms, self._offsets)
            else:
                outs = [k(c.tick, theta, self.time, lv == 0, norms, self._offsets[lv]) if k is not None else None
                        for lv, k in enumerate(kernels)]
            if norms is not None and None not in outs:  # every level compiled, tasks in level order
                levels = [[outs[0].merged]]
                for lv in range(1, len(outs)):
                    kern, o = kernels[lv], outs[lv]
                    levels.append(self._group(lv, kern, o) if self._grouping[lv] else kern.split(o))
                return ControlProblem(levels, lb, ub, chi, rows), norms
            if any(o is not None for o in outs):
                terms, perr = (None, None) if all(o is not None for o in outs) else \
                    self._moving.terms(tasks, c, theta, self.time)
                levels, err = [], np.empty(len(tasks))
                for lv, (kern, o) in enumerate(zip(kernels, outs)):
                    if o is None:
                        levels.append(self._python_level(lv, terms))
                        err[self._level_index[lv]] = perr[self._level_index[lv]]
                        continue
                    err[self._level_index[lv]] = o.err
                    if lv == 0:
                        levels.append([o.merged])
                    elif self._grouping[lv]:
                        levels.append(self._group(lv, kern, o))
                    else:
                        levels.append(kern.split(o))
                return ControlProblem(levels, lb, ub, chi, rows), err
        terms, err = self._moving.terms(tasks, c, theta, self.time)
        ordered = [terms] if self._flat else [self._python_level(lv, terms) for lv in range(len(self._levels))]
        return ControlProblem(ordered, lb, ub, chi, rows), err

    def __call__(self, theta: np.ndarray, t: float | None = None) -> StepResult:
        """Compute q̇ [rad/s] at measured Θ [rad], at time ``t`` [s] (default: the step's clock,
        which advances by dt per call) for moving targets. InputError: Θ is not n finite numbers
        (a list or tuple is taken), or ``t`` not a finite number."""
        if type(theta) is not np.ndarray or theta.dtype != np.float64:
            try:
                theta = np.asarray(theta, dtype=np.float64)
            except (TypeError, ValueError):
                raise InputError(SOURCE, "theta", f"{self.robot.n} joint positions [rad]", repr(theta)[:80]) from None
        if theta.shape != (self.robot.n,) or not isfinite(theta.sum()):
            raise InputError(SOURCE, "theta", f"{self.robot.n} finite joint positions [rad] (shape ({self.robot.n},))",
                             f"shape {theta.shape}" if theta.shape != (self.robot.n,) else repr(theta))
        if t is not None:
            if not (isinstance(t, (int, float, np.floating, np.integer)) and isfinite(t)):
                raise InputError(SOURCE, "t", "a finite time [s]", repr(t))
            self.time = float(t)
        c = self.tracker.track(self.robot, theta)
        self._last = theta
        problem, err = self.problem(c, theta)
        cmd = self.controller.compute(problem)
        self.time += self.dt
        return StepResult(cmd, c, problem.levels, problem.chi, err)


def _nonempty(rows) -> tuple:
    """The tick's constraint rows without empty blocks (a damper whose entries are all outside
    their influence distance, docs/design.md §5.7, gives none: the QP then sees no rows at all)."""
    return tuple(r for r in rows if not (np.size(r.C) == 0 and np.size(r.lower) == 0 and np.size(r.upper) == 0))


def _check_tasks(tasks: list[Task]) -> None:
    """Tasks a step can run: at least one, unique names, a main level, priorities 1 or 2."""
    if not tasks:
        raise InputError(SOURCE, "tasks", "at least one task")
    names = [t.name for t in tasks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(SOURCE, "tasks", "unique task names", f"repeated: {', '.join(dup)}")
    if not any(t.priority == 1 for t in tasks):
        raise InputError(SOURCE, "tasks", "at least one task with priority 1 (the main task)")
    bad = [t.name for t in tasks if t.priority not in (1, 2)]
    if bad:
        raise InputError(SOURCE, "tasks", "priorities 1 (main) or 2 (secondary)", f"{', '.join(bad)}")


def held(task: Task, rate: Any) -> Held:
    """The task's target moving at ``rate`` = ḣ_des (InputError: wrong shape or not finite)."""
    r = np.asarray(rate, dtype=float)
    shape = np.shape(task.target)
    if r.shape != shape or not np.isfinite(r).all():
        raise InputError(SOURCE, f"targets.{task.name}.rate", f"{shape[0] if shape else 1} finite values "
                         "(the rate of the target's coefficients, per second)", f"shape {r.shape}")
    return Held(task.spec_name, task.target, r)
