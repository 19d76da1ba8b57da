"""The cooperative dual task-space (paper §II-B, docs/design.md §3): x_r, x_a and their exact Jacobians.

``x_r = x2* x1`` (eq. 2) and ``x_a = x2 x_r/2`` (eq. 3), where ``x_r/2 = s + ε ¼ p_r s`` with
``s = P(x_r)^½`` (half the angle, half the translation). ``J_r`` is eq. (5). ``J_a`` is **exact**:
the paper's eq. (6) (and DQ Robotics) uses ``ṡ = ½ ṙ s*``, true only when ``ṙ`` commutes with
``s``; here ``s s = r`` gives ``(H⁺₄(s) + H⁻₄(s)) ṡ = ṙ``, solved in closed form.

Speed: every operator (``H⁺₈(x2*)``, ``H⁻₈(x1) C8``, …) comes out of a table built once from its
definition here (:func:`cdtsqp.dq.linear_table`), and a tick is one numba-compiled call
(:func:`_tick_into`: four table lookups and eight 8×8 products, instead of many small numpy calls);
:meth:`CdtsTracker.track` runs it in the same compiled call as the DQ kinematics.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from cdtsqp import dq
from cdtsqp.robot.kinematics import dq_poses_into

if TYPE_CHECKING:
    pass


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
_TRA = dq.linear_table(_translation_operator, 8)
_ABS = dq.linear_table(_absolute_operators, 39)


def _translation(x: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``p = 2 D P*`` (4,) [m] and its Jacobian ``T(x) J`` (4×n), given the pose Jacobian ``J`` (8×n).

    ``p = T(x)[:, :4] vec(P)``, since ``2 H⁺₄(D) C4 vec(P) = 2 vec(D P*)``: one table lookup for both.
    """
    T = dq.padded(x, 8)[_TRA.idx] * _TRA.coef
    return T[:, :4].dot(x[:4]), T.dot(J)


_QMUL = dq.linear_table(dq.hplus4, 4)  # a ↦ H⁺₄(a): vec(a b) = H⁺₄(a) vec(b)

# The tick's quantities as one array v = [x1, x2, 0, x_r, tail, x_a, p_a] (60,): x1 0–7, x2 8–15, the padding
# 0 at 16, x_r 17–24, s 25–28, (I − v vᵀ)/s₀ 29–34, p_r 35–38, 1 at 39, x_r/2 40–47, x_a 48–55, p_a 56–59. v[:17] is the
# argument of the _REL table; _V_OF_U maps the argument u of _absolute_operators (and its padding)
# into v, so one fancy index gives B, A, H⁺₈(x2), H⁻₈(x_r/2).
_V_OF_U = np.array([25, 26, 27, 28, 29, 30, 31, 32, 33, 34, *range(17, 25), 35, 36, 37, 38, 39,
                    *range(8, 16), *range(40, 48), 16])
_REL_IDX, _REL_COEF = _REL.idx.ravel(), _REL.coef.ravel()
_ABS_IDX, _ABS_COEF = _V_OF_U[_ABS.idx].ravel(), _ABS.coef.ravel()
_TRA_IDX, _TRA_COEF = _TRA.idx.ravel(), _TRA.coef.ravel()
_QMUL_IDX, _QMUL_COEF = _QMUL.idx.ravel(), _QMUL.coef.ravel()

# Where each primitive's quantity lives in the tick arrays ``(v, Js)`` of :func:`_tick_into`:
# name -> (offset in v, slot in Js, first row of its Jacobian in that slot); 8 rows for poses, 4 for
# translations (an orientation reads the first 4 rows of its pose). cdtsqp/tasks/kernel.py reads them.
TICK_LAYOUT: dict[str, tuple[int, int, int]] = {
    "x_r": (17, 0, 0),  # relative pose, J_r (eq. 5)
    "p_r": (35, 1, 4),  # relative translation, J_pr (Lemma 2)
    "x_a": (48, 3, 0),  # absolute pose, exact J_a
    "p_a": (56, 4, 0),  # absolute translation, J_pa (Lemma 5)
}


