"""Dual-quaternion algebra on numpy arrays (ours; docs/design.md §2).

Quaternions are 4-vectors ``[w, x, y, z]``. Dual quaternions ``x = P + ε D`` are 8-vectors
``vec8(x) = [η, μ1, μ2, μ3, η', μ1', μ2', μ3']`` (DQ Robotics' order). A pose is
``x = r + ε ½ p r`` with ``p`` the translation in the parent (world) frame.
Hamilton operators satisfy ``vec(a b) = H⁺(a) vec(b) = H⁻(b) vec(a)``.
``log``/``exp``/``pow`` use DQ Robotics' decoupled definitions:
``log x = ½ φ n + ε ½ p`` (pure primary and dual parts), so ``x^a`` has angle ``aφ`` and
translation ``a p``.

Speed (the per-tick path calls these thousands of times): a small numpy call has a fixed overhead
far above its arithmetic, so products of single (dual) quaternions run on Python floats
(:func:`qmul_list`, :func:`mul_list`), and every Hamilton-type operator, whose entries are each
± one coefficient of its argument, is one fancy index into that argument with a precomputed
table (:func:`linear_table`, built once from the readable definitions below).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

C4 = np.diag([1.0, -1.0, -1.0, -1.0])  # vec4(q*) = C4 vec4(q)
C8 = np.diag([1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0])  # vec8(x*) = C8 vec8(x)
IDENTITY = np.array([1.0, 0, 0, 0, 0, 0, 0, 0])
_CONJ4 = np.array([1.0, -1.0, -1.0, -1.0])
_CONJ8 = np.array([1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0])


# ---------------------------------------------------------------- operator tables


class LinearTable(NamedTuple):
    """A matrix map ``f`` linear in a k-vector ``v``, each entry ± (scaled) one coefficient of ``v``.

    ``f(v) == z[idx] * coef`` with ``z = [v, 0]`` (index ``k`` reads the padding 0).
    """

    idx: np.ndarray  # int, shape of f(v)
    coef: np.ndarray  # float, shape of f(v); 0 where f(v) is structurally zero


def linear_table(f: Callable[[np.ndarray], np.ndarray], k: int) -> LinearTable:
    """Tabulate ``f`` by probing it on the unit vectors of R^k (raises if an entry mixes coefficients)."""
    cols = np.stack([np.asarray(f(e), dtype=float) for e in np.eye(k)])  # (k, *shape)
    used = cols != 0.0
    if (used.sum(axis=0) > 1).any():
        raise ValueError("linear_table: an entry of f depends on more than one coefficient")
    idx = np.where(used.any(axis=0), used.argmax(axis=0), k)
    return LinearTable(idx, cols.sum(axis=0))


def padded(x: np.ndarray, k: int) -> np.ndarray:
    """``[x, 0]`` (k + 1,): the argument a :class:`LinearTable` indexes."""
    z = np.empty(k + 1)
    z[:k] = x
    z[k] = 0.0
    return z


def _vec(x, k: int) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape != (k,):
        raise ValueError(f"expected {k} coefficients, got shape {x.shape}")
    return x


# ---------------------------------------------------------------- float kernels
# Plain-float versions of the products, for the per-tick path (no numpy call at all).


def qmul_list(a: Sequence[float], b: Sequence[float]) -> list[float]:
    """Hamilton product ``a b`` of two quaternions given as 4 floats."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return [
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    ]


def mul_list(a: Sequence[float], b: Sequence[float]) -> list[float]:
    """Dual-quaternion product ``a b = P_a P_b + ε (P_a D_b + D_a P_b)`` on 8 floats each."""
    a0, a1, a2, a3, a4, a5, a6, a7 = a  # P_a = a0..a3, D_a = a4..a7
    b0, b1, b2, b3, b4, b5, b6, b7 = b
    return [
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        (a0 * b4 - a1 * b5 - a2 * b6 - a3 * b7) + (a4 * b0 - a5 * b1 - a6 * b2 - a7 * b3),
        (a0 * b5 + a1 * b4 + a2 * b7 - a3 * b6) + (a4 * b1 + a5 * b0 + a6 * b3 - a7 * b2),
        (a0 * b6 - a1 * b7 + a2 * b4 + a3 * b5) + (a4 * b2 - a5 * b3 + a6 * b0 + a7 * b1),
        (a0 * b7 + a1 * b6 - a2 * b5 + a3 * b4) + (a4 * b3 + a5 * b2 - a6 * b1 + a7 * b0),
    ]


def conj_list(x: Sequence[float]) -> list[float]:
    """``x*`` of a (dual) quaternion given as 4 or 8 floats."""
    if len(x) == 4:
        return [x[0], -x[1], -x[2], -x[3]]
    return [x[0], -x[1], -x[2], -x[3], x[4], -x[5], -x[6], -x[7]]


