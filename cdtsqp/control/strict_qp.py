"""The strict QP's two levels on the box in one compiled call (cdtsqp/control/qp.py).

Level ℓ's QP is ``min ½‖A_ℓ q̇ − b_ℓ‖² + ½ q̇ᵀD q̇`` (level 1 on ``q̇ = q̇₀ + Z y``); H is positive
definite, so when the unconstrained optimum of each level lies inside the box (by
SHORTCUT_MARGIN) it is that level's solution (the argument of cdtsqp/control/optimum.py, level
by level). :func:`cdtsqp.control.strict_kernel.strict_qp` computes both in one compiled call: the
warm SVD of A₀, Z, ``A₁ Z``, its SVD, both optima; a level whose optimum leaves the box is
solved there by the active set (cdtsqp/control/active_set.py), when the configured solver is an
active-set one (daqp, quadprog: their answer, to round-off). An iterative solver the user chose
(osqp, proxqp, ...) still solves those levels. One soft level on the box is the same QP as
strict level 0 alone (:func:`box_level`). Tested against the solver path to the solver's
tolerance (tests/test_strict_kernel.py, tests/test_qp_shortcut.py).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from cdtsqp.control.base import Command
from cdtsqp.control.carried import carried_state
from cdtsqp.control.inversions import Dls, Sri, intrinsic_index
from cdtsqp.control.optimum import (
    BOUND_TOL,
    EPS_NULL,
    EPS_REG,
    SHORTCUT_MARGIN,
    STRICT_SLACK,
)
from cdtsqp.control.solvers import EXACT
from cdtsqp.control.strict_kernel import DONE, LEVEL0, NONE, NONFINITE1, QP_DLS, QP_SRI, strict_qp, strict_qp_stacked
from cdtsqp.tasks.terms import MergedTerms, StackedTerms


def damping_code(method: Dls | Sri | None) -> tuple[int, float, float, float, float]:
    """``(kind, λ_DLS, λ_Max, μ, β)`` of the QP's damping for :func:`strict_qp`."""
    if isinstance(method, Dls):
        return QP_DLS, method.lam, 0.0, 0.0, 0.0
    if isinstance(method, Sri):
        return QP_SRI, 0.0, method.lambda_max, method.mu, method.beta
    return NONE, 0.0, 0.0, 0.0, 0.0


def compiled_levels(ctrl: Any) -> bool:
    """Whether ``ctrl`` (a QpController) solves levels with active bounds by the compiled active set:
    shortcut on, not the reference, and an active-set solver configured (its answer, to round-off)."""
    return ctrl.config.shortcut and not ctrl.reference and ctrl.config.solver in EXACT


def _damping(ctrl: Any) -> tuple[tuple[int, float, float, float, float], np.ndarray]:
    """:func:`damping_code` of ``ctrl.method`` and strict_qp_stacked's ``par`` from it, cached on
    ``ctrl`` while its method is the same object."""
    cached = getattr(ctrl, "_strict_damping", None)
    if cached is None or cached[0] is not ctrl.method:
        code = damping_code(ctrl.method)
        par = np.array([*code[1:], EPS_REG, EPS_NULL, SHORTCUT_MARGIN, STRICT_SLACK, BOUND_TOL])
        cached = ctrl._strict_damping = (ctrl.method, code, par)
    return cached[1], cached[2]