@njit(cache=True, nogil=True)
def _lookup(z: np.ndarray, idx: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """``z[idx] * coef`` (flat): the entries of a tabulated operator (see dq.linear_table)."""
    out = np.empty(idx.size)
    for i in range(idx.size):
        out[i] = z[idx[i]] * coef[i]
    return out


@njit(cache=True, nogil=True)
def _mm_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out += A B`` by plain loops (BLAS costs more than the ≈600 flops of an 8×8 · 8×n product)."""
    m, k = A.shape
    n = B.shape[1]
    for i in range(m):
        for p in range(k):
            a = A[i, p]
            if a != 0.0:  # the operators are sparse
                for j in range(n):
                    out[i, j] += a * B[p, j]


@njit(cache=True, nogil=True)
def _mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A x`` by plain loops."""
    m, k = A.shape
    out = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for p in range(k):
            acc += A[i, p] * x[p]
        out[i] = acc
    return out


@njit(cache=True, nogil=True)
def _tick_into(x1, x2, J1, J2, ref, has_ref, v, Js):
    """The CDTS of one tick into ``v`` (60,) and ``Js`` (≥ 5, 8, n), both zero on entry: ``v`` laid
    out as above, ``Js[:5] = [J_r, [J_s; J_pr], J_{x_r/2}, J_a, [J_pa; 0]]``. Returns False, with
    only ``x_r`` and ``J_r`` set, when ``P(x_r) = −1`` (x_r/2 is not unique).

    ``x_r = x2* x1`` is kept on the branch with ``vec(x_r)·ref ≥ 0`` (or ``P(x_r)₀ ≥ 0``).
    """
    v[0:8] = x1
    v[8:16] = x2
    H = _lookup(v, _REL_IDX, _REL_COEF).reshape(2, 8, 8)  # H⁺₈(x2*), H⁻₈(x1) C8
    x_r = _mv(H[0], x1)  # eq. (2)
    flip = (np.dot(x_r, ref) if has_ref else x_r[0]) < 0.0
    if flip:  # the other branch: −x_r, −J_r
        x_r = -x_r
        H = -H
    v[17:25] = x_r
    J_r = Js[0]
    _mm_into(H[0], J1, J_r)
    _mm_into(H[1], J2, J_r)  # eq. (5)
    # s = (1 + r)/‖1 + r‖ = r^½ (r = P(x_r)), and x_r/2 = s + ε ¼ p_r s
    s0 = x_r[0] + 1.0
    norm = np.sqrt(s0 * s0 + x_r[1] * x_r[1] + x_r[2] * x_r[2] + x_r[3] * x_r[3])
    if norm < 1e-12:
        return False
    w, a, b, c = s0 / norm, x_r[1] / norm, x_r[2] / norm, x_r[3] / norm
    v[25:29] = (w, a, b, c)
    v[29:35] = ((1.0 - a * a) / w, -(a * b) / w, -(a * c) / w, (1.0 - b * b) / w,
                -(b * c) / w, (1.0 - c * c) / w)  # the upper triangle of (I − v vᵀ)/s₀
    T = _lookup(np.append(x_r, 0.0), _TRA_IDX, _TRA_COEF).reshape(4, 8)  # T(x_r) of Lemma 2
    p_r = _mv(T[:, :4], x_r[:4])  # Lemma 2: p_r = 2 D P*
    v[35:39] = p_r
    v[39] = 1.0
    d = _mv(_lookup(np.append(p_r, 0.0), _QMUL_IDX, _QMUL_COEF).reshape(4, 4), v[25:29])  # p_r s
    v[40:44] = v[25:29]
    v[44:48] = 0.25 * d
    O = _lookup(v, _ABS_IDX, _ABS_COEF).reshape(4, 8, 8)  # B, A, H⁺₈(x2), H⁻₈(x_r/2)
    _mm_into(O[0], J_r, Js[1])  # [J_s; J_pr]
    _mm_into(O[1], Js[1], Js[2])  # exact Jacobian of x_r/2
    v[48:56] = _mv(O[2], v[40:48])  # eq. (3): x_a = x2 x_r/2
    _mm_into(O[2], Js[2], Js[3])
    _mm_into(O[3], J2, Js[3])  # J_a
    T = _lookup(np.append(v[48:56], 0.0), _TRA_IDX, _TRA_COEF).reshape(4, 8)  # T(x_a) of Lemma 5
    v[56:60] = _mv(T[:, :4], v[48:52])  # p_a = 2 D(x_a) P(x_a)*
    _mm_into(T, Js[3], Js[4, :4])  # J_pa
    return True


@njit(cache=True, nogil=True)
def _tick(x1, x2, J1, J2, ref, has_ref):
    """``(ok, v, Js)`` of :func:`_tick_into` for given arm poses, with J1, J2 copied to ``Js[5:7]``
    as in :func:`_track` (two arrays out, not nine: numba boxes each returned array)."""
    v = np.zeros(60)
    Js = np.zeros((7, 8, J1.shape[1]))
    Js[5] = J1
    Js[6] = J2
    ok = _tick_into(x1, x2, Js[5], Js[6], ref, has_ref, v, Js)
    return ok, v, Js


@njit(cache=True, nogil=True)
def _track(xq1, xq2, J6_1, J6_2, LT, FA, FB, ref, has_ref):
    """Kinematics and CDTS in one call: ``(ok, v, Js)`` of :func:`_tick_into` with the arm poses at
    ``v[0:16]`` and their Jacobians J1, J2 at ``Js[5:7]`` (kinematics.dq_poses_into on Pinocchio's
    output)."""
    v = np.zeros(60)
    Js = np.zeros((7, 8, J6_1.shape[1]))
    dq_poses_into(xq1, xq2, J6_1, J6_2, LT, FA, FB, v[0:16].reshape(2, 8), Js[5:7])
    ok = _tick_into(v[0:8], v[8:16], Js[5], Js[6], ref, has_ref, v, Js)
    return ok, v, Js


