"""Per-tick kinematics: both end-effector poses as unit dual quaternions, with their Jacobians.

Pinocchio gives the frame Jacobians in ``LOCAL_WORLD_ALIGNED`` (``J = [Jv; Jω]``, 6×n); the
dual-quaternion Jacobian follows in closed form (DESIGN.md §2), no finite differences:
``J_P = ½ H⁻₄(r) [0; Jω]`` and ``J_D = ½ (H⁻₄(r) [0; Jv] + H⁺₄(p) J_P)`` for ``d = ½ p r``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from cdtsqp import dq

if TYPE_CHECKING:
    from cdtsqp.robot import Robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ArmPoses(NamedTuple):
    """Both end-effector poses and their 8×n dual-quaternion Jacobians over the full Θ."""

    x1: np.ndarray  # (8,) unit DQ of end-effector 1 in the world
    x2: np.ndarray  # (8,)
    J1: np.ndarray  # (8, n): vec8(ẋ1) = J1 Θ̇ (zero in arm-2 columns when the arms share no joint)
    J2: np.ndarray  # (8, n)


def pose_jacobian(x: np.ndarray, J6: np.ndarray) -> np.ndarray:
    """8×n dual-quaternion Jacobian of pose ``x`` from its 6×n ``[Jv; Jω]`` world-aligned Jacobian."""
    r = x[:4]
    p = dq.translation_quat(x)
    n = J6.shape[1]
    Jw = np.zeros((4, n))
    Jw[1:] = J6[3:]
    Jv = np.zeros((4, n))
    Jv[1:] = J6[:3]
    hm = dq.hminus4(r)
    J = np.empty((8, n))
    J[:4] = 0.5 * (hm @ Jw)
    J[4:] = 0.5 * (hm @ Jv + dq.hplus4(p) @ J[:4])
    return J


def _frame_pose(data: pin.Data, fid: int) -> np.ndarray:
    xyzquat = pin.SE3ToXYZQUAT(data.oMf[fid])  # [x, y, z, qx, qy, qz, qw]
    r = np.array([xyzquat[6], xyzquat[3], xyzquat[4], xyzquat[5]])
    return dq.from_rt(r, xyzquat[:3])


def arm_poses(robot: Robot, theta: np.ndarray) -> ArmPoses:
    """Poses and Jacobians of both end-effectors at joint vector ``theta`` (Θ order) [rad]."""
    model, data = robot.model, robot.data
    q = robot.full_q(theta)
    pin.computeJointJacobians(model, data, q)  # also runs forward kinematics
    pin.updateFramePlacements(model, data)
    out = []
    for fid in robot.ee_frame_ids:
        x = _frame_pose(data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, _LWA)[:, robot.v_idx]
        out.append((x, pose_jacobian(x, J6)))
    (x1, J1), (x2, J2) = out
    xb = robot.base_dq
    if xb is not None:  # the model root placed in the world: x = x_b x_model
        hb = dq.hplus8(xb)
        x1, x2, J1, J2 = dq.mul(xb, x1), dq.mul(xb, x2), hb @ J1, hb @ J2
    return ArmPoses(x1, x2, J1, J2)
