"""Joint-space tasks: a posture Θ_des and joint-limit centring (paper §III-B)."""

from __future__ import annotations

import numpy as np

from cdtsqp.cdts.space import Cdts
from cdtsqp.tasks.base import BuildContext, Task
from cdtsqp.tasks.plan import CENTERING, POSTURE, Plan
from cdtsqp.tasks.target import Target
from cdtsqp.tasks.terms import TaskTerms


class PostureTask(Task):
    """Joint posture ``e = Θ_des − Θ``, ``N = I`` (dof n)."""

    spec_names = ("posture",)

    def __init__(self, name: str, target: np.ndarray, gain: float, weight: float = 1.0,
                 priority: int = 1, tolerance: float = 1e-3):
        self.name, self.target = name, np.asarray(target, dtype=float)
        self.gain, self.weight, self.priority, self.tolerance = gain, weight, priority, tolerance
        self.dof = self.target.size
        self._N = np.eye(self.target.size)

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        return TaskTerms(self.name, self.target - theta, self._N, self.gain, self.weight, self.dof)

    @property
    def unit(self) -> str:
        return "rad"

    def plan(self, n: int) -> Plan | None:
        return Plan(POSTURE, n, None, self.target) if self.target.shape == (n,) else None

    def with_coefficients(self, target: np.ndarray) -> PostureTask:
        return PostureTask(self.name, self._checked(target, self.target.shape, "Θ_des [rad]"), **self.common())

    @classmethod
    def check_target(cls, spec_name: str, target: Target | None) -> None:
        if target is None or target.given() != {"joints"}:
            raise ValueError("posture needs target: {joints: {name: rad, ...}} or joints: home|start|center")

    @classmethod
    def from_spec(cls, spec_name: str, name: str, target: Target | None, common: dict[str, float],
                  ctx: BuildContext) -> PostureTask:
        assert target is not None
        j, robot = target.joints, ctx.robot
        if j == "home":
            q = robot.q_home.copy()
        elif j == "start":
            q = np.array(ctx.theta0, dtype=float)
        elif j == "center":  # as a secondary task: gradient projection P(−k∇s) of joint-limit
            q = 0.5 * (robot.q_min + robot.q_max)  # centring, for every law (docs/design.md §5.2)
        else:
            q = robot.q_home.copy()
            for joint, v in j.items():
                if joint not in robot.joint_names:
                    raise ctx.error(ctx.source, f"{ctx.field}.joints.{joint}",
                                    f"a joint of {robot.name}: {', '.join(robot.joint_names)}")
                q[robot.joint_names.index(joint)] = v
        return cls(name, q, **common)


class JointLimitCentering(Task):
    """Joint-limit avoidance (paper §III-B): ``s = ½‖Θ − Θ̄‖²`` driven to 0, Θ̄ the range centres."""

    spec_names = ("joint_limits",)

    def __init__(self, name: str, q_min: np.ndarray, q_max: np.ndarray, gain: float,
                 weight: float = 1.0, priority: int = 2, tolerance: float = np.inf):
        self.name, self.center = name, 0.5 * (np.asarray(q_min) + np.asarray(q_max))
        self.gain, self.weight, self.priority, self.tolerance = gain, weight, priority, tolerance
        self.dof = 1
        self.target = None  # always 0: the task takes no target

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        d = theta - self.center
        return TaskTerms(self.name, np.array([-0.5 * (d @ d)]), d[None, :], self.gain, self.weight, 1)

    @property
    def unit(self) -> str:
        return "rad²"

    def target_coefficients(self) -> list[float]:
        return []

    def plan(self, n: int) -> Plan | None:
        return Plan(CENTERING, 1, None, self.center) if self.center.shape == (n,) else None

    @classmethod
    def check_target(cls, spec_name: str, target: Target | None) -> None:
        if target is not None and target.given():
            raise ValueError("joint_limits takes no target (it drives Θ to the range centres)")

    @classmethod
    def from_spec(cls, spec_name: str, name: str, target: Target | None, common: dict[str, float],
                  ctx: BuildContext) -> JointLimitCentering:
        return cls(name, ctx.robot.q_min, ctx.robot.q_max, **common)

    def with_target(self, target: Target, ctx: BuildContext) -> Task:
        raise ctx.error(ctx.source, ctx.field,
                        f"a task that takes a target; {self.name} ({type(self).__name__}) takes none")
