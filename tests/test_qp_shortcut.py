"""QP shortcut (QpConfig.shortcut): the unconstrained optimum from the level's SVD, returned
without a solve when it lies inside the box, is the QP's solution: same command as the solver's."""

from __future__ import annotations

import math

import numpy as np
import pytest
from taskgen import make_problem, tight_box

from cdtsqp.control.factory import make_controller

N_CASES = 60


def rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


@pytest.mark.parametrize("n_secondary", [0, 1, 2])
@pytest.mark.parametrize("priority", ["soft", "strict"])
@pytest.mark.parametrize("damping", ["sri", "dls", "none"])
def test_shortcut_equals_the_solver(damping, priority, n_secondary):
    rng = np.random.default_rng(71)
    cfg = {"type": "qp", "damping": damping, "priority": priority, "solver": "quadprog"}
    on, off = make_controller("on", cfg), make_controller("off", {**cfg, "shortcut": False})
    hits = compared = 0
    for i in range(N_CASES):
        near = i % 3 == 0  # a third near a singularity (σ_min < μ: λ_SRI active)
        p = make_problem(rng, n=10 if i % 2 else 14, n_secondary=n_secondary,
                         sigma_min=10 ** rng.uniform(-4, -1) if near else None)
        bounded = i % 4 >= 2  # half of the cases with active bounds
        if bounded:
            box = tight_box(rng, off.compute(p).qdot, share=0.3)
            p = p._replace(lb=box[0], ub=box[1])
        a, b = on.compute(p), off.compute(p)
        # (each controller's SVD is warm-started from its own history: equal to rounding)
        assert math.isclose(a.sigma_min, b.sigma_min, rel_tol=1e-12, abs_tol=1e-15)
        assert math.isclose(a.damping, b.damping, rel_tol=1e-9, abs_tol=1e-15)
        assert np.all(p.lb <= a.qdot) and np.all(a.qdot <= p.ub)
        if a.fallback or b.fallback:  # (a degenerate lower level: not the shortcut's business)
            continue
        compared += 1
        shortcut = a.solve_us == 0.0
        if shortcut:
            assert a.status == "ok" and a.iterations == 0
            hits += 1
        # the solvers are exact to ≈cond(H)·eps (cond up to 1e8): test_qp's tolerance for them
        assert rel(a.qdot, b.qdot) < 1e-7, (i, shortcut, bounded)
    assert compared >= N_CASES * 0.9
    # every unbounded case skips the solve, except: lower strict levels are still solved, and a
    # merged soft stack without damping (H = AᵀA + ε₁I) is left to the solver
    if n_secondary == 0 or (priority == "soft" and damping != "none"):
        assert hits >= N_CASES // 3
    # the bounded cases of one DLS / SRI level, and of two strict levels, were answered by the
    # compiled active set (cdtsqp/control/active_set.py), not by the solver
    if (n_secondary == 0 and damping != "none") or (priority == "strict" and n_secondary > 0):
        assert on.active_set_ticks >= N_CASES // 8, on.active_set_ticks
    else:
        assert on.active_set_ticks == 0


@pytest.mark.parametrize("damping", ["sri", "dls"])
def test_shortcut_on_one_level_is_the_closed_form_law(damping):
    rng = np.random.default_rng(72)
    qp = make_controller("qp", {"type": "qp", "damping": damping})
    cf = make_controller("cf", {"type": "closed_form", "inversion": damping})
    for i in range(N_CASES):
        p = make_problem(rng, n=10 if i % 2 else 14, sigma_min=10 ** rng.uniform(-4, -1) if i % 3 == 0 else None)
        a, b = qp.compute(p), cf.compute(p)
        assert a.solve_us == 0.0 and not a.fallback
        assert rel(a.qdot, b.qdot) < 1e-7  # (the QP also uses the structural triplets: ≈1e-9)