def dot_list(a: Sequence[float], b: Sequence[float]) -> float:
    """``vec(a) · vec(b)`` of two dual quaternions given as 8 floats."""
    a0, a1, a2, a3, a4, a5, a6, a7 = a
    b0, b1, b2, b3, b4, b5, b6, b7 = b
    return a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3 + a4 * b4 + a5 * b5 + a6 * b6 + a7 * b7


def _floats(a) -> list[float]:
    return np.asarray(a, dtype=float).tolist()


# ---------------------------------------------------------------- quaternions


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of two quaternions."""
    return np.array(qmul_list(_floats(a), _floats(b)))


def qconj(q: np.ndarray) -> np.ndarray:
    """Quaternion conjugate ``q*``."""
    return q * _CONJ4


def _hplus4_def(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def _hminus4_def(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


_HP4 = linear_table(_hplus4_def, 4)
_HM4 = linear_table(_hminus4_def, 4)


def hplus4(q: np.ndarray) -> np.ndarray:
    """``H⁺₄(q) = [[w, −x, −y, −z], [x, w, −z, y], [y, z, w, −x], [z, −y, x, w]]``: ``vec4(q b) = H⁺₄(q) vec4(b)``."""
    return _vec(q, 4)[_HP4.idx] * _HP4.coef  # no zero entry: no padding


def hminus4(q: np.ndarray) -> np.ndarray:
    """``H⁻₄(q) = [[w, −x, −y, −z], [x, w, z, −y], [y, −z, w, x], [z, y, −x, w]]``: ``vec4(a q) = H⁻₄(q) vec4(a)``."""
    return _vec(q, 4)[_HM4.idx] * _HM4.coef


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` (with w ≥ 0) of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return q if q[0] >= 0.0 else -q


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion ``[w, x, y, z]``."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def quat_from_rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion of ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (angles in [rad], URDF/ROS convention)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def quat_axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Unit quaternion of a rotation by ``angle`` [rad] about ``axis`` (normalised here)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * a])


# ---------------------------------------------------------------- dual quaternions


def P(x: np.ndarray) -> np.ndarray:
    """Primary part (the rotation quaternion of a pose)."""
    return x[:4]


def D(x: np.ndarray) -> np.ndarray:
    """Dual part."""
    return x[4:]


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dual-quaternion product ``a b``."""
    return np.array(mul_list(_floats(a), _floats(b)))


def conj(x: np.ndarray) -> np.ndarray:
    """Dual-quaternion conjugate ``x* = P* + ε D*`` (the inverse of a unit dual quaternion)."""
    return x * _CONJ8


def norm(x: np.ndarray) -> np.ndarray:
    """Dual-quaternion norm ``‖x‖ = √(x x*)``, a dual scalar returned as an 8-vector."""
    p = x[:4]
    n = float(np.linalg.norm(p))
    out = np.zeros(8)
    out[0] = n
    out[4] = float(p @ x[4:]) / n if n > 0 else 0.0
    return out


def is_unit(x: np.ndarray, tol: float = 1e-9) -> bool:
    """True when ``x`` is a unit dual quaternion: ``|P| = 1`` and ``P·D = 0``."""
    p = x[:4]
    return abs(p @ p - 1.0) <= tol and abs(p @ x[4:]) <= tol


def normalize(x: np.ndarray) -> np.ndarray:
    """``x / ‖x‖``: the nearest unit dual quaternion (``|P| = 1``, ``P·D = 0``)."""
    p, d = x[:4], x[4:]
    n = float(np.linalg.norm(p))
    if not np.isfinite(n) or n == 0.0:
        raise ValueError("cannot normalise a dual quaternion with zero primary part")
    pn = p / n
    return np.concatenate([pn, d / n - pn * float(pn @ d) / n])


def _hplus8_def(x: np.ndarray) -> np.ndarray:
    hp, hd = _hplus4_def(x[:4]), _hplus4_def(x[4:])
    return np.block([[hp, np.zeros((4, 4))], [hd, hp]])


def _hminus8_def(x: np.ndarray) -> np.ndarray:
    hm, hd = _hminus4_def(x[:4]), _hminus4_def(x[4:])
    return np.block([[hm, np.zeros((4, 4))], [hd, hm]])


_HP8 = linear_table(_hplus8_def, 8)
_HM8 = linear_table(_hminus8_def, 8)


def hplus8(x: np.ndarray) -> np.ndarray:
    """``H⁺₈(x) = [[H⁺₄(P), 0], [H⁺₄(D), H⁺₄(P)]]``: ``vec8(x y) = H⁺₈(x) vec8(y)``."""
    return padded(_vec(x, 8), 8)[_HP8.idx] * _HP8.coef


def hminus8(x: np.ndarray) -> np.ndarray:
    """``H⁻₈(x) = [[H⁻₄(P), 0], [H⁻₄(D), H⁻₄(P)]]``: ``vec8(y x) = H⁻₈(x) vec8(y)``."""
    return padded(_vec(x, 8), 8)[_HM8.idx] * _HM8.coef


