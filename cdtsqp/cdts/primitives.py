"""The cooperative primitives of Lemmas 1–5 as small objects: a value and its Jacobian.

Each primitive reads a :class:`~cdtsqp.cdts.kernel.Cdts` and returns ``h`` and ``J_h`` with
``vec(ḣ) = J_h Θ̇``. ``kind`` says how a task builds its error (docs/design.md §4):
``"pose"`` (unit DQ, 8 rows, invariant error), ``"orientation"`` (unit quaternion, 4 rows,
invariant error), ``"translation"`` (pure quaternion [m], 4 rows, difference) and
``"distance"`` (squared distance [m²], 1 row, difference). ``dof`` is the intrinsic rank;
``reads`` names the quantity of :data:`cdtsqp.cdts.kernel.TICK_LAYOUT` the value is taken from (its
leading ``size`` rows; a distance is the squared norm of the translation it reads).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from cdtsqp.cdts.space import Cdts


class Primitive:
    """A CDTS quantity and its Jacobian. Subclasses set the class attributes and
    :meth:`value_and_jacobian` (the one call a task makes per tick)."""

    name: ClassVar[str]
    kind: ClassVar[str]  # pose | orientation | translation | distance
    size: ClassVar[int]  # rows of the value
    dof: ClassVar[int]  # intrinsic rank of the Jacobian
    unit: ClassVar[str]
    reads: ClassVar[str]  # the CDTS quantity the value comes from (a key of cdts.TICK_LAYOUT)

    def value_and_jacobian(self, c: Cdts) -> tuple[np.ndarray, np.ndarray]:
        """``(h, J_h)`` with ``vec(ḣ) = J_h Θ̇``."""
        raise NotImplementedError

    def value(self, c: Cdts) -> np.ndarray:
        return self.value_and_jacobian(c)[0]

    def jacobian(self, c: Cdts) -> np.ndarray:
        return self.value_and_jacobian(c)[1]


class RelativePose(Primitive):
    """``x_r = x2* x1`` (eq. 2) and ``J_r`` (eq. 5)."""

    name, kind, size, dof, unit = "relative_pose", "pose", 8, 6, "1"
    reads = "x_r"

    def value_and_jacobian(self, c: Cdts) -> tuple[np.ndarray, np.ndarray]:
        return c.x_r, c.J_r


class AbsolutePose(Primitive):
    """``x_a = x2 x_r/2`` (eq. 3) and the exact ``J_a``."""

    name, kind, size, dof, unit = "absolute_pose", "pose", 8, 6, "1"
    reads = "x_a"

    def value_and_jacobian(self, c: Cdts) -> tuple[np.ndarray, np.ndarray]:
        return c.x_a, c.J_a


class RelativeOrientation(Primitive):
    """Lemma 1: ``r_rel = P(x_r)`` with the upper four rows of ``J_r``."""

    name, kind, size, dof, unit = "relative_orientation", "orientation", 4, 3, "1"
    reads = "x_r"

    def value_and_jacobian(self, c: Cdts) -> tuple[np.ndarray, np.ndarray]:
        return c.x_r[:4], c.J_r[:4]


class RelativeTranslation(Primitive):
    """Lemma 2: ``p_rel = 2 D(x_r) P(x_r)*`` [m], expressed in hand 2's frame."""

    name, kind, size, dof, unit = "relative_translation", "translation", 4, 3, "m"
    reads = "p_r"

    def value_and_jacobian(self, c: Cdts) -> tuple[np.ndarray, np.ndarray]:
        return c.relative_translation, c.relative_translation_jacobian


class RelativeDistance(Primitive):
    """Lemma 3: squared distance ``c = ‖p_rel‖²`` [m²] and ``J_d = 2 vec4(p_rel)ᵀ J_pr``."""

    name, kind, size, dof, unit = "relative_distance", "distance", 1, 1, "m²"
    reads = "p_r"

    def value_and_jacobian(self, c: Cdts) -> tuple[np.ndarray, np.ndarray]:
        p = c.relative_translation[None, :]
        J = p.dot(c.relative_translation_jacobian)
        J *= 2.0  # = (2 p)ᵀ J_pr exactly (a power of two)
        return p.dot(p[0]), J


class AbsoluteOrientation(Primitive):
    """Lemma 4: ``r_abs = P(x_a)`` with the upper four rows of ``J_a``."""

    name, kind, size, dof, unit = "absolute_orientation", "orientation", 4, 3, "1"
    reads = "x_a"

    def value_and_jacobian(self, c: Cdts) -> tuple[np.ndarray, np.ndarray]:
        return c.x_a[:4], c.J_a[:4]


class AbsoluteTranslation(Primitive):
    """Lemma 5: ``p_abs = 2 D(x_a) P(x_a)*`` [m], in the world frame."""

    name, kind, size, dof, unit = "absolute_translation", "translation", 4, 3, "m"
    reads = "p_a"

    def value_and_jacobian(self, c: Cdts) -> tuple[np.ndarray, np.ndarray]:
        return c.absolute_translation, c.absolute_translation_jacobian


PRIMITIVES: dict[str, type[Primitive]] = {
    p.name: p
    for p in (RelativePose, AbsolutePose, RelativeOrientation, RelativeTranslation,
              RelativeDistance, AbsoluteOrientation, AbsoluteTranslation)
}
