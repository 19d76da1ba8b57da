"""χ of eq. (9) from the joint limits' proximity, compiled (one call per tick; docs/design.md §5).

With ``d`` the smallest distance of any joint to its nearest limit as a fraction of its range,
``u = clip((far − d)/(far − near), 0, 1)`` and χ = u²(3 − 2u): 0 for d ≥ far, 1 for d ≤ near,
a smoothstep in between (scenario ``chi: {type: joint_limit_proximity}``).
"""

from __future__ import annotations

import numpy as np

from cdtsqp.jit import njit


@njit(cache=True, nogil=True)
def proximity_chi(theta: np.ndarray, q_min: np.ndarray, q_max: np.ndarray, near: float, far: float) -> float:
    """χ ∈ [0, 1] at Θ [rad] for limits ``q_min``, ``q_max`` [rad] and fractions ``near < far`` [1]
    (NaN in Θ gives NaN: the caller's checks report it)."""
    d = np.inf
    for i in range(theta.shape[0]):
        f = min(theta[i] - q_min[i], q_max[i] - theta[i]) / (q_max[i] - q_min[i])
        if f < d or f != f:
            d = f
    u = min(max((far - d) / (far - near), 0.0), 1.0)
    if d != d:
        return d
    return u * u * (3.0 - 2.0 * u)


class ProximityChi:
    """χ of eq. (9) as a function of Θ [rad] (ControlStep's ``chi``) with its constants bound:
    limits ``q_min``, ``q_max`` (n,) [rad], fractions ``near < far`` [1]. A ControlStep whose
    controller reads the velocity box computes both in one compiled call
    (:meth:`cdtsqp.limits.velocity_box.VelocityBox.with_chi`)."""

    __slots__ = ("q_min", "q_max", "near", "far")

    def __init__(self, q_min: np.ndarray, q_max: np.ndarray, near: float, far: float):
        self.q_min = np.ascontiguousarray(q_min, dtype=np.float64)
        self.q_max = np.ascontiguousarray(q_max, dtype=np.float64)
        self.near, self.far = float(near), float(far)

    def __call__(self, theta: np.ndarray) -> float:
        return proximity_chi(np.asarray(theta, dtype=np.float64), self.q_min, self.q_max, self.near, self.far)
