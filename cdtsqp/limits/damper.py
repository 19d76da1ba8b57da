"""The velocity damper (vector-field inequality): a distance that may approach its bound only
exponentially, ``ḋ ≥ −η (d − d_safe)``, as rows ``J_d q̇ ≥ −η (d − d_safe)`` (docs/design.md §5.7).

A :class:`DistanceConstraint` has entries (pairs of bodies, the sides of a box, a bound on a
CDTS primitive), each a distance-like value ``d`` [its unit] with the exact Jacobian ``J_d``
(``ḋ = J_d q̇``). An entry is *active* while ``d < influence``: only active entries give rows, so
a far-away pair costs the solver nothing. With ``η dt < 1`` the discrete margin
``d − d_safe`` shrinks at most by the factor ``1 − η dt`` per tick, up to the curvature of d.
A start inside the bound (``d < d_safe``) gives a positive lower bound: the row pushes out at
the rate ``η (d_safe − d)``.

Each call of :meth:`DistanceConstraint.rows` records the tick's per-entry margins
``d − d_safe`` in ``margins`` (what metrics, recordings and tests read).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from cdtsqp.errors import InputError
from cdtsqp.limits.constraint import LinearConstraint


_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False


class Damper(NamedTuple):
    """The velocity damper's parameters."""

    d_safe: float  # the bound on d  [unit of d]
    eta: float  # η, the approach rate  [1/s]
    influence: float  # an entry is active while d < influence  [unit of d]


def check_damper(source: str, d: Damper) -> Damper:
    """InputError unless η > 0 and d_safe < influence (all finite)."""
    vals = (d.d_safe, d.eta, d.influence)
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
        raise InputError(source, "d_safe/eta/influence", "finite numbers", repr(vals))
    if d.eta <= 0:
        raise InputError(source, "eta", "η > 0 [1/s]", repr(d.eta))
    if not d.influence > d.d_safe:
        raise InputError(source, "influence", f"an influence distance > d_safe = {d.d_safe:g}", repr(d.influence))
    return Damper(float(d.d_safe), float(d.eta), float(d.influence))


class DistanceConstraint:
    """Base of the velocity-damper constraints: ``entries`` names each distance; a subclass
    implements :meth:`evaluate` (all distances, and the Jacobian rows of the given entries)."""

    unit = "m/s"  # of the rows J_d q̇ (rad/s for an angle)
    value_unit = "m"  # of d and the margins

    def __init__(self, name: str, damper: Damper, entries: list[str]):
        self.name = str(name)
        self.damper = check_damper(f"constraint {self.name!r}", damper)
        self.entries = tuple(entries)
        self.margins = np.full(len(self.entries), np.inf)  # d − d_safe of the last tick  [value_unit]

    def evaluate(self, c, theta: np.ndarray) -> tuple[np.ndarray, object]:
        """``(d, state)``: every entry's distance at this tick and whatever :meth:`jacobian` needs."""
        raise NotImplementedError

    def jacobian(self, state: object, active: np.ndarray) -> np.ndarray:
        """The rows ``J_d`` (k, n) of the ``active`` entries (an index array)."""
        raise NotImplementedError

    def rows(self, c, theta: np.ndarray) -> LinearConstraint:
        """The active entries' rows ``J_d q̇ ≥ −η (d − d_safe)`` (none: a (0, n) block)."""
        d, state = self.evaluate(c, theta)
        dm = self.damper
        self.margins = margins = d - dm.d_safe
        active = np.flatnonzero(d < dm.influence)
        if not active.size:
            return LinearConstraint(self.name, np.zeros((0, theta.shape[0])), _EMPTY, _EMPTY, self.unit, True)
        lower = margins[active]
        lower *= -dm.eta
        return LinearConstraint(self.name, self.jacobian(state, active), lower, np.full(active.size, np.inf),
                                self.unit, True)

    def min_margin(self) -> float:
        """The smallest margin d − d_safe of the last tick (inf without entries)  [value_unit]."""
        return float(self.margins.min()) if self.margins.size else math.inf

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, {len(self.entries)} entries)"
