"""Simulators behind one interface: ``make_simulator(robot, config)`` gives a :class:`Simulator`.

``{type: kinematic}`` integrates Θ += q̇ dt with rigid stops; ``{type: mujoco, ...}`` simulates
the robot's MJCF with servos and gravity. The controller never knows which one runs it.
"""

from __future__ import annotations

from typing import Any, Mapping

from cdtsqp.sim.base import Simulator, integrate_with_stops
from cdtsqp.sim.config import (
    ActuationConfig,
    DisturbanceConfig,
    KinematicSimConfig,
    MujocoSimConfig,
    NoiseConfig,
    PayloadConfig,
    PushConfig,
    RenderConfig,
    SimConfig,
    parse_sim_config,
)
from cdtsqp.sim.kinematic import KinematicSim

SimulatorConfig = SimConfig  # the name the task spec uses

__all__ = [
    "ActuationConfig", "DisturbanceConfig", "KinematicSim", "KinematicSimConfig", "MujocoSimConfig",
    "NoiseConfig", "PayloadConfig", "PushConfig", "RenderConfig", "SimConfig", "Simulator",
    "SimulatorConfig", "integrate_with_stops", "make_simulator", "parse_sim_config",
]


def make_simulator(
    robot, config: KinematicSimConfig | MujocoSimConfig | Mapping[str, Any], source: str = "sim"
) -> Simulator:
    """Build the simulator a spec asks for (a validated config or a raw ``sim:`` mapping).

    ``source`` (the spec file) is named in every error. MuJoCo is imported only when used.
    """
    config = parse_sim_config(config, source, prefix="simulator")
    if isinstance(config, KinematicSimConfig):
        return KinematicSim(robot, source)
    from cdtsqp.sim.mujoco_sim import MujocoSim

    return MujocoSim(robot, config, source)
