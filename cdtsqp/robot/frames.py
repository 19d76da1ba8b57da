"""The pose of any named frame of a robot's model as a unit dual quaternion, with its 8×n
Jacobian over Θ (docs/design.md §2): the hands' formulas applied to one more frame.

Pinocchio's ``computeFrameJacobian`` in ``LOCAL_WORLD_ALIGNED`` gives ``[Jv; Jω]`` (6 × nv);
``J = M(x) J6`` (:func:`cdtsqp.robot.kinematics.pose_jacobian`), and the world pose is
``x_b x_model`` with ``J = H⁺₈(x_b) J_model``. Each :class:`FrameKinematics` has its own
``pin.Data``, so it never disturbs the tick's (the hands' Jacobians stay valid).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from cdtsqp import dq
from cdtsqp.errors import RobotError
from cdtsqp.robot.kinematics import plan, pose_jacobian

if TYPE_CHECKING:
    from cdtsqp.robot.model import Robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def frame_names(robot: Robot) -> list[str]:
    """Every frame of the model (bodies, joints, sites, links), in model order."""
    return [f.name for f in robot.model.frames]


class FrameKinematics:
    """``at(Θ)`` → ``(x, J)``: the world pose (8,) and its Jacobian (8, n) of the frame ``frame``."""

    def __init__(self, robot: Robot, frame: str, source: str = "frame", field: str = "frame"):
        model = robot.model
        if not isinstance(frame, str) or not model.existFrame(frame):
            names = frame_names(robot)
            raise RobotError(source, field, f"a frame of {robot.name}'s model ({len(names)} frames, e.g. "
                             f"{', '.join(names[-6:])}; `cdtsqp robots --json` lists the hands)", repr(frame))
        self.robot, self.frame = robot, frame
        self.fid = model.getFrameId(frame)
        self.data = model.createData()
        self.kin = plan(robot)
        self.hb = None if robot.base_dq is None else dq.hplus8(robot.base_dq)

    def at(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The frame's pose ``x`` (8,) and ``J`` (8, n) with ``vec8(ẋ) = J Θ̇`` at Θ [rad]."""
        k, model, data = self.kin, self.robot.model, self.data
        J6 = pin.computeFrameJacobian(model, data, k.full_q(theta), self.fid, _LWA)
        pin.updateFramePlacement(model, data, self.fid)
        if k.v_map is not None:
            J6 = J6[:, k.v_map]
        xq = pin.SE3ToXYZQUAT(data.oMf[self.fid])  # the hands' conversion, so the same sign of r
        x = dq.from_rt(xq[[6, 3, 4, 5]], xq[:3])
        J = pose_jacobian(x, J6)
        if self.hb is not None:
            x, J = self.hb @ x, self.hb @ J
        return x, J
