"""The cooperative dual task-space (paper §II-B, DESIGN.md §3): x_r, x_a and their exact Jacobians.

``x_r = x2* x1`` (eq. 2) and ``x_a = x2 x_r/2`` (eq. 3), where ``x_r/2 = s + ε ¼ p_r s`` with
``s = P(x_r)^½`` (half the angle, half the translation). ``J_r`` is eq. (5). ``J_a`` is **exact**:
the paper's eq. (6) (and DQ Robotics) uses ``ṡ = ½ ṙ s*``, true only when ``ṙ`` commutes with
``s``; here ``s s = r`` gives ``(H⁺₄(s) + H⁻₄(s)) ṡ = ṙ``, solved in closed form.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from cdtsqp import dq
from cdtsqp.kinematics import ArmPoses


def _half_rotation_inverse(s: np.ndarray) -> np.ndarray:
    """``(H⁺₄(s) + H⁻₄(s))⁻¹`` for a unit quaternion ``s`` with ``s₀ > 0``.

    ``H⁺₄(s) + H⁻₄(s) = 2 [[s₀, −vᵀ], [v, s₀ I]]`` whose inverse, for ``s₀² + |v|² = 1``, is
    ``½ [[s₀, vᵀ], [−v, (I − v vᵀ)/s₀]]``.
    """
    s0, v = s[0], s[1:]
    M = np.empty((4, 4))
    M[0, 0] = s0
    M[0, 1:] = v
    M[1:, 0] = -v
    M[1:, 1:] = (np.eye(3) - np.outer(v, v)) / s0
    return 0.5 * M


class Cdts:
    """The CDTS at one configuration. Quantities are computed on first use and cached.

    Attributes ending in ``J_`` are Jacobians over the full Θ (8×n or 4×n or 1×n).
    """

    def __init__(self, arms: ArmPoses, x_r: np.ndarray, J_r: np.ndarray):
        self.x1, self.x2, self.J1, self.J2 = arms
        self.x_r = x_r  # (8,) relative pose, on the tracked branch
        self.J_r = J_r  # (8, n) eq. (5), sign-matched to x_r

    @property
    def n(self) -> int:
        return self.J1.shape[1]

    # --- x_r/2 and x_a -------------------------------------------------------------
    @cached_property
    def _half(self) -> tuple[np.ndarray, np.ndarray]:
        r = self.x_r[:4]
        s = dq.sqrt_rotation(r)
        p_r, J_p = self.relative_translation, self.relative_translation_jacobian
        J_s = _half_rotation_inverse(s) @ self.J_r[:4]
        x_h = np.concatenate([s, 0.25 * dq.qmul(p_r, s)])
        J_h = np.empty((8, self.n))
        J_h[:4] = J_s
        J_h[4:] = 0.25 * (dq.hminus4(s) @ J_p + dq.hplus4(p_r) @ J_s)
        return x_h, J_h

    @property
    def x_r_half(self) -> np.ndarray:
        """``x_r/2`` (8,): half the relative rotation and half the relative translation."""
        return self._half[0]

    @property
    def J_r_half(self) -> np.ndarray:
        """Exact Jacobian of ``x_r/2`` (8×n)."""
        return self._half[1]

    @cached_property
    def x_a(self) -> np.ndarray:
        """Absolute pose ``x_a = x2 x_r/2`` (8,)."""
        return dq.mul(self.x2, self.x_r_half)

    @cached_property
    def J_a(self) -> np.ndarray:
        """Exact absolute-pose Jacobian ``H⁺₈(x2) J_{x_r/2} + H⁻₈(x_r/2) J2`` (8×n)."""
        return dq.hplus8(self.x2) @ self.J_r_half + dq.hminus8(self.x_r_half) @ self.J2

    # --- primitives' raw quantities (Lemmas 1–5) ----------------------------------
    @cached_property
    def relative_translation(self) -> np.ndarray:
        """``p_r = 2 D(x_r) P(x_r)*`` as a pure quaternion (4,) [m], in hand-2's frame."""
        return dq.translation_quat(self.x_r)

    @cached_property
    def relative_translation_jacobian(self) -> np.ndarray:
        """Lemma 2: ``J_pr = 2 H⁻₄(P(x_r)*) J_D + 2 H⁺₄(D(x_r)) C4 J_P`` (4×n)."""
        return _translation_jacobian(self.x_r, self.J_r)

    @cached_property
    def absolute_translation(self) -> np.ndarray:
        """``p_a = 2 D(x_a) P(x_a)*`` (4,) [m], in the world frame."""
        return dq.translation_quat(self.x_a)

    @cached_property
    def absolute_translation_jacobian(self) -> np.ndarray:
        """Lemma 5 (4×n), on the exact ``J_a``."""
        return _translation_jacobian(self.x_a, self.J_a)


def _translation_jacobian(x: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Jacobian of ``p = 2 D P*`` given the pose Jacobian ``J`` (8×n)."""
    return 2.0 * (dq.hminus4(dq.qconj(x[:4])) @ J[4:] + dq.hplus4(x[4:]) @ (dq.C4 @ J[:4]))


class CdtsTracker:
    """Computes the CDTS tick after tick, keeping ``x_r`` on a continuous branch.

    Unit dual quaternions double-cover SE(3): ``x_r`` and ``−x_r`` are the same pose, but
    ``x_r/2`` (so ``x_a``) differs by a half turn. The tracker flips ``x_r`` (and ``J_r``) so
    that ``vec(x_r) · vec(x_r,prev) ≥ 0``; the first tick picks ``P(x_r)₀ ≥ 0``.
    """

    def __init__(self) -> None:
        self._prev: np.ndarray | None = None

    def reset(self, x_r_prev: np.ndarray | None = None) -> None:
        """Forget the branch (or seed it with a known ``x_r``)."""
        self._prev = None if x_r_prev is None else np.asarray(x_r_prev, dtype=float).copy()

    def update(self, arms: ArmPoses) -> Cdts:
        """The CDTS of ``arms``, with ``x_r`` on the tracked branch."""
        x_r = dq.mul(dq.conj(arms.x2), arms.x1)
        J_r = dq.hplus8(dq.conj(arms.x2)) @ arms.J1 + dq.hminus8(arms.x1) @ (dq.C8 @ arms.J2)
        ref = self._prev
        flip = (x_r[0] < 0.0) if ref is None else (float(x_r @ ref) < 0.0)
        if flip:
            x_r, J_r = -x_r, -J_r
        self._prev = x_r
        return Cdts(arms, x_r, J_r)


def cdts(arms: ArmPoses, x_r_ref: np.ndarray | None = None) -> Cdts:
    """One-off CDTS (branch chosen against ``x_r_ref``, or with ``P(x_r)₀ ≥ 0``)."""
    tracker = CdtsTracker()
    tracker.reset(x_r_ref)
    return tracker.update(arms)
