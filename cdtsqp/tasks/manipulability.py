"""Manipulability of the main task matrix as a secondary task (paper §III-B)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from cdtsqp.cdts.space import Cdts
from cdtsqp.errors import InputError
from cdtsqp.tasks.base import BuildContext, Task
from cdtsqp.tasks.target import Target
from cdtsqp.tasks.terms import TaskTerms


def intrinsic_volume(N: np.ndarray, dof: int) -> float:
    """``Π_{i≤dof} σ_i(N)``: ``√det(N Nᵀ)`` without the structural zeros (docs/design.md §4)."""
    s = np.linalg.svd(N, compute_uv=False)
    return float(np.prod(s[: min(dof, s.size)]))



class Manipulability(Task):
    """Manipulability ``s = Π_{i≤r} σ_i(N_ref)`` of the main task matrix, driven toward ``target``.

    ``reference(theta)`` returns the stacked main-task matrix at Θ and its intrinsic rank r (it
    re-runs kinematics). The gradient is Jacobi's formula on the intrinsic part,
    ``∂s/∂θ_j = s · tr(N_r⁺ ∂N/∂θ_j)`` with ``N_r⁺ = Σ_{i≤r} v_i u_iᵀ/σ_i`` (for a full-row-rank
    N this is the paper's ``√det(N Nᵀ) tr(N⁺ ∂N/∂Θ)``), and ``∂N/∂θ_j`` by central differences of
    N (``step`` [rad]): 2n extra kinematics evaluations per tick, the only finite differences in
    cdtsqp; ``cdtsqp bench`` times it.
    """

    spec_names = ("manipulability",)
    derived = True  # computed from the main level's task matrix

    def __init__(self, name: str, reference: Callable[[np.ndarray], tuple[np.ndarray, int]],
                 target: float, gain: float, weight: float = 1.0, priority: int = 2,
                 step: float = 1e-6, tolerance: float = np.inf):
        self.name, self.reference, self.target, self.step = name, reference, float(target), step
        self.gain, self.weight, self.priority, self.tolerance = gain, weight, priority, tolerance
        self.dof = 1

    def value(self, theta: np.ndarray) -> float:
        N, dof = self.reference(theta)
        return intrinsic_volume(N, dof)

    def value_and_gradient(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """``s`` and ``∇s`` (n,) by Jacobi's formula."""
        N, dof = self.reference(theta)
        U, sig, Vt = np.linalg.svd(N, full_matrices=False)
        r = min(dof, sig.size)
        s = float(np.prod(sig[:r]))
        pinv_r = (Vt[:r].T / sig[:r]) @ U[:, :r].T  # N_r⁺ (n, m)
        g = np.empty(theta.size)
        for j in range(theta.size):
            tp, tm = theta.copy(), theta.copy()
            tp[j] += self.step
            tm[j] -= self.step
            dN = (self.reference(tp)[0] - self.reference(tm)[0]) / (2 * self.step)
            g[j] = s * float(np.sum(pinv_r * dN.T))  # s · tr(N_r⁺ ∂N/∂θ_j)
        return s, g

    def gradient(self, theta: np.ndarray) -> np.ndarray:
        return self.value_and_gradient(theta)[1]

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        s, g = self.value_and_gradient(theta)
        return TaskTerms(self.name, np.array([self.target - s]), g[None, :], self.gain, self.weight, 1)

    @classmethod
    def check_target(cls, spec_name: str, target: Target | None) -> None:
        if target is None or target.given() != {"value"}:
            raise ValueError("manipulability needs target: {value: <positive manipulability>}")

    @classmethod
    def from_spec(cls, spec_name: str, name: str, target: Target | None, common: dict[str, float],
                  ctx: BuildContext) -> Manipulability:
        assert target is not None and target.value is not None
        return cls(name, ctx.main_matrix, target.value, **common)

    def with_coefficients(self, target: np.ndarray) -> Manipulability:
        v = float(self._checked(np.atleast_1d(target), (1,), "a manipulability target > 0")[0])
        if v <= 0:
            raise InputError("set_target", f"targets.{self.name}", "a manipulability target > 0", repr(v))
        return Manipulability(self.name, self.reference, v, step=self.step, **self.common())

    def with_target(self, target: Target, ctx: BuildContext) -> Task:
        fresh = super().with_target(target, ctx._replace(main_matrix=self.reference))  # keep the reference
        fresh.step = self.step
        return fresh
