"""Per-tick kinematics: both end-effector poses as unit dual quaternions, with their Jacobians.

Pinocchio gives the frame Jacobians in ``LOCAL_WORLD_ALIGNED`` (``J = [Jv; Jω]``, 6×n); the
dual-quaternion Jacobian follows in closed form (docs/design.md §2), no finite differences:
``J_P = ½ H⁻₄(r) [0; Jω]`` and ``J_D = ½ (H⁻₄(r) [0; Jv] + H⁺₄(p) J_P)`` for ``d = ½ p r``.

That is ``J = M(x) J6`` with the 8×6 map
``M(x) = [[0, ½ A], [½ A, ¼ H⁺₄(p) A]]``, ``A = H⁻₄(r)[:, 1:]`` (the columns of pure ω and v).
Both ``M`` and the pose ``x = [r; ½ p r]`` are linear in ``r`` plus bilinear in ``(p, r)``, so
``[vec M(x); x] = L f`` with the features ``f = [r; p ⊗ r]`` (16,) and a constant 56×16 ``L``
tabulated once from :func:`pose_jacobian_map` and :func:`cdtsqp.dq.from_rt`. A robot placed at
``x_b`` (``x = x_b x_model``, ``J = H⁺₈(x_b) J_model``) folds ``H⁺₈(x_b)`` into ``L``. The
per-robot constants (index maps as slices, frame references, ``L``) live in a
:class:`KinematicsPlan` built on first use, so a tick is the Pinocchio calls and one compiled
call (:func:`dq_poses_into`: the 2×16·16×56 product and the two 8×6·6×n ones;
``benchmarks/bench_kinematics.py``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import pinocchio as pin

from cdtsqp import dq
from cdtsqp.jit import njit
from cdtsqp.robot.model import set_theta

if TYPE_CHECKING:
    from cdtsqp.robot.model import Robot

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ArmPoses(NamedTuple):
    """Both end-effector poses and their 8×n dual-quaternion Jacobians over the full Θ."""

    x1: np.ndarray  # (8,) unit DQ of end-effector 1 in the world
    x2: np.ndarray  # (8,)
    J1: np.ndarray  # (8, n): vec8(ẋ1) = J1 Θ̇ (zero in arm-2 columns when the arms share no joint)
    J2: np.ndarray  # (8, n)


def pose_jacobian_map(r: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``M(x)`` (8×6) with ``vec8(ẋ) = M(x) [v; ω]`` for the pose ``x = r + ε ½ p r``, ``p`` (3,) [m]."""
    A = dq.hminus4(r)[:, 1:]  # vec4(ω̂ r) = A ω for a pure ω̂ = [0; ω]
    M = np.zeros((8, 6))
    M[:4, 3:] = 0.5 * A  # ṙ = ½ ω r
    M[4:, :3] = 0.5 * A  # ḋ = ½ v r + ½ p ṙ
    M[4:, 3:] = 0.25 * dq.hplus4(np.concatenate([[0.0], p])) @ A
    return M


def pose_jacobian(x: np.ndarray, J6: np.ndarray) -> np.ndarray:
    """8×n dual-quaternion Jacobian of pose ``x`` from its 6×n ``[Jv; Jω]`` world-aligned Jacobian."""
    return pose_jacobian_map(x[:4], dq.translation(x)) @ J6


def _feature_map() -> np.ndarray:
    """``L`` (56×16) with ``[vec M(x); x] = L [r; p ⊗ r]`` (row-major ``vec``; ``p ⊗ r`` as p_i r_j)."""

    def value(r, p):
        return np.concatenate([pose_jacobian_map(r, p).ravel(), dq.from_rt(r, p)])

    L = np.zeros((56, 16))
    e4, e3 = np.eye(4), np.eye(3)
    for j in range(4):  # both maps are linear in r for a fixed p, and affine in p
        base = value(e4[j], np.zeros(3))
        L[:, j] = base
        for i in range(3):
            L[:, 4 + 4 * i + j] = value(e4[j], e3[i]) - base
    return L


_L = _feature_map()


def _index_map(idx: np.ndarray, size: int) -> slice | np.ndarray | None:
    """``None`` if ``idx`` is ``0..size-1``, a slice if it is contiguous, else the index array."""
    idx = np.asarray(idx, dtype=int)
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return None if (idx[0] == 0 and idx.size == size) else slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx.copy()


def _no_plan() -> None:
    return None


class KinematicsPlan:
    """What :func:`arm_poses` needs of one robot, resolved once (see :func:`plan`)."""

    __slots__ = ("model", "data", "frames", "fids", "q_neutral", "q_map", "v_map", "LT", "q_idx", "continuous")

    def __init__(self, robot: Robot):
        self.model, self.data = robot.model, robot.data
        self.fids = tuple(robot.ee_frame_ids)
        # data.oMf[f] is a reference into data, updated in place by updateFramePlacements.
        self.frames = tuple(robot.data.oMf[f] for f in self.fids)
        self.q_neutral = robot.q_neutral
        self.q_map = _index_map(robot.q_idx, robot.model.nq)
        self.q_idx, self.continuous = robot.q_idx, robot.continuous
        if robot.continuous.any():  # continuous joints: Θ is the angle, q holds (cos θ, sin θ)
            self.q_map = robot.q_idx
        self.v_map = _index_map(robot.v_idx, robot.model.nv)
        L = _L
        xb = robot.base_dq
        if xb is not None:  # x = x_b x_model, J = H⁺₈(x_b) M(x_model) J6: fold H⁺₈(x_b) into L
            hb = dq.hplus8(xb)
            L = np.vstack([np.einsum("ab,bcf->acf", hb, L[:48].reshape(8, 6, 16)).reshape(48, 16),
                           hb @ L[48:]])
        self.LT = np.ascontiguousarray(L.T)  # (16, 56): [vec M(x), x] of both arms = F LT

    def full_q(self, theta: np.ndarray) -> np.ndarray:
        """Θ (n,) → the full Pinocchio configuration (nq,) (Θ itself when they coincide)."""
        if self.q_map is None:
            return np.asarray(theta, dtype=np.float64)
        if self.continuous.any():
            return set_theta(self.q_neutral.copy(), self.q_idx, self.continuous, theta)
        q = self.q_neutral.copy()
        q[self.q_map] = theta
        return q

    def __reduce__(self):  # holds references into one pin.Data: never copied or pickled
        return _no_plan, ()


