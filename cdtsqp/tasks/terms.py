"""What a task hands to a controller at one tick: its error, task matrix and gains.

Every task obeys the paper's error dynamics ``ė = −N q̇`` (docs/design.md §4), so the closed-form law
``q̇ = N⁺ K e`` gives ``ė = −K e`` and the QP term ``w ‖N q̇ − K e‖²`` asks for the same.
"""

from __future__ import annotations

from operator import is_
from typing import NamedTuple, Sequence

import numpy as np


class TaskTerms(NamedTuple):
    """One task's contribution at one tick.

    name: task name (from the spec).
    e: error vector (m,)  # unit of the primitive: [1] for (dual) quaternions, [m] translations,
       [m²] distance, [rad] posture
    N: task matrix (m, n) with ė = −N q̇.
    gain: K  # [1/s]
    weight: QP weight w ≥ 0  # [1]
    dof: intrinsic rank of N (6 for a pose, 3 orientation/translation, 1 distance, n posture);
         the singular value of index dof (capped by n) is the task's σ_min (docs/design.md §4).
    """

    name: str
    e: np.ndarray
    N: np.ndarray
    gain: float
    weight: float = 1.0
    dof: int = 1


class MergedTerms(TaskTerms):
    """A whole level merged into one task by its level kernel (cdtsqp/tasks/kernel.py): gain 1,
    weight 1, float64 ``e`` (m,) and C-ordered ``N`` (m, n) of agreeing shapes, so
    :meth:`cdtsqp.control.assembly.LevelStack.fill` takes it as it is without checking it."""

    __slots__ = ()

    def _replace(self, **changes) -> TaskTerms:  # (a changed task is checked again: a plain TaskTerms)
        return TaskTerms(*self)._replace(**changes)


_new = tuple.__new__  # (a NamedTuple's own __new__ is a Python function around it)


class StackedTerms(list):
    """A level's tasks (a list of TaskTerms) whose ``e`` and ``N`` are consecutive row blocks of
    the two arrays ``e`` (M,) and ``N`` (M, n), block k being rows ``bounds[k]:bounds[k + 1]``
    (the level kernels' output, cdtsqp/tasks/kernel.py). A controller may then stack the level
    from ``e`` and ``N`` in one pass (cdtsqp/control/assembly.py) instead of copying the tasks;
    a list whose items were replaced since (:meth:`intact` False) is stacked task by task.
    ``meta = [w_1 … w_K, K_1 … K_K, dof_1 … dof_K]`` (float64): the blocks' weights, gains [1/s]
    and dof as the items hold them, for a compiled stacking (cdtsqp/control/strict_kernel.py)."""

    __slots__ = ("e", "N", "bounds", "meta", "_items")

    def __init__(self, items: Sequence[TaskTerms], e: np.ndarray, N: np.ndarray, bounds: np.ndarray,
                 meta: np.ndarray | None = None):
        super().__init__(items)
        self._items = tuple(items)
        self.e, self.N, self.bounds = e, N, bounds
        self.meta = meta if meta is not None else \
            np.array([t.weight for t in items] + [t.gain for t in items] + [t.dof for t in items], dtype=float)

    @classmethod
    def of_blocks(cls, e: np.ndarray, N: np.ndarray, bounds: np.ndarray, meta: np.ndarray,
                  heads: Sequence[tuple]) -> StackedTerms:
        """``StackedTerms([TaskTerms(name, e[a:b], N[a:b], gain, weight, dof) for (name, a, b, gain,
        weight, dof) in heads], e, N, bounds, meta)``, the same objects, built per tick without the
        Python-level constructors of TaskTerms and of this class (a level kernel's output)."""
        items = tuple([_new(TaskTerms, (name, e[a:b], N[a:b], gain, weight, dof))
                       for name, a, b, gain, weight, dof in heads])
        self = list.__new__(cls)
        self.extend(items)
        self._items = items
        self.e, self.N, self.bounds, self.meta = e, N, bounds, meta
        return self

    def intact(self) -> bool:
        """True while the list holds exactly the tasks it was built with."""
        return len(self) == len(self._items) and all(map(is_, self, self._items))


class Stacked(NamedTuple):
    """Several tasks stacked into one: ``N = [N_1; N_2; …]``, ``Ke = [K_1 e_1; K_2 e_2; …]``."""

    N: np.ndarray
    Ke: np.ndarray
    dof: int


def stack(terms: Sequence[TaskTerms], weighted: bool = False) -> Stacked:
    """Stack tasks; with ``weighted`` each block is scaled by √w (the QP's least-squares form)."""
    if not terms:
        raise ValueError("stack() needs at least one task")
    n = terms[0].N.shape[1]
    if weighted:
        s = [np.sqrt(t.weight) for t in terms]
        N = np.vstack([si * t.N for si, t in zip(s, terms)])
        Ke = np.concatenate([si * t.gain * t.e for si, t in zip(s, terms)])
    else:
        N = np.vstack([t.N for t in terms])
        Ke = np.concatenate([t.gain * t.e for t in terms])
    return Stacked(N, Ke, min(sum(t.dof for t in terms), n))
