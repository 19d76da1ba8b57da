"""Joint limits as one velocity box ``lb ≤ q̇ ≤ ub`` (n bounds, not 4n inequality rows).

Position limits become velocity bounds ``γ (q_min − q)/dt ≤ q̇ ≤ γ (q_max − q)/dt`` (γ ∈ (0, 1]:
the fraction of the remaining range that may be covered in one tick), each clamped to the
velocity limits ``[−v_max, v_max]``.

Why the box is never empty (lb ≤ ub for every q, inside or outside the limits):
q_min ≤ q_max and γ/dt > 0 give ``γ(q_min − q)/dt ≤ γ(q_max − q)/dt``; clamping both ends to
the same interval ``[−v_max, v_max]`` is a monotone map, so it keeps the order. A joint above
q_max gets ``ub = clip(γ(q_max − q)/dt) < 0`` (it must move back) and ``lb ≥ −v_max``, so it is
driven back at most at full speed; symmetrically below q_min. With the position bound alone
(no clamp), a joint far outside would ask for more than v_max and a velocity row would make
the QP infeasible (pink #206).
"""

from __future__ import annotations

import numpy as np

from cdtsqp.errors import InputError


def velocity_box(
    q: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    v_max: np.ndarray,
    dt: float,
    gamma: float = 0.5,
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``(lb, ub)`` on q̇  [rad/s].

    q, q_min, q_max: joint positions and limits (n,)  [rad] (±inf for an unlimited joint)
    v_max: velocity limits (n,), > 0  [rad/s]
    dt: control period, > 0  [s]
    gamma: γ ∈ (0, 1], share of the distance to a limit allowed per tick  [1]
    """
    if not (dt > 0 and np.isfinite(dt)):
        raise InputError("velocity_box", "dt", "a finite control period > 0 [s]", repr(dt))
    if not (0 < gamma <= 1):
        raise InputError("velocity_box", "gamma", "0 < γ ≤ 1", repr(gamma))
    q = np.asarray(q, dtype=float)
    if not np.isfinite(q.sum()):
        raise InputError("velocity_box", "q", "finite joint positions [rad]", repr(q))
    # q_min ≤ q_max and v_max > 0 are checked once, when the robot is loaded (cdtsqp.robot).
    k = gamma / dt
    lb = np.subtract(q_min, q)
    lb *= k
    np.maximum(lb, -v_max, out=lb)
    np.minimum(lb, v_max, out=lb)
    ub = np.subtract(q_max, q)
    ub *= k
    np.maximum(ub, -v_max, out=ub)
    np.minimum(ub, v_max, out=ub)
    return lb, ub
