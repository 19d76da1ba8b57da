"""A validated spec turned into runtime objects: robot, start configuration and tasks.

Everything that can be wrong with a spec in the light of its robot (joint names, lengths,
configurations outside the limits) is found here, before a tick runs, as a SpecError that names
the file and the field.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cdtsqp.cdts.space import Cdts, cdts
from cdtsqp.control.factory import make_controller
from cdtsqp.control.step import ControlStep
from cdtsqp.errors import InputError, RobotError, SpecError
from cdtsqp.limits.proximity import ProximityChi, proximity_chi
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import Robot, load_robot
from cdtsqp.scenario.constraints import build_constraints
from cdtsqp.scenario.spec import ChiSpec, Spec, load_spec
from cdtsqp.tasks import BuildContext, Task, task_type


@dataclass
class Scenario:
    """What a run needs besides the controller and the simulator."""

    spec: Spec
    path: Path
    robot: Robot
    theta0: np.ndarray  # initial Θ [rad]
    tasks: list[Task]
    ticks: int
    groups: dict[str, str]  # task name -> secondary group (priority-2 tasks of a group are stacked)
    constraints: list = field(default_factory=list)  # the spec's constraints (cdtsqp/limits/, QP only)

    @property
    def name(self) -> str:
        return str(self.spec.name)

    @property
    def dt(self) -> float:
        return self.spec.dt

    def chi(self, theta: np.ndarray) -> float:
        """χ of eq. (9) at Θ (constant, or rising smoothly near joint limits)."""
        c = self.spec.chi
        if not isinstance(c, ChiSpec):
            return float(c)
        r = self.robot
        return proximity_chi(np.asarray(theta, dtype=np.float64), r.q_min, r.q_max, c.near, c.far)

    def control_step(self, controller: str) -> ControlStep:
        """A :class:`ControlStep` for the spec's controller ``controller`` over this scenario's robot,
        tasks (the same list object: replacing a task in it retargets the step), dt, χ and groups."""
        spec = self.spec
        if controller not in spec.controllers:
            raise SpecError(self.path, "controllers",
                            f"one of the spec's controllers: {', '.join(spec.controllers)}", repr(controller))
        chi = ProximityChi(self.robot.q_min, self.robot.q_max, spec.chi.near, spec.chi.far) \
            if isinstance(spec.chi, ChiSpec) else float(spec.chi)
        return ControlStep(self.robot, self.tasks, make_controller(controller, spec.controllers[controller]),
                           self.dt, chi=chi, groups=self.groups, constraints=self.constraints)

    def context(self, start: Callable[[], Cdts], source: str, field: str) -> BuildContext:
        """What a task type reads when it is given a new target at runtime (errors: InputError)."""
        return BuildContext(self.robot, self.theta0, start, self.main_matrix, source, field, InputError)

    def main_matrix(self, theta: np.ndarray) -> tuple[np.ndarray, int]:
        """Stacked priority-1 task matrix at Θ and its intrinsic rank (for manipulability)."""
        c = cdts(arm_poses(self.robot, theta))
        terms = [t.terms(c, theta) for t in self.tasks if t.priority == 1 and not t.derived]
        N = np.vstack([t.N for t in terms])
        return N, min(sum(t.dof for t in terms), self.robot.n)


def load_scenario(path: str | Path) -> Scenario:
    """Load, validate and build a spec file (SpecError on any problem, including an initial Θ
    outside the joint limits unless the spec sets ``allow_initial_outside_limits``)."""
    path = Path(path)
    scenario = build_scenario(load_spec(path), path)
    check_initial_limits(scenario)
    return scenario


INITIAL_EPS = 1e-9  # [rad] slack at a limit (a start exactly at a limit is inside)


def check_initial_limits(scenario: Scenario) -> None:
    """SpecError naming the first joint whose initial value lies outside its position limits, its
    value and its limits, unless the spec opts in with ``allow_initial_outside_limits: true``.

    :func:`load_scenario` calls it for every spec file; :func:`build_scenario` does not, so code that
    builds a scenario from a Spec (tests of recovery from outside the limits) decides itself."""
    spec, r, theta = scenario.spec, scenario.robot, scenario.theta0
    if spec.allow_initial_outside_limits:
        return
    out = np.flatnonzero((theta < r.q_min - INITIAL_EPS) | (theta > r.q_max + INITIAL_EPS))
    if out.size == 0:
        return
    i = int(out[0])
    name = r.joint_names[i]
    field = f"initial.{name}" if isinstance(spec.initial, dict) else (
        f"initial[{i}]" if isinstance(spec.initial, list) else "initial")
    others = f" ({out.size - 1} more joint(s) outside: {', '.join(r.joint_names[k] for k in out[1:4])})" \
        if out.size > 1 else ""
    raise SpecError(scenario.path, field,
                    f"a start inside the limits [{r.q_min[i]:.6g}, {r.q_max[i]:.6g}] rad of {name}, or "
                    f"'allow_initial_outside_limits: true' in the spec", f"{name} = {theta[i]:.6g} rad{others}")


def _resolve_robot(spec: Spec, path: Path) -> Robot:
    ref = spec.robot
    candidate = (path.parent / ref)
    try:
        return load_robot(candidate if candidate.suffix in (".yaml", ".yml") and candidate.is_file() else ref)
    except RobotError as exc:
        raise SpecError(path, "robot", f"a shipped robot name or a descriptor path ({exc})") from None


def _joint_map(robot: Robot, values: dict[str, float], path: Path, field: str) -> np.ndarray:
    out = robot.q_home.copy()
    for name, v in values.items():
        if name not in robot.joint_names:
            raise SpecError(path, f"{field}.{name}", f"a joint of {robot.name}: {', '.join(robot.joint_names)}")
        out[robot.joint_names.index(name)] = v
    return out


def _initial(spec: Spec, robot: Robot, path: Path) -> np.ndarray:
    init = spec.initial
    if init == "home":
        theta = robot.q_home.copy()
    elif isinstance(init, dict):
        theta = _joint_map(robot, init, path, "initial")
    else:
        if len(init) != robot.n:
            raise SpecError(path, "initial", f"{robot.n} joint values in the order {', '.join(robot.joint_names)}",
                            f"{len(init)} values")
        theta = np.asarray(init, dtype=float)
    if not np.all(np.isfinite(theta)):
        raise SpecError(path, "initial", "finite joint values [rad]")
    return theta


def build_scenario(spec: Spec, path: Path, robot: Robot | None = None) -> Scenario:
    """Runtime objects for ``spec`` (loaded from ``path``): each task built by its own type.

    ``robot``: the spec's robot already loaded (a sweep builds many scenarios of one robot)."""
    robot = robot if robot is not None else _resolve_robot(spec, path)
    theta0 = _initial(spec, robot, path)
    tasks: list[Task] = []
    groups: dict[str, str] = {}
    scenario = Scenario(spec, path, robot, theta0, tasks, int(round(spec.duration / spec.dt)), groups)
    c0 = cdts(arm_poses(robot, theta0))  # (also loads the compiled kernels before the first tick)
    for i, ts in enumerate(spec.tasks):
        tol = ts.tolerance if ts.tolerance is not None else (1e-3 if ts.priority == 1 else float("inf"))
        common = dict(gain=ts.gain, weight=ts.weight, priority=ts.priority, tolerance=tol)
        groups[ts.name] = ts.group or ts.name
        ctx = BuildContext(robot, theta0, lambda: c0, scenario.main_matrix, str(path), f"tasks[{i}].target", SpecError,
                           ts.frame)
        tasks.append(task_type(ts.primitive).from_spec(ts.primitive, ts.name, ts.target, common, ctx))
        tasks[-1].feedforward = ts.feedforward  # with a trajectory target (docs/design.md §4.1)
    scenario.constraints.extend(build_constraints(robot, spec.constraints, path))
    secondary = {groups[t.name] for t in tasks if t.priority == 2}
    if len(secondary) > 2 and any(c.type == "closed_form" for c in spec.controllers.values()):
        raise SpecError(path, "tasks", "at most two priority-2 tasks for closed-form controllers "
                                       "(the paper's laws (8) and (9–10)); tasks sharing a 'group' count once",
                        f"{len(secondary)} groups")
    return scenario
