"""cdtsqp: two-arm control in the cooperative dual task-space (CDTS), closed-form and QP.

The public API, in the order of one tick (docs/design.md §1)::

    import cdtsqp
    robot = cdtsqp.load_robot("nao_h25")
    tasks = [cdtsqp.PrimitiveTask("tray", "absolute_pose", x_des, gain=10.0), ...]
    step = cdtsqp.ControlStep(robot, tasks, cdtsqp.QpConfig(damping="sri"), dt=0.005)
    qdot = step(theta).command.qdot  # [rad/s]

Names are imported on first use, so ``import cdtsqp`` (and the CLI's start-up) stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from cdtsqp.version import __version__

_API: dict[str, str] = {  # public name -> module that defines it
    # robots and kinematics
    "Robot": "cdtsqp.robot.model", "load_robot": "cdtsqp.robot.model", "shipped_robots": "cdtsqp.robot.model",
    "add_robot": "cdtsqp.robot.authoring", "robot_summary": "cdtsqp.robot.authoring",
    "ArmPoses": "cdtsqp.robot.kinematics", "arm_poses": "cdtsqp.robot.kinematics",
    # the cooperative dual task-space
    "dq": "cdtsqp", "Cdts": "cdtsqp.cdts.space", "CdtsTracker": "cdtsqp.cdts.space", "cdts": "cdtsqp.cdts.space",
    "PRIMITIVES": "cdtsqp.cdts.primitives",
    # tasks
    "Task": "cdtsqp.tasks.base", "TASK_TYPES": "cdtsqp.tasks.base", "TaskTerms": "cdtsqp.tasks.terms",
    "Target": "cdtsqp.tasks.target", "PrimitiveTask": "cdtsqp.tasks.primitive",
    "PostureTask": "cdtsqp.tasks.joint", "JointLimitCentering": "cdtsqp.tasks.joint",
    "Manipulability": "cdtsqp.tasks.manipulability",
    "HandTask": "cdtsqp.tasks.frame", "FrameTask": "cdtsqp.tasks.frame",
    "Waypoints": "cdtsqp.tasks.trajectory", "Circle": "cdtsqp.tasks.trajectory",
    # limits and constraints
    "VelocityBox": "cdtsqp.limits.velocity_box", "ProximityChi": "cdtsqp.limits.proximity",
    "LinearConstraint": "cdtsqp.limits.constraint",
    "Constraint": "cdtsqp.limits.constraint", "FixedRows": "cdtsqp.limits.constraint",
    "Damper": "cdtsqp.limits.damper", "robot_capsules": "cdtsqp.limits.bodies",
    "CapsulePairs": "cdtsqp.limits.collision",  # (the other kinds: limits/collision.py, limits/cdts_bounds.py)
    # controllers and the tick
    "ClosedFormConfig": "cdtsqp.control.config", "QpConfig": "cdtsqp.control.config",
    "make_controller": "cdtsqp.control.factory", "Command": "cdtsqp.control.base",
    "ControlStep": "cdtsqp.control.step", "StepResult": "cdtsqp.control.step",
    # scenarios, runs, recordings
    "load_scenario": "cdtsqp.scenario.scenario", "Scenario": "cdtsqp.scenario.scenario",
    "make_simulator": "cdtsqp.sim", "run_scenario": "cdtsqp.run.runner", "RunResult": "cdtsqp.run.runner",
    "RunLog": "cdtsqp.run.runlog", "read_recording": "cdtsqp.recording.reader",
    "write_recording": "cdtsqp.recording.recorder",
    # the controller as a service (cdtsqp serve, docs/protocol.md) and a robot's end of it
    "Service": "cdtsqp.service.server", "ServiceConfig": "cdtsqp.service.server", "Client": "cdtsqp.service.client",
    # sweeps: many runs of one spec, locally or on Ray
    "run_sweep": "cdtsqp.sweep.sweep", "sweep_report": "cdtsqp.sweep.report",
    "check_reach": "cdtsqp.scenario.reach",
    # errors
    "CdtsqpError": "cdtsqp.errors", "InputError": "cdtsqp.errors",
}
__all__ = sorted(_API) + ["__version__"]


_RENAMED = {"run_scenario": "run"}  # (cdtsqp.run is the subpackage of runs; its run() is exported as this)


def __getattr__(name: str) -> Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'cdtsqp' has no attribute {name!r}")
    value = importlib.import_module(f"cdtsqp.{name}") if module == "cdtsqp" else \
        getattr(importlib.import_module(module), _RENAMED.get(name, name))
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return __all__


if TYPE_CHECKING:  # for type checkers and editors; not executed
    from cdtsqp import dq  # noqa: F401
    from cdtsqp.cdts.primitives import PRIMITIVES  # noqa: F401
    from cdtsqp.cdts.space import Cdts, CdtsTracker, cdts  # noqa: F401
    from cdtsqp.control.base import Command  # noqa: F401
    from cdtsqp.control.config import ClosedFormConfig, QpConfig  # noqa: F401
    from cdtsqp.control.factory import make_controller  # noqa: F401
    from cdtsqp.control.step import ControlStep, StepResult  # noqa: F401
    from cdtsqp.errors import CdtsqpError, InputError  # noqa: F401
    from cdtsqp.limits.bodies import robot_capsules  # noqa: F401
    from cdtsqp.limits.collision import CapsulePairs  # noqa: F401
    from cdtsqp.limits.constraint import Constraint, FixedRows, LinearConstraint  # noqa: F401
    from cdtsqp.limits.damper import Damper  # noqa: F401
    from cdtsqp.limits.proximity import ProximityChi  # noqa: F401
    from cdtsqp.limits.velocity_box import VelocityBox  # noqa: F401
    from cdtsqp.recording.reader import read_recording  # noqa: F401
    from cdtsqp.recording.recorder import write_recording  # noqa: F401
    from cdtsqp.scenario.reach import check_reach  # noqa: F401
    from cdtsqp.robot.kinematics import ArmPoses, arm_poses  # noqa: F401
    from cdtsqp.robot.authoring import add_robot, robot_summary  # noqa: F401
    from cdtsqp.robot.model import Robot, load_robot, shipped_robots  # noqa: F401
    from cdtsqp.run.runlog import RunLog  # noqa: F401
    from cdtsqp.run.runner import RunResult  # noqa: F401
    from cdtsqp.run.runner import run as run_scenario  # noqa: F401
    from cdtsqp.scenario.scenario import Scenario, load_scenario  # noqa: F401
    from cdtsqp.service.client import Client  # noqa: F401
    from cdtsqp.service.server import Service, ServiceConfig  # noqa: F401
    from cdtsqp.sim import make_simulator  # noqa: F401
    from cdtsqp.sweep.report import sweep_report  # noqa: F401
    from cdtsqp.sweep.sweep import run_sweep  # noqa: F401
    from cdtsqp.tasks.base import TASK_TYPES, Task  # noqa: F401
    from cdtsqp.tasks.joint import JointLimitCentering, PostureTask  # noqa: F401
    from cdtsqp.tasks.manipulability import Manipulability  # noqa: F401
    from cdtsqp.tasks.primitive import PrimitiveTask  # noqa: F401
    from cdtsqp.tasks.target import Target  # noqa: F401
    from cdtsqp.tasks.terms import TaskTerms  # noqa: F401
