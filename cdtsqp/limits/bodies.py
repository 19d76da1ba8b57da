"""The robot's collision bodies as capsules, their poses at Θ and the Jacobians of their points.

The capsules (and spheres: capsules of zero length) come from the model's own collision geometry,
as Pinocchio reads it (``buildGeomFromMJCF`` / ``buildGeomFromUrdf``, the MJCF ``<geom>`` /
URDF ``<collision>`` elements): MuJoCo simulates the same shapes, so "no contact in MuJoCo" and
"positive distance here" speak of one geometry. A cylinder is replaced by the capsule around it
(conservative); other shapes (meshes, boxes on the robot, the model's own floor plane) are not
bodies of the robot here and are listed by :func:`robot_capsules` as skipped.

Everything is in the *model* frame (Pinocchio's, root at the origin; docs/design.md §2): scene
shapes given in the world are moved into it once (:meth:`BodyKinematics.to_model`). At Θ,
:meth:`BodyKinematics.update` runs ``computeJointJacobians`` on its own ``pin.Data`` and gives the
capsules' end points; the velocity of a material point ``c`` of the body of joint ``j`` is
``ċ = Σ_k∈support(j) (v_k − c × ω_k) q̇_k`` with ``[v_k; ω_k]`` the columns of ``data.J``
(world-frame spatial Jacobian), which :func:`point_rows` turns into rows ``nᵀ(ċ_A − ċ_B)``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from cdtsqp.errors import InputError
from cdtsqp.jit import njit
from cdtsqp.robot.model import Robot


class Capsule(NamedTuple):
    """One collision capsule of the robot: the segment [a, b] in its joint's frame and a radius."""

    name: str  # the geometry's name in the model (MJCF geom name)
    joint: int  # Pinocchio joint id carrying it (0: the fixed root, e.g. a torso)
    arm: int  # 0 or 1 when the joint is one of that arm's joints (or below one), else -1 (body)
    a: np.ndarray  # (3,) end point in the joint frame  [m]
    b: np.ndarray  # (3,) other end point (= a for a sphere)  [m]
    radius: float  # [m]


def _geometry(robot: Robot) -> pin.GeometryModel:
    path = str(robot.model_path)
    kind = pin.GeometryType.COLLISION
    try:
        if robot.model_path.suffix.lower() == ".xml":
            return pin.buildGeomFromMJCF(robot.model, path, kind)
        return pin.buildGeomFromUrdf(robot.model, path, kind, str(robot.model_path.parent))
    except Exception as exc:  # pinocchio raises RuntimeError / ValueError on unreadable geometry
        raise InputError(str(robot.descriptor_path), "model", "collision geometry Pinocchio can read",
                         f"{robot.model_path}: {' '.join(str(exc).split())}") from None


def robot_capsules(robot: Robot) -> tuple[list[Capsule], list[str]]:
    """The robot's capsules (and spheres, cylinders as their capsules) and the names skipped."""
    model = robot.model
    arm_of: dict[int, int] = {}
    for k, joints in enumerate(robot.arm_joints):
        for jn in joints:
            arm_of[model.getJointId(jn)] = k
    caps, skipped = [], []
    for g in _geometry(robot).geometryObjects:
        shape, M = g.geometry, g.placement
        kind = type(shape).__name__
        if kind in ("Capsule", "Cylinder"):
            h, r = float(shape.halfLength), float(shape.radius)
        elif kind == "Sphere":
            h, r = 0.0, float(shape.radius)
        else:
            skipped.append(g.name)
            continue
        axis = M.rotation[:, 2] * h
        a, b = M.translation - axis, M.translation + axis
        arm = next((arm_of[j] for j in reversed(model.supports[g.parentJoint]) if j in arm_of), -1)
        caps.append(Capsule(g.name, int(g.parentJoint), arm, a.copy(), b.copy(), r))
    return caps, skipped


