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


_new = tuple.__new__  # (Command built without the NamedTuple's Python-level __new__: the same object)


def damping_code(method: Dls | Sri | None) -> tuple[int, float, float, float, float]:
    """``(kind, λ_DLS, λ_Max, μ, β)`` of the QP's damping for :func:`strict_qp`."""
    if isinstance(method, Dls):
        return QP_DLS, method.lam, 0.0, 0.0, 0.0
    if isinstance(method, Sri):
        return QP_SRI, 0.0, method.lambda_max, method.mu, method.beta
    return NONE, 0.0, 0.0, 0.0, 0.0


def _exact(config: Any) -> bool:
    """Shortcut on and an active-set solver configured (its answer, to round-off)."""
    return bool(config.shortcut and config.solver in EXACT)


def compiled_levels(ctrl: Any) -> bool:
    """Whether ``ctrl`` (a QpController) solves levels with active bounds by the compiled active set:
    :func:`_exact` of its config, and not the reference."""
    return _exact(ctrl.config) and not ctrl.reference


class _State:
    """What one QpController's compiled calls reuse from tick to tick, kept on it (``_strict_state``)
    while its config, method and warm SVD of level 0 are the same objects (``reset()`` makes a
    new WarmSvd: the carried level-1 directions are forgotten with it). ``code``:
    :func:`damping_code`; ``par``: strict_qp_stacked's; ``W1, n1``: level 1's carried directions
    (cdtsqp/control/carried.py); ``exact``: shortcut on and an active-set solver configured."""

    __slots__ = ("config", "method", "svd", "code", "par", "W1", "n1", "scale", "exact")

    def __init__(self, ctrl: Any, n: int):
        self.config, self.method, self.svd = ctrl.config, ctrl.method, ctrl._svd
        self.code = damping_code(ctrl.method)
        self.par = np.array([*self.code[1:], EPS_REG, EPS_NULL, SHORTCUT_MARGIN, STRICT_SLACK, BOUND_TOL])
        self.W1, self.n1 = carried_state(n)
        self.scale = np.ones(0)
        self.exact = _exact(ctrl.config)

    def scales(self, scale: list | None, K: int) -> np.ndarray:
        """``scale`` (None: all 1) in the array kept here (for :func:`strict_qp_stacked`)."""
        a = self.scale
        if a.shape[0] != K:
            a = self.scale = np.ones(K)
        if scale is None:
            a.fill(1.0)
        else:
            for k in range(K):
                a[k] = scale[k]
        return a


def _state(ctrl: Any, n: int) -> _State:
    s = getattr(ctrl, "_strict_state", None)
    if s is None or s.svd is not ctrl._svd or s.method is not ctrl.method or s.config is not ctrl.config \
            or s.W1.shape[1] != n:
        s = ctrl._strict_state = _State(ctrl, n)
    return s


def _solve(ctrl: Any, A0, b0, dof0: int, A1, b1, dof1: int, lb, ub, bounds: bool | None,
           stacked: tuple[StackedTerms, list | None] | None = None):
    """:func:`strict_qp` on the controller's warm SVD of A0: ``(code, q̇, Z, σ_min, λ, d₀, command)``,
    the command (the kernel's time as solve_us when the active set ran) when code is DONE; the
    warm SVD takes the new V unless the kernel declined. ``stacked = (level 1, its χ scales)``:
    level 1 scaled inside the kernel (:func:`strict_qp_stacked`) instead of ``(A1, b1, dof1)``.
    ``bounds`` None: :func:`compiled_levels`."""
    m, n = A0.shape
    d0 = intrinsic_index(dof0, m, n)
    st = _state(ctrl, n)
    if bounds is None:
        bounds = st.exact and not ctrl.reference
    svd = st.svd
    A0, Vt = svd.seed(A0)
    kind, lam, lam_max, mu, beta = st.code
    t0 = time.perf_counter_ns()
    if stacked is None:
        q, code, sigma, lam, iters = strict_qp(
            A0, b0, d0, Vt, svd.reorth, st.W1, st.n1, A1, b1, int(dof1), lb, ub, kind, lam, lam_max, mu, beta,
            EPS_REG, EPS_NULL, SHORTCUT_MARGIN, STRICT_SLACK, BOUND_TOL, bounds)
    else:
        lv1, scale = stacked
        q, code, sigma, lam, iters = strict_qp_stacked(
            A0, b0, d0, Vt, svd.reorth, st.W1, st.n1, lv1.e, lv1.N, lv1.bounds, lv1.meta, st.scales(scale, len(lv1)),
            lb, ub, kind, st.par, bounds)
        if code == NONFINITE1:
            svd.withdraw()  # nothing was solved: as when level 1 is found non-finite before the kernel
    solve_us = (time.perf_counter_ns() - t0) * 1e-3 if iters else 0.0  # (the active set is the solver here)
    if code != DONE and code != LEVEL0:
        return code, None, None, 0.0, 0.0, d0, None
    svd.accept(Vt)
    # (σ, λ and iterations come out of the kernel as Python float, float and int)
    if code == LEVEL0:  # (Vt: the kernel wrote level 0's new V into it; Z an array of its own)
        return code, q, Vt[d0:].copy().T, sigma, lam, d0, None
    if iters:
        ctrl.active_set_ticks += 1
    return code, q, None, sigma, lam, d0, _new(Command, (q, sigma, lam, "ok", False, solve_us, iters))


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
        code, q, Z, sigma, lam, d0, cmd = _solve(ctrl, A0, b0, dof0, None, None, 0, lb, ub, None,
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
