"""Velocity dampers on CDTS primitives (paper §II-B, Lemmas 2, 4, 5), docs/design.md §5.7.

Each entry is a margin ``m(Θ) ≥ 0`` with its exact Jacobian from the tick's CDTS, bounded by
the damper of cdtsqp/limits/damper.py with ``d_safe = 0`` (the bound is folded into m):

- :class:`RelativeDistanceBound`: ``d_min ≤ ‖p_r‖ ≤ d_max`` [m] (never squeeze, never drop the
  object); ``d‖p_r‖/dt = p̂_rᵀ J_pr q̇`` (Lemma 2's J_pr, vector part).
- :class:`AbsolutePositionBound`: ``p_a`` on the free side of planes ``nᵀp_a ≥ o`` and/or inside
  a box (its six faces) [m]; rows ``nᵀ J_pa`` (Lemma 5).
- :class:`AbsoluteOrientationCone`: the angle θ between the absolute frame's axis ``a`` (in the
  x_a frame) and a world direction ``w`` stays ≤ α [rad]: ``m = α − θ``, with
  ``θ̇ = −(u × w)ᵀω / sin θ``, ``u = R(r_a) a`` and ``ω = 2 vec(ṙ_a r_a*)`` from the upper rows of
  the exact ``J_a`` (Lemma 4). The influence must be below α so the row exists only where
  sin θ > 0.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from cdtsqp import dq
from cdtsqp.errors import InputError
from cdtsqp.limits.damper import Damper, DistanceConstraint


class RelativeDistanceBound(DistanceConstraint):
    """``d_min ≤ ‖p_r‖ ≤ d_max`` [m] (either side may be None)."""

    def __init__(self, name: str, d_min: float | None, d_max: float | None, eta: float, influence: float):
        if d_min is None and d_max is None:
            raise InputError(f"constraint {name!r}", "min/max", "a lower or an upper bound [m]")
        if d_min is not None and d_max is not None and not d_min < d_max:
            raise InputError(f"constraint {name!r}", "min/max", "min < max [m]", f"{d_min} / {d_max}")
        # (sign, bound): margin = sign·(‖p_r‖ − bound), +1 for d_min, −1 for d_max
        self.bounds = [(s, float(b)) for s, b in ((1.0, d_min), (-1.0, d_max)) if b is not None]
        super().__init__(name, Damper(0.0, eta, influence), ["min" if s > 0 else "max" for s, _ in self.bounds])

    def evaluate(self, c, theta):
        p, Jp = c.relative_translation[1:], c.relative_translation_jacobian[1:]
        d = float(np.sqrt(p @ p))
        return np.array([s * (d - b) for s, b in self.bounds]), (p, Jp, d)

    def jacobian(self, state, active):
        p, Jp, d = state
        g = (p / d) @ Jp if d > 1e-12 else np.zeros(Jp.shape[1])
        return np.array([self.bounds[i][0] * g for i in active])


class AbsolutePositionBound(DistanceConstraint):
    """``p_a`` [m] above planes ``nᵀp_a ≥ o`` (n normalised) and/or inside an axis-aligned box."""

    def __init__(self, name: str, eta: float, influence: float, planes: Sequence[tuple[np.ndarray, float]] = (),
                 box: tuple[np.ndarray, np.ndarray] | None = None):
        rows, offs, entries = [], [], []
        for k, (n, o) in enumerate(planes):
            n = np.asarray(n, dtype=float)
            ln = float(np.linalg.norm(n))
            if not ln > 0:
                raise InputError(f"constraint {name!r}", f"planes[{k}].normal", "a non-zero normal", repr(n))
            rows.append(n / ln)
            offs.append(float(o) / ln)
            entries.append(f"plane{k}")
        if box is not None:
            centre, half = (np.asarray(v, dtype=float) for v in box)
            if not np.all(half > 0):
                raise InputError(f"constraint {name!r}", "box.half_sizes", "half sizes > 0 [m]", repr(half))
            for ax in range(3):
                for s, side in ((1.0, "-"), (-1.0, "+")):  # s e_axᵀ p ≥ s c − h
                    e = np.zeros(3)
                    e[ax] = s
                    rows.append(e)
                    offs.append(s * centre[ax] - half[ax])
                    entries.append(f"box{side}{'xyz'[ax]}")
        if not rows:
            raise InputError(f"constraint {name!r}", "planes/box", "a plane or a box")
        self.N, self.o = np.array(rows), np.array(offs)
        super().__init__(name, Damper(0.0, eta, influence), entries)

    def evaluate(self, c, theta):
        p, Jp = c.absolute_translation[1:], c.absolute_translation_jacobian[1:]
        return self.N @ p - self.o, Jp

    def jacobian(self, state, active):
        return self.N[active] @ state


class AbsoluteOrientationCone(DistanceConstraint):
    """The angle [rad] between the absolute frame's ``axis`` and the world ``direction`` ≤ ``angle``."""

    unit = "rad/s"
    value_unit = "rad"

    def __init__(self, name: str, angle: float, eta: float, influence: float,
                 axis: Sequence[float] = (0.0, 0.0, 1.0), direction: Sequence[float] = (0.0, 0.0, 1.0)):
        src = f"constraint {name!r}"
        if not 0.0 < angle < np.pi:
            raise InputError(src, "angle", "0 < α < π [rad]", repr(angle))
        if not 0.0 < influence < angle:
            raise InputError(src, "influence", f"0 < influence < α = {angle:g} [rad] (θ > 0 where active)",
                             repr(influence))
        self.axis, self.direction = (_unit(v, src, f) for v, f in ((axis, "axis"), (direction, "direction")))
        self.angle = float(angle)
        super().__init__(name, Damper(0.0, eta, influence), ["cone"])

    def evaluate(self, c, theta):
        r, Jr = c.x_a[:4], c.J_a[:4]
        u = dq.quat_to_matrix(r) @ self.axis
        cos = float(np.clip(u @ self.direction, -1.0, 1.0))
        th = float(np.arccos(cos))
        return np.array([self.angle - th]), (r, Jr, u, th)

    def jacobian(self, state, active):
        r, Jr, u, th = state
        Jw = 2.0 * (dq.hminus4(dq.qconj(r)) @ Jr)[1:]  # ω = 2 vec(ṙ r*)  (3, n)
        s = np.sin(th)
        g = np.cross(u, self.direction) @ Jw / s if s > 1e-12 else np.zeros(Jr.shape[1])
        return g[None, :].repeat(active.size, axis=0)


def _unit(v, src: str, field: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(v)) if v.shape == (3,) else 0.0
    if not n > 0:
        raise InputError(src, field, "a non-zero 3-vector", repr(v))
    return v / n
