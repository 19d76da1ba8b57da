"""The cooperative dual task-space (paper §II-B, docs/design.md §3): x_r, x_a and their exact Jacobians.

``x_r = x2* x1`` (eq. 2) and ``x_a = x2 x_r/2`` (eq. 3), where ``x_r/2 = s + ε ¼ p_r s`` with
``s = P(x_r)^½`` (half the angle, half the translation). ``J_r`` is eq. (5). ``J_a`` is **exact**:
the paper's eq. (6) (and DQ Robotics) uses ``ṡ = ½ ṙ s*``, true only when ``ṙ`` commutes with
``s``; here ``s s = r`` gives ``(H⁺₄(s) + H⁻₄(s)) ṡ = ṙ``, solved in closed form.

Every operator (``H⁺₈(x2*)``, ``H⁻₈(x1) C8``, …) comes out of a table built once from its
definition here (:func:`cdtsqp.dq.linear_table`), and a tick is one numba-compiled call
(:func:`_tick_into`: four table lookups and eight 8×8 products); :meth:`CdtsTracker.track` runs it
in the same compiled call as the DQ kinematics. The tick's arrays ``(v, Js)`` are laid out by one
table, :data:`TICK`. :mod:`cdtsqp.cdts.reference` is the same tick in plain numpy (the oracle).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cdtsqp import dq
from cdtsqp.jit import njit
from cdtsqp.robot.kinematics import dq_poses_into


# ---------------------------------------------------------------- the layout of a tick
class Slot(NamedTuple):
    """Where one quantity of a tick is: its value at ``v[at:at + size]`` and, if ``js`` is not None,
    its Jacobian at ``Js[js, row:row + size]``."""

    at: int
    size: int
    js: int | None
    row: int

    @property
    def values(self) -> slice:
        return slice(self.at, self.at + self.size)

    @property
    def rows(self) -> slice:
        return slice(self.row, self.row + self.size)


def _layout(fields: tuple[tuple[str, int, int | None, int], ...]) -> dict[str, Slot]:
    """The slots of ``(name, size, Js slot, first row)`` placed one after the other in ``v``."""
    out, at = {}, 0
    for name, size, js, row in fields:
        out[name] = Slot(at, size, js, row)
        at += size
    return out


# THE layout of the tick arrays (v, Js) of _tick_into, written only here: v holds the quantities in
# this order; Js[js] (8×n each) their Jacobians. J_s and J_pr share a slot (B J_r is [J_s; J_pr]);
# J_pa takes the top rows of its slot. "zero" is the padding the operator tables read, "one" the 1
# of A's identity block, "m" the upper triangle of (I − v vᵀ)/s₀ (twice K's lower-right block).
TICK: dict[str, Slot] = _layout((
    # name       size  Js   row
    ("x1",        8,   5,   0),  # end-effector poses and their Jacobians (kinematics)
    ("x2",        8,   6,   0),
    ("zero",      1,   None, 0),
    ("x_r",       8,   0,   0),  # eq. (2); J_r eq. (5)
    ("s",         4,   1,   0),  # s = P(x_r)^½; J_s = K J_P(x_r)
    ("m",         6,   None, 0),
    ("p_r",       4,   1,   4),  # Lemma 2
    ("one",       1,   None, 0),
    ("x_r_half",  8,   2,   0),  # x_r/2 = s + ε ¼ p_r s, its exact Jacobian
    ("x_a",       8,   3,   0),  # eq. (3); the exact J_a
    ("p_a",       4,   4,   0),  # Lemma 5
))
V_SIZE = sum(f.size for f in TICK.values())  # len(v)
JS_SLOTS = 1 + max(f.js for f in TICK.values() if f.js is not None)  # len(Js)
assert TICK["p_r"].js == TICK["s"].js and TICK["p_r"].row == TICK["s"].size  # [J_s; J_pr] = B J_r
assert TICK["x2"].at == TICK["x1"].at + 8 and TICK["x2"].js == TICK["x1"].js + 1  # as X, J of dq_poses_into

# Where each primitive's quantity lives in the tick arrays ``(v, Js)``: name -> (offset in v, slot in
# Js, first row of its Jacobian in that slot); 8 rows for poses, 4 for translations (an orientation
# reads the first 4 rows of its pose). cdtsqp/tasks/kernel.py reads them.
TICK_LAYOUT: dict[str, tuple[int, int, int]] = {k: (TICK[k].at, TICK[k].js, TICK[k].row)
                                                for k in ("x_r", "p_r", "x_a", "p_a", "x1", "x2")}

# the same offsets as compile-time constants of the kernels
_X1, _X2, _XR, _S, _M, _PR, _ONE, _XH, _XA, _PA = (
    TICK[k].at for k in ("x1", "x2", "x_r", "s", "m", "p_r", "one", "x_r_half", "x_a", "p_a"))
_JR, _JSPR, _JH, _JA, _JPA, _J1, _J2 = (
    TICK[k].js for k in ("x_r", "s", "x_r_half", "x_a", "p_a", "x1", "x2"))


def _gather(names: tuple[str, ...]) -> np.ndarray:
    """The offsets in v of the named quantities, one after the other, then that of the padding 0."""
    return np.array([i for k in names for i in range(TICK[k].at, TICK[k].at + TICK[k].size)] + [TICK["zero"].at])


# ---------------------------------------------------------------- operator tables
def _relative_operators(z: np.ndarray) -> np.ndarray:
    """``[H⁺₈(x2*), H⁻₈(x1) C8]`` of ``z = [x1; x2]``: ``J_r = H⁺₈(x2*) J1 + H⁻₈(x1) C8 J2`` (eq. 5)."""
    x1, x2 = z[:8], z[8:16]
    return np.stack([dq.hplus8(dq.conj(x2)), dq.hminus8(x1) @ dq.C8])


_Z = ("x1", "x2")  # the argument of _relative_operators
_U = ("s", "m", "x_r", "p_r", "one", "x2", "x_r_half")  # the argument of _absolute_operators


def _absolute_operators(u: np.ndarray) -> np.ndarray:
    """``[B, A, H⁺₈(x2), H⁻₈(x_r/2)]`` from ``u``, the quantities ``_U`` of the tick one after the other.

    ``[J_s; J_pr] = B J_r`` with ``B = [[K, 0], T(x_r)]``, ``K = (H⁺₄(s) + H⁻₄(s))⁻¹`` and ``T``
    Lemma 2's map; ``J_{x_r/2} = A [J_s; J_pr]`` with ``A = [[I, 0], [¼ H⁺₄(p_r), ¼ H⁻₄(s)]]``
    (the derivative of ``¼ p_r s``); then ``J_a = H⁺₈(x2) J_{x_r/2} + H⁻₈(x_r/2) J2``.
    """
    s, m, x_r, p_r, one, x2, x_h = np.split(u, np.cumsum([TICK[k].size for k in _U])[:-1])
    one = one[0]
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


_REL = dq.linear_table(_relative_operators, sum(TICK[k].size for k in _Z))
_TRA = dq.linear_table(_translation_operator, 8)
_ABS = dq.linear_table(_absolute_operators, sum(TICK[k].size for k in _U))


def _translation(x: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``p = 2 D P*`` (4,) [m] and its Jacobian ``T(x) J`` (4×n), given the pose Jacobian ``J`` (8×n).

    ``p = T(x)[:, :4] vec(P)``, since ``2 H⁺₄(D) C4 vec(P) = 2 vec(D P*)``: one table lookup for both.
    """
    T = dq.padded(x, 8)[_TRA.idx] * _TRA.coef
    return T[:, :4].dot(x[:4]), T.dot(J)


