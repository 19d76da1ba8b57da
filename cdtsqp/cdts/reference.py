"""The CDTS of one tick in plain numpy: the oracle beside the compiled tick (cdtsqp/cdts/kernel.py).

Written for reading, from the operators of :mod:`cdtsqp.dq` (no tables, no numba, no layout), after
paper eqs. (2)–(6) and docs/design.md §3:

- eq. (2) ``x_r = x2* x1``, on the branch with ``vec(x_r)·ref ≥ 0`` (or ``P(x_r)₀ ≥ 0``);
- eq. (5) ``J_r = H⁺₈(x2*) J1 + H⁻₈(x1) C8 J2``;
- eq. (3) ``x_a = x2 x_r/2`` with ``x_r/2 = exp(½ log x_r)`` (DQ Robotics' decoupled log: half the
  angle, half the translation), i.e. ``x_r/2 = s + ε ¼ p_r s`` with ``s = P(x_r)^½``;
- the exact ``J_a``: ``s s = r`` gives ``(H⁺₄(s) + H⁻₄(s)) ṡ = ṙ`` (eq. (6) as printed uses
  ``ṡ = ½ ṙ s*``, true only when ``ṙ`` commutes with ``s``: :func:`paper_absolute_jacobian`);
- Lemmas 2 and 5: ``p = 2 D P*`` and ``J_p = 2 H⁻₄(P*) J_D + 2 H⁺₄(D) C4 J_P`` of x_r and x_a.
"""

from __future__ import annotations

import numpy as np

from cdtsqp import dq


def translation(x: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lemmas 2, 5: ``p = 2 D(x) P(x)*`` (4,) [m] and ``J_p = 2 H⁻₄(P*) J_D + 2 H⁺₄(D) C4 J_P`` (4×n)."""
    P, D = dq.P(x), dq.D(x)
    p = 2.0 * dq.qmul(D, dq.qconj(P))
    J_p = 2.0 * dq.hminus4(dq.qconj(P)) @ J[4:] + 2.0 * dq.hplus4(D) @ dq.C4 @ J[:4]
    return p, J_p


def relative(x1, x2, J1, J2, x_r_ref=None) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (2), (5): ``(x_r, J_r)`` on the branch of ``x_r_ref`` (or with ``P(x_r)₀ ≥ 0``)."""
    x_r = dq.mul(dq.conj(x2), x1)
    J_r = dq.hplus8(dq.conj(x2)) @ J1 + dq.hminus8(x1) @ dq.C8 @ J2
    if (x_r @ x_r_ref if x_r_ref is not None else x_r[0]) < 0.0:  # the same pose, the other branch
        x_r, J_r = -x_r, -J_r
    return x_r, J_r


def cdts_reference(x1, x2, J1, J2, x_r_ref=None) -> dict[str, np.ndarray]:
    """Every quantity of the tick, by name: the arm poses ``x1, x2, J1, J2``; ``x_r, J_r``; and, unless
    ``P(x_r) = −1`` (x_r/2 is not unique), ``s = P(x_r)^½`` and ``J_s``, ``K = (H⁺₄(s) + H⁻₄(s))⁻¹``
    (``J_s = K J_P(x_r)``), ``p_r, J_pr``, ``x_r_half, J_r_half`` (x_r/2), ``x_a, J_a``, ``p_a, J_pa``."""
    x_r, J_r = relative(x1, x2, J1, J2, x_r_ref)
    out = {"x1": x1, "x2": x2, "J1": J1, "J2": J2, "x_r": x_r, "J_r": J_r}
    if np.linalg.norm(dq.P(x_r) + dq.IDENTITY[:4]) < 1e-12:
        return out
    p_r, J_pr = translation(x_r, J_r)
    x_h = dq.exp(0.5 * dq.log(x_r))  # x_r/2 = s + ε ½ (½ p_r) s
    s = dq.P(x_h)
    K = np.linalg.inv(dq.hplus4(s) + dq.hminus4(s))  # s ṡ + ṡ s = ṙ
    J_s = K @ J_r[:4]
    J_h = np.vstack([J_s, 0.25 * (dq.hminus4(s) @ J_pr + dq.hplus4(p_r) @ J_s)])  # d(¼ p_r s)
    x_a = dq.mul(x2, x_h)  # eq. (3)
    J_a = dq.hplus8(x2) @ J_h + dq.hminus8(x_h) @ J2
    p_a, J_pa = translation(x_a, J_a)
    out.update(s=s, J_s=J_s, K=K, p_r=p_r, J_pr=J_pr, x_r_half=x_h, J_r_half=J_h, x_a=x_a, J_a=J_a,
               p_a=p_a, J_pa=J_pa)
    return out


def paper_absolute_jacobian(c: dict[str, np.ndarray]) -> np.ndarray:
    """Eq. (6) as printed (and DQ Robotics' ``absolute_pose_jacobian``), from :func:`cdts_reference`'s
    output: ``ṡ = ½ ṙ s*``, which is not the derivative of x_a unless ``ṙ`` commutes with ``s``."""
    s, p_r = c["s"], c["p_r"]
    J_s = 0.5 * dq.hminus4(dq.qconj(s)) @ c["J_r"][:4]
    J_h = np.vstack([J_s, 0.25 * (dq.hminus4(s) @ c["J_pr"] + dq.hplus4(p_r) @ J_s)])
    return dq.hplus8(c["x2"]) @ J_h + dq.hminus8(c["x_r_half"]) @ c["J2"]
