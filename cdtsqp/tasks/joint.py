"""Joint-space tasks: a posture Θ_des and joint-limit centring (paper §III-B)."""

from __future__ import annotations

import numpy as np

from cdtsqp.cdts.space import Cdts
from cdtsqp.tasks.base import Task
from cdtsqp.tasks.terms import TaskTerms


class PostureTask(Task):
    """Joint posture ``e = Θ_des − Θ``, ``N = I`` (dof n)."""

    def __init__(self, name: str, target: np.ndarray, gain: float, weight: float = 1.0,
                 priority: int = 1, tolerance: float = 1e-3):
        self.name, self.target = name, np.asarray(target, dtype=float)
        self.gain, self.weight, self.priority, self.tolerance = gain, weight, priority, tolerance
        self.dof = self.target.size
        self._N = np.eye(self.target.size)

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        return TaskTerms(self.name, self.target - theta, self._N, self.gain, self.weight, self.dof)



class JointLimitCentering(Task):
    """Joint-limit avoidance (paper §III-B): ``s = ½‖Θ − Θ̄‖²`` driven to 0, Θ̄ the range centres."""

    def __init__(self, name: str, q_min: np.ndarray, q_max: np.ndarray, gain: float,
                 weight: float = 1.0, priority: int = 2, tolerance: float = np.inf):
        self.name, self.center = name, 0.5 * (np.asarray(q_min) + np.asarray(q_max))
        self.gain, self.weight, self.priority, self.tolerance = gain, weight, priority, tolerance
        self.dof = 1

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        d = theta - self.center
        return TaskTerms(self.name, np.array([-0.5 * (d @ d)]), d[None, :], self.gain, self.weight, 1)