_QMUL = dq.linear_table(dq.hplus4, 4)  # a ↦ H⁺₄(a): vec(a b) = H⁺₄(a) vec(b)

# The tables index their argument; these maps into v (_gather) let one fancy index into v give
# H⁺₈(x2*), H⁻₈(x1) C8 (from _Z) and B, A, H⁺₈(x2), H⁻₈(x_r/2) (from _U).
_REL_IDX, _REL_COEF = _gather(_Z)[_REL.idx].ravel(), _REL.coef.ravel()
_ABS_IDX, _ABS_COEF = _gather(_U)[_ABS.idx].ravel(), _ABS.coef.ravel()
_TRA_IDX, _TRA_COEF = _TRA.idx.ravel(), _TRA.coef.ravel()
_QMUL_IDX, _QMUL_COEF = _QMUL.idx.ravel(), _QMUL.coef.ravel()


@njit(cache=True, nogil=True)
def _lookup(z: np.ndarray, idx: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """``z[idx] * coef`` (flat): the entries of a tabulated operator (see dq.linear_table)."""
    out = np.empty(idx.size)
    for i in range(idx.size):
        out[i] = z[idx[i]] * coef[i]
    return out


@njit(cache=True, nogil=True)
def _mm_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """``out += A B`` by plain loops (cheaper than a BLAS call at these sizes)."""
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
    """The CDTS of one tick into ``v`` (V_SIZE,) and ``Js`` (≥ 5, 8, n), both zero on entry, laid out
    by :data:`TICK`: ``Js[:5] = [J_r, [J_s; J_pr], J_{x_r/2}, J_a, [J_pa; 0]]``. Returns False, with
    only ``x_r`` and ``J_r`` set, when ``P(x_r) = −1`` (x_r/2 is not unique).

    ``x_r = x2* x1`` is kept on the branch with ``vec(x_r)·ref ≥ 0`` (or ``P(x_r)₀ ≥ 0``).
    """
    v[_X1:_X1 + 8] = x1
    v[_X2:_X2 + 8] = x2
    H = _lookup(v, _REL_IDX, _REL_COEF).reshape(2, 8, 8)  # H⁺₈(x2*), H⁻₈(x1) C8
    x_r = _mv(H[0], x1)  # eq. (2)
    flip = (np.dot(x_r, ref) if has_ref else x_r[0]) < 0.0
    if flip:  # the other branch: −x_r, −J_r
        x_r = -x_r
        H = -H
    v[_XR:_XR + 8] = x_r
    J_r = Js[_JR]
    _mm_into(H[0], J1, J_r)
    _mm_into(H[1], J2, J_r)  # eq. (5)
    # s = (1 + r)/‖1 + r‖ = r^½ (r = P(x_r)), and x_r/2 = s + ε ¼ p_r s
    s0 = x_r[0] + 1.0
    norm = np.sqrt(s0 * s0 + x_r[1] * x_r[1] + x_r[2] * x_r[2] + x_r[3] * x_r[3])
    if norm < 1e-12 or abs(s0) < 1e-300:  # s₀ = 0 (x_r on the branch P(x_r)₀ = −1): w would divide by 0
        return False
    w, a, b, c = s0 / norm, x_r[1] / norm, x_r[2] / norm, x_r[3] / norm
    v[_S:_S + 4] = (w, a, b, c)
    v[_M:_M + 6] = ((1.0 - a * a) / w, -(a * b) / w, -(a * c) / w, (1.0 - b * b) / w,
                    -(b * c) / w, (1.0 - c * c) / w)  # the upper triangle of (I − v vᵀ)/s₀
    T = _lookup(np.append(x_r, 0.0), _TRA_IDX, _TRA_COEF).reshape(4, 8)  # T(x_r) of Lemma 2
    p_r = _mv(T[:, :4], x_r[:4])  # Lemma 2: p_r = 2 D P*
    v[_PR:_PR + 4] = p_r
    v[_ONE] = 1.0
    d = _mv(_lookup(np.append(p_r, 0.0), _QMUL_IDX, _QMUL_COEF).reshape(4, 4), v[_S:_S + 4])  # p_r s
    v[_XH:_XH + 4] = v[_S:_S + 4]
    v[_XH + 4:_XH + 8] = 0.25 * d
    O = _lookup(v, _ABS_IDX, _ABS_COEF).reshape(4, 8, 8)  # B, A, H⁺₈(x2), H⁻₈(x_r/2)
    _mm_into(O[0], J_r, Js[_JSPR])  # [J_s; J_pr]
    _mm_into(O[1], Js[_JSPR], Js[_JH])  # exact Jacobian of x_r/2
    v[_XA:_XA + 8] = _mv(O[2], v[_XH:_XH + 8])  # eq. (3): x_a = x2 x_r/2
    _mm_into(O[2], Js[_JH], Js[_JA])
    _mm_into(O[3], J2, Js[_JA])  # J_a
    T = _lookup(np.append(v[_XA:_XA + 8], 0.0), _TRA_IDX, _TRA_COEF).reshape(4, 8)  # T(x_a) of Lemma 5
    v[_PA:_PA + 4] = _mv(T[:, :4], v[_XA:_XA + 4])  # p_a = 2 D(x_a) P(x_a)*
    _mm_into(T, Js[_JA], Js[_JPA, :4])  # J_pa
    return True


@njit(cache=True, nogil=True)
def _tick(x1, x2, J1, J2, ref, has_ref):
    """``(ok, v, Js)`` of :func:`_tick_into` for given arm poses, with J1, J2 copied to their slots
    as in :func:`_track` (two arrays out, not nine: numba boxes each array it returns)."""
    v = np.zeros(V_SIZE)
    Js = np.zeros((JS_SLOTS, 8, J1.shape[1]))
    Js[_J1] = J1
    Js[_J2] = J2
    ok = _tick_into(x1, x2, Js[_J1], Js[_J2], ref, has_ref, v, Js)
    return ok, v, Js


@njit(cache=True, nogil=True)
def _track(xq1, xq2, J6_1, J6_2, LT, FA, FB, ref, has_ref):
    """Kinematics and CDTS in one call: ``(ok, v, Js)`` of :func:`_tick_into`, with the arm poses and
    their Jacobians J1, J2 in their slots of :data:`TICK` (kinematics.dq_poses_into on Pinocchio's
    output)."""
    v = np.zeros(V_SIZE)
    Js = np.zeros((JS_SLOTS, 8, J6_1.shape[1]))
    dq_poses_into(xq1, xq2, J6_1, J6_2, LT, FA, FB, v[_X1:_X1 + 16].reshape(2, 8), Js[_J1:_J1 + 2])
    ok = _tick_into(v[_X1:_X1 + 8], v[_X2:_X2 + 8], Js[_J1], Js[_J2], ref, has_ref, v, Js)
    return ok, v, Js