def _carried(ctrl: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Level 1's carried singular directions (cdtsqp/control/carried.py), kept on ``ctrl`` with its
    warm SVD of level 0: ``reset()`` (a new WarmSvd) forgets them as it forgets that one."""
    c = getattr(ctrl, "_strict_carried", None)
    if c is None or c[0] is not ctrl._svd or c[1].shape[1] != n:
        c = ctrl._strict_carried = (ctrl._svd, *carried_state(n))
    return c[1], c[2]


def _scale_array(ctrl: Any, scale: list | None, K: int) -> np.ndarray:
    """``scale`` (None: all 1) in an array kept on ``ctrl`` (for :func:`strict_qp_stacked`)."""
    a = getattr(ctrl, "_strict_scale", None)
    if a is None or a.shape[0] != K:
        a = ctrl._strict_scale = np.ones(K)
    if scale is None:
        a.fill(1.0)
    else:
        for k in range(K):
            a[k] = scale[k]
    return a


def _solve(ctrl: Any, A0, b0, dof0: int, A1, b1, dof1: int, lb, ub, bounds: bool,
           stacked: tuple[StackedTerms, list | None] | None = None):
    """:func:`strict_qp` on the controller's warm SVD of A0: ``(code, q̇, Z, σ_min, λ, d₀, command)``,
    the command (the kernel's time as solve_us when the active set ran) when code is DONE; the
    warm SVD takes the new V unless the kernel declined. ``stacked = (level 1, its χ scales)``:
    level 1 scaled inside the kernel (:func:`strict_qp_stacked`) instead of ``(A1, b1, dof1)``."""
    m, n = A0.shape
    d0 = intrinsic_index(dof0, m, n)
    svd = ctrl._svd
    A0, Vt = svd.seed(A0)
    (kind, lam, lam_max, mu, beta), par = _damping(ctrl)
    W1, n1 = _carried(ctrl, n)
    t0 = time.perf_counter_ns()
    if stacked is None:
        q, code, sigma, lam, iters = strict_qp(
            A0, b0, d0, Vt, svd.reorth, W1, n1, A1, b1, int(dof1), lb, ub, kind, lam, lam_max, mu, beta, EPS_REG,
            EPS_NULL, SHORTCUT_MARGIN, STRICT_SLACK, BOUND_TOL, bounds)
    else:
        lv1 = stacked[0]
        q, code, sigma, lam, iters = strict_qp_stacked(
            A0, b0, d0, Vt, svd.reorth, W1, n1, lv1.e, lv1.N, lv1.bounds, lv1.meta,
            _scale_array(ctrl, stacked[1], len(lv1)), lb, ub, kind, par, bounds)
        if code == NONFINITE1:
            svd.withdraw()  # nothing was solved: as when level 1 is found non-finite before the kernel
    solve_us = (time.perf_counter_ns() - t0) * 1e-3 if iters else 0.0  # (the active set is the solver here)
    if code != DONE and code != LEVEL0:
        return code, None, None, 0.0, 0.0, d0, None
    svd.accept(Vt)
    sigma, lam = float(sigma), float(lam)
    if code == LEVEL0:  # (Vt: the kernel wrote level 0's new V into it; Z an array of its own)
        return code, q, Vt[d0:].copy().T, sigma, lam, d0, None
    ctrl.active_set_ticks += iters > 0
    return code, q, None, sigma, lam, d0, Command(q, sigma, lam, "ok", False, solve_us, int(iters))


def box_level(ctrl: Any, A: np.ndarray, b: np.ndarray, dof: int, lb: np.ndarray, ub: np.ndarray) -> Command | None:
    """One soft level on the box (no general rows) by :func:`strict_qp` as a level 0 alone: the
    command, or None when the kernel declines (the solver path then runs)."""
    n = A.shape[1]
    return _solve(ctrl, A, b, dof, np.zeros((0, n)), np.zeros(0), 0, lb, ub, True)[-1]


def strict_shortcut(ctrl: Any, levels: list, chi: float, lb: np.ndarray, ub: np.ndarray
                    ) -> tuple[Command | tuple | None, list]:
    """``(result, filled)``. result: the strict command of two levels (bounds active or not, with
    an active-set solver configured); when level 1 is left to the solver, level 0's
    ``(q̇₀, Z, σ_min, λ, d₀)`` for the solver path to go on from; else None (the solver path runs
    from level 0). filled: the levels' stacks as filled here (views), so the solver path does not
    fill them again. ``ctrl`` is the
    calling QpController (cdtsqp/control/qp.py, not imported here: it imports this module); its
    stacks and level-0 warm SVD are used as its own path does."""
    lv0, lv1 = levels
    stacked = type(lv1) is StackedTerms and lv1.intact()  # level 1 scaled (and checked) inside the kernel
    if stacked and len(lv0) == 1 and type(lv0[0]) is MergedTerms:  # both levels as the level kernels made them
        t = lv0[0]  # taken as it is, as LevelStack.fill takes it; nothing filled (the solver path fills both)
        filled, A0, b0, dof0 = [], t.N, t.e, t.dof
    else:
        filled = [ctrl._stack(0).fill(lv0, weighted=True)]  # (level 0 has no χ weights: QpController._scales)
        A0, b0, dof0 = filled[0]
    # A non-finite level 0 is not checked here: the kernel's SVD and optimum carry a NaN or ±inf
    # of A0 or b0 into q̇, which it declines (DECLINED), and the solver path reports the terms.
    if stacked:
        code, q, Z, sigma, lam, d0, cmd = _solve(ctrl, A0, b0, dof0, None, None, 0, lb, ub, compiled_levels(ctrl),
                                                 (lv1, ctrl._scales(1, lv1, chi)))
        if code == NONFINITE1:
            return None, filled  # (the solver path fills level 1 and reports it)
    else:
        s1 = ctrl._stack(1)
        filled.append(s1.fill(lv1, weighted=True, scale=ctrl._scales(1, lv1, chi)))
        A1, b1, dof1 = filled[1]
        if dof1 > 0 and not s1.finite():
            return None, filled
        code, q, Z, sigma, lam, d0, cmd = _solve(ctrl, A0, b0, dof0, A1, b1, dof1, lb, ub, compiled_levels(ctrl))
    if code == LEVEL0:
        return (q, Z, sigma, lam, d0), filled
    if cmd is not None and not cmd.iterations:
        ctrl.shortcut_ticks += 1
    return cmd, filled
