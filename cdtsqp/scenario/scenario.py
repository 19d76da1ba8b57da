"""A validated spec turned into runtime objects: robot, start configuration and tasks.

Everything that can be wrong with a spec in the light of its robot (joint names, lengths,
configurations outside the limits) is found here, before a tick runs, as a SpecError that names
the file and the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cdtsqp import dq
from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.cdts.space import cdts
from cdtsqp.errors import RobotError, SpecError
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import Robot, load_robot
from cdtsqp.scenario.spec import ChiSpec, Spec, Target, TaskSpec, load_spec
from cdtsqp.tasks.base import Task
from cdtsqp.tasks.joint import JointLimitCentering, PostureTask
from cdtsqp.tasks.manipulability import Manipulability
from cdtsqp.tasks.primitive import PrimitiveTask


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
        frac = np.minimum(theta - r.q_min, r.q_max - theta) / (r.q_max - r.q_min)
        u = np.clip((c.far - float(frac.min())) / (c.far - c.near), 0.0, 1.0)
        return float(u * u * (3.0 - 2.0 * u))

    def main_matrix(self, theta: np.ndarray) -> tuple[np.ndarray, int]:
        """Stacked priority-1 task matrix at Θ and its intrinsic rank (for manipulability)."""
        c = cdts(arm_poses(self.robot, theta))
        terms = [t.terms(c, theta) for t in self.tasks if t.priority == 1 and not isinstance(t, Manipulability)]
        N = np.vstack([t.N for t in terms])
        return N, min(sum(t.dof for t in terms), self.robot.n)


def load_scenario(path: str | Path) -> Scenario:
    """Load, validate and build a spec file (SpecError on any problem)."""
    path = Path(path)
    return build_scenario(load_spec(path), path)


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


def _rotation(t: Target) -> np.ndarray:
    if t.quaternion is not None:
        return np.asarray(t.quaternion, dtype=float) / np.linalg.norm(t.quaternion)
    if t.rpy is not None:
        return dq.quat_from_rpy(*t.rpy)
    return np.array([1.0, 0, 0, 0])


def _target(ts: TaskSpec, start: np.ndarray, path: Path, i: int) -> np.ndarray:
    """The target value of a CDTS primitive (absolute, or relative to its start value)."""
    kind = PRIMITIVES[ts.primitive].kind
    t = ts.target
    assert t is not None  # the schema requires one for CDTS primitives
    if kind == "pose":
        offset = dq.from_rt(_rotation(t), np.asarray(t.position))
        return dq.mul(start, offset) if t.relative else offset
    if kind == "orientation":
        r = _rotation(t)
        return dq.qmul(start, r) if t.relative else r
    if kind == "translation":
        p = np.concatenate([[0.0], t.position])
        return start + p if t.relative else p
    d = float(t.distance)
    if t.relative:
        d += float(np.sqrt(start[0]))
    return np.array([d * d])  # the primitive is the squared distance [m²]


def task_target(ts: TaskSpec, start: np.ndarray) -> np.ndarray:
    """The target coefficients of CDTS-primitive task ``ts`` (a validated TaskSpec).

    ``start`` is the primitive's value that a relative target refers to. Public for targets
    sent at runtime (cdtsqp/scenario/retarget.py), so they are converted exactly as a spec's are.
    """
    return _target(ts, start, Path(ts.name), 0)


def build_scenario(spec: Spec, path: Path) -> Scenario:
    """Runtime objects for ``spec`` (loaded from ``path``)."""
    robot = _resolve_robot(spec, path)
    theta0 = _initial(spec, robot, path)
    start = cdts(arm_poses(robot, theta0))
    tasks: list[Task] = []
    groups: dict[str, str] = {}
    scenario = Scenario(spec, path, robot, theta0, tasks, int(round(spec.duration / spec.dt)), groups)
    for i, ts in enumerate(spec.tasks):
        tol = ts.tolerance if ts.tolerance is not None else (1e-3 if ts.priority == 1 else float("inf"))
        common = dict(gain=ts.gain, weight=ts.weight, priority=ts.priority, tolerance=tol)
        groups[ts.name] = ts.group or ts.name
        if ts.primitive == "posture":
            j = ts.target.joints
            target = robot.q_home if j == "home" else theta0 if j == "start" else \
                _joint_map(robot, j, path, f"tasks[{i}].target.joints")
            tasks.append(PostureTask(ts.name, target, **common))
        elif ts.primitive == "joint_limits":
            tasks.append(JointLimitCentering(ts.name, robot.q_min, robot.q_max, **common))
        elif ts.primitive == "manipulability":
            tasks.append(Manipulability(ts.name, scenario.main_matrix, ts.target.value, **common))
        else:
            prim = PRIMITIVES[ts.primitive]()
            tasks.append(PrimitiveTask(ts.name, prim, _target(ts, prim.value(start), path, i), **common))
    secondary = {groups[t.name] for t in tasks if t.priority == 2}
    if len(secondary) > 2 and any(c.type == "closed_form" for c in spec.controllers.values()):
        raise SpecError(path, "tasks", "at most two priority-2 tasks for closed-form controllers "
                                       "(the paper's laws (8) and (9–10)); tasks sharing a 'group' count once",
                        f"{len(secondary)} groups")
    return scenario
