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
from cdtsqp.jit import njit
from cdtsqp.limits.proximity import ProximityChi, proximity_chi


@njit(cache=True, nogil=True)
def _tick_box(q, kq_min, kq_max, k, v):
    """``[lb; ub]`` (2, n) at one Θ, or None if Θ is not finite (shapes as in VelocityBox)."""
    n = q.shape[0]
    box = np.empty((2, n))
    for i in range(n):
        if not np.isfinite(q[i]):
            return None
        kq = k * q[i]
        box[0, i] = min(max(kq_min[i] - kq, -v[i]), v[i])
        box[1, i] = min(max(kq_max[i] - kq, -v[i]), v[i])
    return box


@njit(cache=True, nogil=True)
def _tick_box_chi(q, kq_min, kq_max, k, v, q_min, q_max, near, far):
    """``(box, χ)``: :func:`_tick_box` and :func:`~cdtsqp.limits.proximity.proximity_chi` at one Θ
    in one call (box None if Θ is not finite)."""
    return _tick_box(q, kq_min, kq_max, k, v), proximity_chi(q, q_min, q_max, near, far)


class VelocityBox:
    """The box of one robot and control period, built once; calling it at Θ gives ``(lb, ub)``.

    q_min, q_max: joint limits (n,)  [rad];  v_max: velocity limits (n,), > 0  [rad/s]
    dt: control period, > 0  [s];  gamma: γ ∈ (0, 1], share of the distance to a limit per tick  [1]
    """

    def __init__(self, q_min: np.ndarray, q_max: np.ndarray, v_max: np.ndarray, dt: float, gamma: float = 0.5):
        if not (dt > 0 and np.isfinite(dt)):
            raise InputError("velocity_box", "dt", "a finite control period > 0 [s]", repr(dt))
        if not (0 < gamma <= 1):
            raise InputError("velocity_box", "gamma", "0 < γ ≤ 1", repr(gamma))
        if not np.all(np.asarray(q_min) <= np.asarray(q_max)):
            raise InputError("velocity_box", "q_min/q_max", "q_min ≤ q_max for every joint", f"{q_min} / {q_max}")
        if not np.all(np.asarray(v_max) > 0):
            raise InputError("velocity_box", "v_max", "velocity limits > 0 [rad/s]", repr(v_max))
        self.k = gamma / dt  # [1/s]
        self._kq = self.k * np.vstack([q_min, q_max])  # rows: γ q_min/dt, γ q_max/dt  [rad/s]
        self._v = np.asarray(v_max, dtype=float)
        self._minus_v = -self._v
        self._kq_min, self._kq_max = self._kq[0].copy(), self._kq[1].copy()

    def __call__(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(lb, ub)`` on q̇ [rad/s] at joint positions ``q`` [rad] (finite; (n,), or (T, n)
        for a whole trajectory)."""
        if q.ndim == 1:  # one tick: one compiled call (no numpy temporaries)
            if q.shape[0] != self._v.shape[0]:
                raise InputError("velocity_box", "q", f"{self._v.shape[0]} joint positions [rad]", f"{q.shape[0]}")
            box = _tick_box(np.asarray(q, dtype=np.float64), self._kq_min, self._kq_max, self.k, self._v)
            if box is None:
                raise InputError("velocity_box", "q", "finite joint positions [rad]", repr(q))
            return box[0], box[1]
        if not np.isfinite(q.sum()):  # (a trajectory)
            raise InputError("velocity_box", "q", "finite joint positions [rad]", repr(q))
        box = self._kq[:, None, :] - self.k * q  # γ (q_lim − q)/dt, both rows at once
        np.maximum(box, self._minus_v, out=box)
        np.minimum(box, self._v, out=box)
        return box[0], box[1]

    def with_chi(self, q: np.ndarray, chi: ProximityChi) -> tuple[np.ndarray, np.ndarray, float]:
        """``(lb, ub, χ)`` at one Θ = ``q`` (n,) [rad]: ``self(q)`` and ``chi(q)`` in one compiled
        call, the same values (InputError as ``self(q)``)."""
        n = self._v.shape[0]
        if q.ndim != 1 or q.shape[0] != n or chi.q_min.shape != (n,) or chi.q_max.shape != (n,):
            raise InputError("velocity_box", "q", f"{n} joint positions [rad] (and χ's limits)", f"shape {q.shape}")
        box, x = _tick_box_chi(np.asarray(q, dtype=np.float64), self._kq_min, self._kq_max, self.k, self._v,
                               chi.q_min, chi.q_max, chi.near, chi.far)
        if box is None:
            raise InputError("velocity_box", "q", "finite joint positions [rad]", repr(q))
        return box[0], box[1], x


def velocity_box(
    q: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    v_max: np.ndarray,
    dt: float,
    gamma: float = 0.5,
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``(lb, ub)`` on q̇  [rad/s] (a one-off :class:`VelocityBox`; see it for the units)."""
    return VelocityBox(q_min, q_max, v_max, dt, gamma)(np.asarray(q, dtype=float))
