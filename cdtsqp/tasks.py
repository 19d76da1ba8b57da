"""Tasks: a primitive with a target, a gain, a weight and a priority level (DESIGN.md §4).

Every task returns :class:`~cdtsqp.terms.TaskTerms` with ``ė = −N q̇``:

- pose / orientation primitives: invariant error ``e = 1 − h* h_des`` (short way round:
  ``h_des`` is negated when ``P(h* h_des)₀ < 0``), ``N = H⁻(h_des) C J``;
- translations: ``e = p_des − p``, ``N = J_p``; squared distance: ``e = d²_des − d²``, ``N = J_d``;
- joint posture: ``e = Θ_des − Θ``, ``N = I``;
- joint-limit centring ``s = ½‖Θ − Θ̄‖²`` (target 0): ``e = −s``, ``N = (Θ − Θ̄)ᵀ``;
- manipulability ``s = Π σ_i`` over the intrinsic singular values of a reference task matrix
  (``√det(N Nᵀ)`` when ``N`` has full row rank), driven toward a target: ``e = s_des − s``,
  ``N = ∇sᵀ`` by central differences of ``N`` (the only finite differences in cdtsqp).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from cdtsqp import dq
from cdtsqp.cdts import Cdts
from cdtsqp.primitives import Primitive
from cdtsqp.terms import TaskTerms


class Task:
    """Base class: ``terms(c, theta)`` returns this tick's error and task matrix."""

    name: str
    gain: float  # K  [1/s]
    weight: float  # QP weight  [1]
    priority: int  # 1 = main task, 2 = secondary (null space / lower QP level)
    tolerance: float  # convergence threshold on ‖e‖, in the unit of e
    dof: int

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        raise NotImplementedError


class PrimitiveTask(Task):
    """A CDTS primitive driven to a fixed target ``h_des``."""

    def __init__(self, name: str, primitive: Primitive, target: np.ndarray, gain: float,
                 weight: float = 1.0, priority: int = 1, tolerance: float = 1e-3):
        self.name, self.primitive = name, primitive
        self.target = np.asarray(target, dtype=float)
        self.gain, self.weight, self.priority, self.tolerance = gain, weight, priority, tolerance
        self.dof = primitive.dof
        # Invariant error: vec(h* h_des) = H⁻(h_des) C vec(h), so with NC = H⁻(h_des) C (fixed),
        # e = 1 − σ NC h and N = σ NC J, σ = ±1 the short way round. Both signs are precomputed.
        self._NC: tuple[np.ndarray, np.ndarray] | None = None
        if primitive.kind == "pose":
            NC = dq.hminus8(self.target) @ dq.C8
            self._NC = (NC, -NC)
        elif primitive.kind == "orientation":
            NC = dq.hminus4(self.target) @ dq.C4
            self._NC = (NC, -NC)
        self.invariant_map = None if self._NC is None else self._NC[0]  # H⁻(h_des) C, or None
        self._one = np.zeros(primitive.size)  # e = 1 − σ vec(h* h_des): the "1" as a vector
        self._one[0] = 1.0

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        h, J = self.primitive.value_and_jacobian(c)
        NC = self._NC
        if NC is None:  # translation, distance: plain difference
            return TaskTerms(self.name, self.target - h, J, self.gain, self.weight, self.dof)
        he = NC[0].dot(h)  # vec(h* h_des)
        if he[0] >= 0.0:  # short way round: σ = +1
            e, N = self._one - he, NC[0].dot(J)
        else:  # σ = −1
            e, N = he + self._one, NC[1].dot(J)
        return TaskTerms(self.name, e, N, self.gain, self.weight, self.dof)


class PostureTask(Task):
    """Joint posture ``e = Θ_des − Θ``, ``N = I`` (dof n)."""

    def __init__(self, name: str, target: np.ndarray, gain: float, weight: float = 1.0,
                 priority: int = 1, tolerance: float = 1e-3):
        self.name, self.target = name, np.asarray(target, dtype=float)
        self.gain, self.weight, self.priority, self.tolerance = gain, weight, priority, tolerance
        self.dof = self.target.size
        self._N = np.eye(self.target.size)

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        return TaskTerms(self.name, self.target - theta, self._N, self.gain, self.weight, self.dof)


class JointLimitCentering(Task):
    """Joint-limit avoidance (paper §III-B): ``s = ½‖Θ − Θ̄‖²`` driven to 0, Θ̄ the range centres."""

    def __init__(self, name: str, q_min: np.ndarray, q_max: np.ndarray, gain: float,
                 weight: float = 1.0, priority: int = 2, tolerance: float = np.inf):
        self.name, self.center = name, 0.5 * (np.asarray(q_min) + np.asarray(q_max))
        self.gain, self.weight, self.priority, self.tolerance = gain, weight, priority, tolerance
        self.dof = 1

    def terms(self, c: Cdts, theta: np.ndarray) -> TaskTerms:
        d = theta - self.center
        return TaskTerms(self.name, np.array([-0.5 * (d @ d)]), d[None, :], self.gain, self.weight, 1)


def intrinsic_volume(N: np.ndarray, dof: int) -> float:
    """``Π_{i≤dof} σ_i(N)``: ``√det(N Nᵀ)`` without the structural zeros (DESIGN.md §4)."""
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


def task_levels(tasks: Sequence[Task], c: Cdts, theta: np.ndarray) -> list[list[TaskTerms]]:
    """Evaluate every task and group the terms by priority level (1 first)."""
    levels: dict[int, list[TaskTerms]] = {}
    for t in tasks:
        levels.setdefault(t.priority, []).append(t.terms(c, theta))
    return [levels[k] for k in sorted(levels)]