def from_rt_list(r: Sequence[float], p: Sequence[float]) -> list[float]:
    """Pose ``x = r + ε ½ p r`` as 8 floats, from 4 floats ``r`` and 3 floats ``p`` [m]."""
    d = qmul_list((0.0, p[0], p[1], p[2]), r)
    return [r[0], r[1], r[2], r[3], 0.5 * d[0], 0.5 * d[1], 0.5 * d[2], 0.5 * d[3]]


def from_rt(r: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Pose ``x = r + ε ½ p r`` from a unit quaternion ``r`` and a translation ``p`` [m] (3,)."""
    return np.array(from_rt_list(_floats(r), _floats(p)))


def rotation(x: np.ndarray) -> np.ndarray:
    """Rotation quaternion of a pose (its primary part)."""
    return x[:4].copy()


def translation_list(x: Sequence[float]) -> list[float]:
    """Translation ``p = 2 D P*`` as a pure quaternion, 4 floats, of a pose given as 8 floats."""
    w, a, b, c, d0, d1, d2, d3 = x
    t = qmul_list((d0, d1, d2, d3), (w, -a, -b, -c))
    return [2.0 * t[0], 2.0 * t[1], 2.0 * t[2], 2.0 * t[3]]


def translation_quat(x: np.ndarray) -> np.ndarray:
    """Translation as a pure quaternion ``p = 2 D P*`` (4,)."""
    return np.array(translation_list(_floats(x)))


def translation(x: np.ndarray) -> np.ndarray:
    """Translation ``p`` [m] (3,) of a pose."""
    return translation_quat(x)[1:]


def from_matrix(T: np.ndarray) -> np.ndarray:
    """Pose from a 4×4 homogeneous matrix."""
    T = np.asarray(T, dtype=float)
    return from_rt(quat_from_matrix(T[:3, :3]), T[:3, 3])


def to_matrix(x: np.ndarray) -> np.ndarray:
    """4×4 homogeneous matrix of a unit dual quaternion."""
    T = np.eye(4)
    T[:3, :3] = quat_to_matrix(x[:4])
    T[:3, 3] = translation(x)
    return T


def from_se3(M) -> np.ndarray:
    """Pose from a Pinocchio ``SE3``."""
    return from_rt(quat_from_matrix(M.rotation), M.translation)


def to_se3(x: np.ndarray):
    """Pinocchio ``SE3`` of a unit dual quaternion."""
    import pinocchio as pin

    return pin.SE3(quat_to_matrix(x[:4]), translation(x))


def qlog(r: np.ndarray) -> np.ndarray:
    """Log of a unit quaternion: the pure quaternion ``½ φ n`` (no NaN at φ = 0)."""
    v = r[1:]
    s = float(np.linalg.norm(v))
    half_angle = np.arctan2(s, r[0])
    if s > 1e-12:
        k = half_angle / s
    elif r[0] > 0:
        k = 1.0 / r[0]  # limit of atan2(s, w)/s at s → 0 (first-order exact)
    else:
        return np.array([0.0, np.pi, 0.0, 0.0])  # r = −1: angle 2π about an arbitrary axis
    return np.concatenate([[0.0], k * v])


def qexp(v: np.ndarray) -> np.ndarray:
    """Exp of a pure quaternion ``v = ½ φ n``: ``cos|v| + sin|v| v/|v|`` (no NaN at 0)."""
    a = float(np.linalg.norm(v[1:]))
    sinc = np.sin(a) / a if a > 1e-8 else 1.0 - a * a / 6.0
    return np.concatenate([[np.cos(a)], sinc * v[1:]])


def log(x: np.ndarray) -> np.ndarray:
    """Decoupled log of a unit dual quaternion: ``½ φ n + ε ½ p`` (both parts pure)."""
    y = np.concatenate([qlog(x[:4]), 0.5 * translation_quat(x)])
    y[4] = 0.0  # the translation is pure; drop round-off
    return y


def exp(y: np.ndarray) -> np.ndarray:
    """Inverse of :func:`log`: ``exp(½ φ n + ε ½ p) = r + ε ½ p r``."""
    r = qexp(y[:4])
    return np.concatenate([r, qmul(y[4:], r)])


def pow(x: np.ndarray, a: float) -> np.ndarray:  # noqa: A001 - the algebra's name
    """``x^a = exp(a log x)``: angle ``aφ``, translation ``a p`` (decoupled).

    Decoupled means ``(x^½)² ≠ x`` in general: the rotations compose (``P(x^½)² = P(x)``) but
    the translations add in the parent frame (``½p + ½p = p``), not through the rotation.
    """
    return exp(a * log(x))


def sqrt_rotation(r: np.ndarray) -> np.ndarray:
    """``r^½`` with non-negative real part, closed form ``(1 + r)/‖1 + r‖`` (fails only at r = −1)."""
    s = r.copy()
    s[0] += 1.0
    n = float(np.linalg.norm(s))
    if n < 1e-12:
        raise ValueError("square root of the quaternion -1 is not unique")
    return s / n
