"""A CDTS primitive driven to a target h_des through the invariant error 1 − h* h_des."""

from __future__ import annotations

import numpy as np

from cdtsqp import dq
from cdtsqp.cdts.primitives import Primitive
from cdtsqp.cdts.space import Cdts
from cdtsqp.tasks.base import Task
from cdtsqp.tasks.terms import TaskTerms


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
