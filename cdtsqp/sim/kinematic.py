"""The kinematic simulator: Θ += q̇ dt, with the joint ranges as rigid mechanical stops.

The reference the MuJoCo backend is compared against: no dynamics, no lag, no noise. A joint
pushed past its range stays at it (as the real NAO's stops hold it); see
``integrate_with_stops`` for a joint that starts outside its range.
"""

from __future__ import annotations

import numpy as np

from cdtsqp.sim.base import (
    StopState,
    StopTracker,
    check_command,
    check_theta0,
    integrate_with_stops,
)


class KinematicSim(StopState):
    """Exact integration of the velocity command (explicit Euler, which is exact for constant q̇).

    Args:
        robot: a ``Robot`` (uses ``n``, ``q_min``, ``q_max`` [rad], optional ``check_theta``).
        source: where the config came from, for error messages.
    """

    name = "kinematic"

    def __init__(self, robot, source: str = "sim"):
        self.robot, self.source = robot, source
        self.n = int(robot.n)
        self.q_min = np.asarray(robot.q_min, dtype=np.float64).copy()  # [rad]
        self.q_max = np.asarray(robot.q_max, dtype=np.float64).copy()  # [rad]
        self._stops = StopTracker(self.n)
        self._q = np.zeros(self.n)  # [rad]
        self.time = 0.0  # [s]
        self.tick = 0

    def reset(self, theta0: np.ndarray) -> np.ndarray:
        self._q = check_theta0(self.robot, theta0, self.source)
        self._stops.reset()
        self.time, self.tick = 0.0, 0
        return self._q.copy()

    def step(self, qdot: np.ndarray, dt: float) -> np.ndarray:
        qdot = check_command(qdot, dt, self.n, self.tick, self.source)
        self._q, blocked = integrate_with_stops(self._q, qdot, dt, self.q_min, self.q_max)
        self._stops.update(blocked)
        self.time += dt
        self.tick += 1
        return self._q.copy()
