"""Dual-quaternion algebra on numpy arrays (ours; DESIGN.md §2).

Quaternions are 4-vectors ``[w, x, y, z]``. Dual quaternions ``x = P + ε D`` are 8-vectors
``vec8(x) = [η, μ1, μ2, μ3, η', μ1', μ2', μ3']`` (DQ Robotics' order). A pose is
``x = r + ε ½ p r`` with ``p`` the translation in the parent (world) frame.
Hamilton operators satisfy ``vec(a b) = H⁺(a) vec(b) = H⁻(b) vec(a)``.
``log``/``exp``/``pow`` use DQ Robotics' decoupled definitions:
``log x = ½ φ n + ε ½ p`` (pure primary and dual parts), so ``x^a`` has angle ``aφ`` and
translation ``a p``.
"""

from __future__ import annotations

import numpy as np

C4 = np.diag([1.0, -1.0, -1.0, -1.0])  # vec4(q*) = C4 vec4(q)
C8 = np.diag([1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0])  # vec8(x*) = C8 vec8(x)
IDENTITY = np.array([1.0, 0, 0, 0, 0, 0, 0, 0])
_CONJ4 = np.array([1.0, -1.0, -1.0, -1.0])
_CONJ8 = np.array([1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0])

# ---------------------------------------------------------------- quaternions


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of two quaternions."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array([
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    ])


def qconj(q: np.ndarray) -> np.ndarray:
    """Quaternion conjugate ``q*``."""
    return q * _CONJ4


def hplus4(q: np.ndarray) -> np.ndarray:
    """``H⁺₄(q)``: ``vec4(q b) = H⁺₄(q) vec4(b)``."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def hminus4(q: np.ndarray) -> np.ndarray:
    """``H⁻₄(q)``: ``vec4(a q) = H⁻₄(q) vec4(a)``."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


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
    pa, da, pb, db = a[:4], a[4:], b[:4], b[4:]
    return np.concatenate([qmul(pa, pb), qmul(pa, db) + qmul(da, pb)])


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


def hplus8(x: np.ndarray) -> np.ndarray:
    """``H⁺₈(x) = [[H⁺₄(P), 0], [H⁺₄(D), H⁺₄(P)]]``: ``vec8(x y) = H⁺₈(x) vec8(y)``."""
    out = np.zeros((8, 8))
    hp = hplus4(x[:4])
    out[:4, :4] = hp
    out[4:, 4:] = hp
    out[4:, :4] = hplus4(x[4:])
    return out


def hminus8(x: np.ndarray) -> np.ndarray:
    """``H⁻₈(x) = [[H⁻₄(P), 0], [H⁻₄(D), H⁻₄(P)]]``: ``vec8(y x) = H⁻₈(x) vec8(y)``."""
    out = np.zeros((8, 8))
    hm = hminus4(x[:4])
    out[:4, :4] = hm
    out[4:, 4:] = hm
    out[4:, :4] = hminus4(x[4:])
    return out


def from_rt(r: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Pose ``x = r + ε ½ p r`` from a unit quaternion ``r`` and a translation ``p`` [m] (3,)."""
    r = np.asarray(r, dtype=float)
    return np.concatenate([r, 0.5 * qmul(np.concatenate([[0.0], p]), r)])


def rotation(x: np.ndarray) -> np.ndarray:
    """Rotation quaternion of a pose (its primary part)."""
    return x[:4].copy()


def translation_quat(x: np.ndarray) -> np.ndarray:
    """Translation as a pure quaternion ``p = 2 D P*`` (4,)."""
    return 2.0 * qmul(x[4:], qconj(x[:4]))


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