class BodyKinematics:
    """End points of chosen capsules at Θ and what :func:`point_rows` needs for their Jacobians."""

    def __init__(self, robot: Robot, capsules: list[Capsule]):
        self.robot, self.capsules = robot, capsules
        self.data = robot.model.createData()
        self.joints = sorted({c.joint for c in capsules})  # distinct joints carrying them
        slot = {j: k for k, j in enumerate(self.joints)}
        self.slot = np.array([slot[c.joint] for c in capsules], dtype=np.int64)  # capsule -> joint slot
        self.A = np.array([c.a for c in capsules], dtype=float).reshape(-1, 3)
        self.B = np.array([c.b for c in capsules], dtype=float).reshape(-1, 3)
        self.radius = np.array([c.radius for c in capsules], dtype=float)
        model = robot.model
        theta_joint = [model.getJointId(jn) for jn in robot.joint_names]
        # mask[s, i]: Θ column i moves joint slot s (its joint is in the support of that joint)
        self.mask = np.array([[tj in set(model.supports[j]) for tj in theta_joint] for j in self.joints],
                             dtype=np.float64).reshape(len(self.joints), robot.n)
        self.v_idx = np.asarray(robot.v_idx)
        self.Rb, self.pb = robot.base.rotation.copy(), robot.base.translation.copy()
        self._oMi = [self.data.oMi[j] for j in self.joints]  # live references (no copy per tick)
        self._J = self.data.J  # a live view of Pinocchio's (6, nv) Jacobian
        nv = robot.model.nv
        self._all_cols = self.v_idx.shape[0] == nv and bool(np.all(self.v_idx == np.arange(nv)))
        self._T = np.empty((len(self.joints), 4, 4))

    def to_model(self, x: np.ndarray, direction: bool = False) -> np.ndarray:
        """A world point (or direction) in the model frame."""
        x = np.asarray(x, dtype=float)
        return self.Rb.T @ (x if direction else x - self.pb)

    def update(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(P, Q, Jt)`` at Θ [rad]: capsule end points (k, 3) [m] in the model frame and the
        world-frame spatial Jacobian over Θ's columns (6, n)."""
        model, data = self.robot.model, self.data
        pin.computeJointJacobians(model, data, self.robot.full_q(theta))
        T = self._T
        for s, M in enumerate(self._oMi):  # (live references into data.oMi)
            T[s] = M.homogeneous
        P, Q = _ends(T, self.slot, self.A, self.B)
        return P, Q, (self._J if self._all_cols else np.ascontiguousarray(self._J[:, self.v_idx]))


@njit(cache=True, nogil=True)
def _ends(T, slot, A, B):
    """End points T_s a, T_s b (k, 3) of the capsules from their joints' placements T (4×4)."""
    k = slot.shape[0]
    P = np.empty((k, 3))
    Q = np.empty((k, 3))
    for i in range(k):
        s = slot[i]
        for r in range(3):
            P[i, r] = T[s, r, 0] * A[i, 0] + T[s, r, 1] * A[i, 1] + T[s, r, 2] * A[i, 2] + T[s, r, 3]
            Q[i, r] = T[s, r, 0] * B[i, 0] + T[s, r, 1] * B[i, 1] + T[s, r, 2] * B[i, 2] + T[s, r, 3]
    return P, Q


@njit(cache=True, nogil=True)
def point_rows(n: np.ndarray, c1: np.ndarray, s1: np.ndarray, c2: np.ndarray, s2: np.ndarray,
               Jt: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Rows ``nᵀ(ċ1 − ċ2)`` (k, n_Θ) for k point pairs: ``c1[i]`` on joint slot ``s1[i]``, ``c2[i]``
    on slot ``s2[i]`` (−1: a fixed point of the scene), normals ``n[i]``, all in the model frame;
    ``Jt`` the (6, n_Θ) spatial Jacobian ``[v; ω]`` and ``mask`` the slots' support columns."""
    k, m = n.shape[0], Jt.shape[1]
    out = np.zeros((k, m))
    for i in range(k):
        nx, ny, nz = n[i, 0], n[i, 1], n[i, 2]
        for side in range(2):
            s = s1[i] if side == 0 else s2[i]
            if s < 0:
                continue
            c = c1[i] if side == 0 else c2[i]
            sign = 1.0 if side == 0 else -1.0
            # nᵀ(v − c × ω) = nᵀv − (n × c)ᵀω... with (c × ω)·n = ω·(n × c)
            ax = ny * c[2] - nz * c[1]
            ay = nz * c[0] - nx * c[2]
            az = nx * c[1] - ny * c[0]
            for col in range(m):
                if mask[s, col] != 0.0:
                    out[i, col] += sign * (nx * Jt[0, col] + ny * Jt[1, col] + nz * Jt[2, col]
                                           - ax * Jt[3, col] - ay * Jt[4, col] - az * Jt[5, col])
    return out
