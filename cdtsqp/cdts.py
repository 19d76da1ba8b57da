"""The cooperative dual task-space (paper §II-B, DESIGN.md §3): x_r, x_a and their exact Jacobians.

``x_r = x2* x1`` (eq. 2) and ``x_a = x2 x_r/2`` (eq. 3), where ``x_r/2 = s + ε ¼ p_r s`` with
``s = P(x_r)^½`` (half the angle, half the translation). ``J_r`` is eq. (5). ``J_a`` is **exact**:
the paper's eq. (6) (and DQ Robotics) uses ``ṡ = ½ ṙ s*``, true only when ``ṙ`` commutes with
``s``; here ``s s = r`` gives ``(H⁺₄(s) + H⁻₄(s)) ṡ = ṙ``, solved in closed form.

Speed: the (dual) quaternions are multiplied as Python floats and each operator that maps a
Jacobian (``H⁺₈(x2*)``, ``H⁻₈(x1) C8``, …) comes out of one fancy index with a table built once
from its definition here (:func:`cdtsqp.dq.linear_table`); a tick is a handful of 8×8 products.
"""

from __future__ import annotations

from math import sqrt

import numpy as np

from cdtsqp import dq
from cdtsqp.kinematics import ArmPoses


class _cached:
    """``functools.cached_property`` without its lock (which costs ≈0.5 µs at each first access)."""

    def __init__(self, fn):
        self.fn, self.name, self.__doc__ = fn, fn.__name__, fn.__doc__

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.fn(obj)
        return value


# ---------------------------------------------------------------- operator tables
def _relative_operators(z: np.ndarray) -> np.ndarray:
    """``[H⁺₈(x2*), H⁻₈(x1) C8]`` of ``z = [x1; x2]``: ``J_r = H⁺₈(x2*) J1 + H⁻₈(x1) C8 J2`` (eq. 5)."""
    x1, x2 = z[:8], z[8:16]
    return np.stack([dq.hplus8(dq.conj(x2)), dq.hminus8(x1) @ dq.C8])


def _absolute_operators(u: np.ndarray) -> np.ndarray:
    """``[B, A, H⁺₈(x2), H⁻₈(x_r/2)]`` from ``u`` (39,), laid out as in :meth:`Cdts._absolute`.

    ``[J_s; J_pr] = B J_r`` with ``B = [[K, 0], T(x_r)]``, ``K = (H⁺₄(s) + H⁻₄(s))⁻¹`` and ``T``
    Lemma 2's map; ``J_{x_r/2} = A [J_s; J_pr]`` with ``A = [[I, 0], [¼ H⁺₄(p_r), ¼ H⁻₄(s)]]``
    (the derivative of ``¼ p_r s``); then ``J_a = H⁺₈(x2) J_{x_r/2} + H⁻₈(x_r/2) J2``.
    ``u = [s (4), the upper triangle of (I − v vᵀ)/s₀ (6), x_r (8), p_r (4), 1, x2 (8), x_r/2 (8)]``.
    """
    s, m, x_r, p_r, one, x2, x_h = u[:4], u[4:10], u[10:18], u[18:22], u[22], u[23:31], u[31:39]
    K = 0.5 * np.array([[s[0], s[1], s[2], s[3]],
                        [-s[1], m[0], m[1], m[2]],
                        [-s[2], m[1], m[3], m[4]],
                        [-s[3], m[2], m[4], m[5]]])  # ½ [[s₀, vᵀ], [−v, (I − v vᵀ)/s₀]]
    Z, eye = np.zeros((4, 4)), one * np.eye(4)
    B = np.vstack([np.hstack([K, Z]), _translation_operator(x_r)])
    A = np.block([[eye, Z], [0.25 * dq.hplus4(p_r), 0.25 * dq.hminus4(s)]])
    return np.stack([B, A, dq.hplus8(x2), dq.hminus8(x_h)])


def _translation_operator(x: np.ndarray) -> np.ndarray:
    """``T(x) = [2 H⁺₄(D) C4, 2 H⁻₄(P*)]`` (4×8): ``J_p = T(x) J`` for ``p = 2 D P*`` (Lemmas 2, 5)."""
    return np.hstack([2.0 * dq.hplus4(x[4:]) @ dq.C4, 2.0 * dq.hminus4(dq.qconj(x[:4]))])


_REL = dq.linear_table(_relative_operators, 16)
_REL_FLIPPED = -_REL.coef  # the same operators for −x_r (the other branch)
_TRA = dq.linear_table(_translation_operator, 8)
_ABS = dq.linear_table(_absolute_operators, 39)


