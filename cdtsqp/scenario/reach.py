"""Can a scenario's main targets be met within the joint limits, and how far from singular?

A bounded inverse kinematics (scipy's trust-region least squares, box = the joint limits) on the
priority-1 tasks' errors, each scaled by its tolerance, from the start Θ and a few seeded random
starts. It gives what a spec records in ``reach:`` (:class:`cdtsqp.scenario.spec.ReachSpec`):
the residual ``max_k ‖e_k‖/tol_k`` (≤ 1: reachable), the intrinsic σ_min of the main task matrix
at the solution (docs/design.md §4) and its smallest distance to a joint limit. Among reachable
solutions the one farthest from singular is reported; if none is reachable, the smallest residual.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from cdtsqp.cdts.space import cdts
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.scenario.scenario import Scenario

STARTS = 8  # random starts besides Θ(0)  [1]
SEED = 0  # seed of the random starts (the check is deterministic)


class Reach(NamedTuple):
    residual: float  # max_k ‖e_k‖ / tol_k at the best solution  [1]
    sigma_min: float  # intrinsic σ_min of the stacked main task matrix there  [unit of N]
    limit_margin: float  # min over joints of the distance to a limit  [rad]
    theta: np.ndarray  # the solution Θ  [rad]

    @property
    def reachable(self) -> bool:
        return self.residual <= 1.0

    def as_spec(self) -> dict[str, float | bool]:
        """The ``reach:`` mapping a spec records (rounded to 3 significant digits)."""
        return {"residual": float(f"{self.residual:.3g}"), "sigma_min": float(f"{self.sigma_min:.3g}"),
                "limit_margin": float(f"{self.limit_margin:.3g}"), "reachable": self.reachable}


def _main_terms(s: Scenario, theta: np.ndarray):
    c = cdts(arm_poses(s.robot, theta))
    return [t.terms(c, theta) for t in s.tasks if t.priority == 1 and not getattr(t, "derived", False)]


def main_sigma_min(s: Scenario, theta: np.ndarray) -> float:
    """Intrinsic σ_min of the stacked priority-1 task matrix at Θ  [unit of N]."""
    terms = _main_terms(s, theta)
    N = np.vstack([t.N for t in terms])
    dof = min(sum(t.dof for t in terms), s.robot.n)
    return float(np.linalg.svd(N, compute_uv=False)[dof - 1])


def check_reach(s: Scenario, starts: int = STARTS, seed: int = SEED) -> Reach:
    """The bounded IK of the main tasks (see the module docstring)."""
    from scipy.optimize import least_squares

    r = s.robot
    tol = [t.tolerance for t in s.tasks if t.priority == 1 and not getattr(t, "derived", False)]
    scale = [1.0 / x if np.isfinite(x) else 1.0 for x in tol]

    def fun(th):
        return np.concatenate([t.e * k for t, k in zip(_main_terms(s, th), scale)])

    def jac(th):  # ė = −N q̇  ⇒  ∂e/∂Θ = −N (exact, docs/design.md §4)
        return np.vstack([-t.N * k for t, k in zip(_main_terms(s, th), scale)])

    lo, hi = r.q_min, r.q_max
    rng = np.random.default_rng(seed)
    x0s = [np.clip(s.theta0, lo, hi)] + [rng.uniform(lo, hi) for _ in range(starts)]
    found = []
    for x0 in x0s:
        sol = least_squares(fun, x0, jac=jac, bounds=(lo, hi), xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200)
        res = max(float(np.linalg.norm(t.e)) * k for t, k in zip(_main_terms(s, sol.x), scale))
        found.append((res, main_sigma_min(s, sol.x), sol.x))
    ok = [f for f in found if f[0] <= 1.0]
    # reachable: the solution farthest from singular; otherwise the smallest residual
    res, sig, th = max(ok, key=lambda f: f[1]) if ok else min(found, key=lambda f: f[0])
    margin = float(np.min(np.minimum(th - lo, hi - th)))
    return Reach(res, sig, margin, th)
