"""Tasks: a primitive with a target, a gain, a weight and a priority level (docs/design.md §4).

Every task returns :class:`~cdtsqp.tasks.terms.TaskTerms` with ``ė = −N q̇``:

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

from collections.abc import Sequence

import numpy as np

from cdtsqp.cdts.space import Cdts
from cdtsqp.tasks.terms import TaskTerms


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


def task_levels(tasks: Sequence[Task], c: Cdts, theta: np.ndarray) -> list[list[TaskTerms]]:
    """Evaluate every task and group the terms by priority level (1 first)."""
    levels: dict[int, list[TaskTerms]] = {}
    for t in tasks:
        levels.setdefault(t.priority, []).append(t.terms(c, theta))
    return [levels[k] for k in sorted(levels)]