def _translation(x: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``p = 2 D P*`` (4,) [m] and its Jacobian ``T(x) J`` (4×n), given the pose Jacobian ``J`` (8×n).

    ``p = T(x)[:, :4] vec(P)``, since ``2 H⁺₄(D) C4 vec(P) = 2 vec(D P*)``: one table lookup for both.
    """
    T = dq.padded(x, 8)[_TRA.idx] * _TRA.coef
    return T[:, :4].dot(x[:4]), T.dot(J)


def _absolute_tail(x_r: list[float]) -> list[float] | None:
    """``[s (4), (I − v vᵀ)/s₀ (6), p_r (4), 1, x_r/2 (8)]`` (23 floats) from ``x_r`` as floats;
    ``None`` when ``P(x_r) = −1`` (``x_r/2`` is not unique).

    ``s = (1 + r)/‖1 + r‖`` is ``r^½`` (``r = P(x_r)``) and ``x_r/2 = s + ε ¼ p_r s``.
    """
    r0, r1, r2, r3 = x_r[:4]
    s0 = r0 + 1.0
    norm = sqrt(s0 * s0 + r1 * r1 + r2 * r2 + r3 * r3)
    if norm < 1e-12:
        return None
    w, a, b, c = s = [s0 / norm, r1 / norm, r2 / norm, r3 / norm]
    p_r = dq.translation_list(x_r)
    d = dq.qmul_list(p_r, s)
    tail = [w, a, b, c, (1.0 - a * a) / w, -(a * b) / w, -(a * c) / w, (1.0 - b * b) / w,
            -(b * c) / w, (1.0 - c * c) / w]
    tail += p_r
    tail += (1.0, w, a, b, c, 0.25 * d[0], 0.25 * d[1], 0.25 * d[2], 0.25 * d[3])
    return tail


# The tick's inputs as one array v = [x1, x2, 0, x_r, tail] (48,): x1 0–7, x2 8–15, the padding 0
# at 16, x_r 17–24, s 25–28, (I − v vᵀ)/s₀ 29–34, p_r 35–38, 1 at 39, x_r/2 40–47. _V_OF_U maps
# the argument u of _absolute_operators (and its padding) into v; one fancy index gives
# O = v[idx] * coef = ±[H⁺₈(x2*), H⁻₈(x1) C8] (the ± of the branch), B, A, H⁺₈(x2), H⁻₈(x_r/2).
_V_OF_U = np.array([25, 26, 27, 28, 29, 30, 31, 32, 33, 34, *range(17, 25), 35, 36, 37, 38, 39,
                    *range(8, 16), *range(40, 48), 16])
_ABS_IN_V = _V_OF_U[_ABS.idx]
_TICK_IDX = np.concatenate([_REL.idx, _ABS_IN_V])
_TICK_COEF = np.concatenate([_REL.coef, _ABS.coef])
_TICK_COEF_FLIPPED = np.concatenate([_REL_FLIPPED, _ABS.coef])


# ---------------------------------------------------------------- the CDTS at one tick
class Cdts:
    """The CDTS at one configuration. Quantities are computed on first use and cached
    (:meth:`CdtsTracker.update` fills in ``x_a`` & co. at once, which is cheaper).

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
    def _absolute(self) -> None:
        """Set ``x_r/2``, its exact Jacobian, ``x_a`` and ``J_a`` at once (and Lemma 2's ``J_pr``).

        ``s = (1 + r)/‖1 + r‖`` is ``r^½`` (``r = P(x_r)``, ``s₀ > 0`` on the tracked branch), and
        ``x_r/2 = s + ε ¼ p_r s``. Its Jacobian: ``J_s = K J_P`` (from ``s ṡ + ṡ s = ṙ``) and
        ``¼ (H⁺₄(p_r) J_s + H⁻₄(s) J_pr)``; ``J_pr`` comes out on the way and is kept.
        """
        x_r = self.x_r.tolist()
        tail = _absolute_tail(x_r)
        if tail is None:
            raise ValueError("square root of the quaternion -1 is not unique")
        v = np.array(self.x1.tolist() + self.x2.tolist() + [0.0] + x_r + tail)
        O = v[_ABS_IN_V] * _ABS.coef  # B, A, H⁺₈(x2), H⁻₈(x_r/2)
        J_s_pr = O[0].dot(self.J_r)  # [J_s; J_pr]
        self.J_r_half = J_h = O[1].dot(J_s_pr)
        self.x_r_half = x_h = v[40:48]
        self.x_a = O[2].dot(x_h)  # x2 x_r/2
        self.J_a = J_a = O[2].dot(J_h)
        J_a += O[3].dot(self.J2)
        if "relative_translation_jacobian" not in self.__dict__:
            self.relative_translation, self.relative_translation_jacobian = v[35:39], J_s_pr[4:]

    @_cached
    def x_r_half(self) -> np.ndarray:
        """``x_r/2`` (8,): half the relative rotation and half the relative translation."""
        self._absolute()
        return self.x_r_half

    @_cached
    def J_r_half(self) -> np.ndarray:
        """Exact Jacobian of ``x_r/2`` (8×n)."""
        self._absolute()
        return self.J_r_half

    @_cached
    def x_a(self) -> np.ndarray:
        """Absolute pose ``x_a = x2 x_r/2`` (8,)."""
        self._absolute()
        return self.x_a

    @_cached
    def J_a(self) -> np.ndarray:
        """Exact absolute-pose Jacobian ``H⁺₈(x2) J_{x_r/2} + H⁻₈(x_r/2) J2`` (8×n)."""
        self._absolute()
        return self.J_a

    # --- primitives' raw quantities (Lemmas 1–5) ----------------------------------
    # (each pair is computed together, whichever of the two is asked for first)
    @_cached
    def relative_translation(self) -> np.ndarray:
        """``p_r = 2 D(x_r) P(x_r)*`` as a pure quaternion (4,) [m], in hand-2's frame."""
        self.relative_translation, self.relative_translation_jacobian = _translation(self.x_r, self.J_r)
        return self.relative_translation

    @_cached
    def relative_translation_jacobian(self) -> np.ndarray:
        """Lemma 2: ``J_pr = 2 H⁻₄(P(x_r)*) J_D + 2 H⁺₄(D(x_r)) C4 J_P`` (4×n)."""
        self.relative_translation, self.relative_translation_jacobian = _translation(self.x_r, self.J_r)
        return self.relative_translation_jacobian

    @_cached
    def absolute_translation(self) -> np.ndarray:
        """``p_a = 2 D(x_a) P(x_a)*`` (4,) [m], in the world frame."""
        self.absolute_translation, self.absolute_translation_jacobian = _translation(self.x_a, self.J_a)
        return self.absolute_translation

    @_cached
    def absolute_translation_jacobian(self) -> np.ndarray:
        """Lemma 5 (4×n), on the exact ``J_a``."""
        self.absolute_translation, self.absolute_translation_jacobian = _translation(self.x_a, self.J_a)
        return self.absolute_translation_jacobian


class CdtsTracker:
    """Computes the CDTS tick after tick, keeping ``x_r`` on a continuous branch.

    Unit dual quaternions double-cover SE(3): ``x_r`` and ``−x_r`` are the same pose, but
    ``x_r/2`` (so ``x_a``) differs by a half turn. The tracker flips ``x_r`` (and ``J_r``) so
    that ``vec(x_r) · vec(x_r,prev) ≥ 0``; the first tick picks ``P(x_r)₀ ≥ 0``.
    """

    def __init__(self) -> None:
        self._prev: list[float] | None = None

    def reset(self, x_r_prev: np.ndarray | None = None) -> None:
        """Forget the branch (or seed it with a known ``x_r``)."""
        self._prev = None if x_r_prev is None else np.asarray(x_r_prev, dtype=float).tolist()

    def update(self, arms: ArmPoses) -> Cdts:
        """The CDTS of ``arms``, with ``x_r`` on the tracked branch."""
        x1, x2 = arms.x1.tolist(), arms.x2.tolist()
        x_r = dq.mul_list(dq.conj_list(x2), x1)
        ref = self._prev
        flip = (x_r[0] if ref is None else dq.dot_list(x_r, ref)) < 0.0
        if flip:
            x_r = [-v for v in x_r]
        self._prev = x_r
        J1, J2 = arms.J1, arms.J2
        tail = _absolute_tail(x_r)
        if tail is None:  # x_r/2 is not unique: J_r only (x_a raises if it is asked for)
            z = np.array(x1 + x2 + [0.0] + x_r)  # the table reads z[:17]; x_r rides along
            H = z[_REL.idx] * (_REL_FLIPPED if flip else _REL.coef)  # ±[H⁺₈(x2*), H⁻₈(x1) C8]
            J_r = H[0].dot(J1)
            J_r += H[1].dot(J2)
            return Cdts(arms, z[17:], J_r)
        # The run log records x_a every tick, so the absolute quantities are computed here, with
        # the relative ones: one array, one table lookup (see _TICK_IDX), seven 8×8 products.
        v = np.array(x1 + x2 + [0.0] + x_r + tail)
        O = v[_TICK_IDX] * (_TICK_COEF_FLIPPED if flip else _TICK_COEF)
        J_r = O[0].dot(J1)
        J_r += O[1].dot(J2)
        c = Cdts(arms, v[17:25], J_r)
        J_s_pr = O[2].dot(J_r)  # [J_s; J_pr]
        c.J_r_half = J_h = O[3].dot(J_s_pr)
        c.x_r_half = x_h = v[40:48]
        H_x2 = O[4]
        c.x_a = H_x2.dot(x_h)  # x2 x_r/2
        c.J_a = J_a = H_x2.dot(J_h)
        J_a += O[5].dot(J2)
        c.relative_translation, c.relative_translation_jacobian = v[35:39], J_s_pr[4:]
        return c


def cdts(arms: ArmPoses, x_r_ref: np.ndarray | None = None) -> Cdts:
    """One-off CDTS (branch chosen against ``x_r_ref``, or with ``P(x_r)₀ ≥ 0``)."""
    tracker = CdtsTracker()
    tracker.reset(x_r_ref)
    return tracker.update(arms)