def plan(robot: Robot) -> KinematicsPlan:
    """The robot's :class:`KinematicsPlan`, cached on the (frozen) robot object."""
    k = robot.__dict__.get("_kinematics_plan")
    if k is None or k.data is not robot.data:
        k = KinematicsPlan(robot)
        object.__setattr__(robot, "_kinematics_plan", k)  # a cache, not a field (eq/repr ignore it)
    return k


def _feature_index() -> tuple[np.ndarray, np.ndarray]:
    """``(a, b)`` (2×16 each) with ``F = v[a] * v[b]`` the features ``[r; p ⊗ r]`` of both arms.

    ``v = [XYZQUAT of arm 1, XYZQUAT of arm 2, 1]`` (15,): Pinocchio's ``[p_x, p_y, p_z, q_x, q_y,
    q_z, q_w]`` per arm; ``r = [q_w, q_x, q_y, q_z]`` pairs with the trailing 1, ``p_i r_j`` as is.
    """
    r = [6, 3, 4, 5]
    a = [[7 * k + j for j in r] + [7 * k + i for i in range(3) for _ in r] for k in range(2)]
    b = [[14] * 4 + [7 * k + j for _ in range(3) for j in r] for k in range(2)]
    return np.array(a), np.array(b)


FA, FB = _feature_index()  # (for dq_poses_into)


@njit(cache=True, nogil=True)
def dq_poses_into(xq1, xq2, J6_1, J6_2, LT, FA, FB, X, J):
    """Both poses into ``X`` (2, 8) and their Jacobians into ``J`` (2, 8, n, zero on entry) from
    Pinocchio's XYZQUAT (7,) and 6×n world-aligned Jacobians: ``[vec M(x), x] = F LT`` with
    ``F = v[FA] v[FB]``, then ``J = M(x) J6``. Compiled, and callable from other kernels
    (cdtsqp.cdts.kernel._track runs it and the CDTS in one call)."""
    v = np.empty(15)
    v[0:7] = xq1
    v[7:14] = xq2
    v[14] = 1.0
    n = J6_1.shape[1]
    for arm in range(2):
        J6 = J6_1 if arm == 0 else J6_2
        F = np.empty(16)
        for f in range(16):
            F[f] = v[FA[arm, f]] * v[FB[arm, f]]
        Mx = np.zeros(56)
        for f in range(16):
            if F[f] != 0.0:
                for c in range(56):
                    Mx[c] += F[f] * LT[f, c]
        X[arm] = Mx[48:]
        for i in range(8):
            for k in range(6):
                a = Mx[6 * i + k]
                if a != 0.0:
                    for j in range(n):
                        J[arm, i, j] += a * J6[k, j]


@njit(cache=True, nogil=True)
def _dq_poses(xq1, xq2, J6_1, J6_2, LT, FA, FB):
    """``(X, J)``: both poses (2, 8) and Jacobians (2, 8, n) (:func:`dq_poses_into`; two arrays out)."""
    X = np.empty((2, 8))
    J = np.zeros((2, 8, J6_1.shape[1]))
    dq_poses_into(xq1, xq2, J6_1, J6_2, LT, FA, FB, X, J)
    return X, J


def pinocchio_terms(robot: Robot, theta: np.ndarray) -> tuple[KinematicsPlan, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pinocchio's part of a tick: ``(plan, XYZQUAT₁, XYZQUAT₂, J6₁, J6₂)`` at Θ [rad] (Θ columns only)."""
    k = plan(robot)
    model, data = k.model, k.data
    pin.computeJointJacobians(model, data, k.full_q(theta))  # also runs forward kinematics
    pin.updateFramePlacements(model, data)
    f1, f2 = k.fids
    J6_1 = pin.getFrameJacobian(model, data, f1, _LWA)
    J6_2 = pin.getFrameJacobian(model, data, f2, _LWA)
    if k.v_map is not None:
        J6_1, J6_2 = J6_1[:, k.v_map], J6_2[:, k.v_map]
    return k, pin.SE3ToXYZQUAT(k.frames[0]), pin.SE3ToXYZQUAT(k.frames[1]), J6_1, J6_2


def arm_poses(robot: Robot, theta: np.ndarray) -> ArmPoses:
    """Poses and Jacobians of both end-effectors at joint vector ``theta`` (Θ order) [rad]."""
    k, xq1, xq2, J6_1, J6_2 = pinocchio_terms(robot, theta)
    X, J = _dq_poses(xq1, xq2, J6_1, J6_2, k.LT, FA, FB)
    return ArmPoses(X[0], X[1], J[0], J[1])
