"""Time-varying references h_des(t) with their rates ḣ_des(t), in a primitive's coefficients
(docs/design.md §4.1).

A reference is evaluated once per tick: ``ref.at(t)`` gives ``(h_des, ḣ_des)`` analytically (no
finite differences), ``h_des`` in the form of a task's target (a unit dual quaternion for a
pose, a unit quaternion, ``[0, x, y, z]`` [m], a squared distance [m²]) and ``ḣ_des`` in that
unit per second. Between waypoints:

- poses by ScLERP ``x_i (x_i* x_{i+1})^s`` with the decoupled ``pow`` of ``cdtsqp.dq`` (so the
  rotation follows a SLERP and the translation a straight line in the world frame);
- orientations by SLERP ``r_i (r_i* r_{i+1})^s``, the short way round;
- translations on straight lines, distances linearly in the distance d (the coefficient is d²);

with ``s(τ)`` of the segment's normalised time τ ∈ [0, 1] either the quintic minimum-jerk profile
``10τ³ − 15τ⁴ + 6τ⁵`` (zero velocity and acceleration at every waypoint) or linear (constant speed,
the rate jumps at waypoints). Before the first waypoint and after the last the reference holds
still. :class:`Circle` is the periodic closed form used by benchmarks.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from cdtsqp import dq

KINDS = ("pose", "orientation", "translation", "distance")  # a primitive's kind (cdtsqp.cdts.primitives)
TIMINGS = ("quintic", "linear")


class Reference(Protocol):
    """What a task tracks: ``at(t)`` → ``(h_des, ḣ_des)`` at time t [s] since the reference started."""

    kind: str

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]: ...


def timing(name: str, tau: float) -> tuple[float, float]:
    """``(s, ds/dτ)`` at normalised time τ ∈ [0, 1] for the timing ``name`` (quintic or linear)."""
    if name == "linear":
        return tau, 1.0
    t2 = tau * tau
    return t2 * tau * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - 2.0 * tau + t2)


def _same_sheet(prev: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``x`` or ``−x``, whichever lies on prev's side (unit quaternions double-cover rotations)."""
    return -x if float(np.dot(prev[:4], x[:4])) < 0.0 else x


class Waypoints:
    """Piecewise interpolation of ``values`` (one row of coefficients per waypoint) at ``times`` [s].

    ``kind``: pose | orientation | translation | distance (the primitive's kind). ``times`` must
    increase strictly (ValueError names the first waypoint that does not)."""

    def __init__(self, kind: str, times: np.ndarray, values: np.ndarray, timing_name: str = "quintic"):
        if kind not in KINDS or timing_name not in TIMINGS:
            raise ValueError(f"kind in {KINDS} and timing in {TIMINGS}, got {kind!r}, {timing_name!r}")
        self.kind, self.timing = kind, timing_name
        self.times = np.asarray(times, dtype=float).ravel()
        values = np.atleast_2d(np.asarray(values, dtype=float))
        if len(self.times) != len(values) or len(self.times) < 1:
            raise ValueError("one value row per time, at least one")
        bad = np.flatnonzero(np.diff(self.times) <= 0)
        if bad.size:
            raise ValueError(f"times increasing strictly: waypoint {bad[0] + 1} has t = {self.times[bad[0] + 1]:g} s "
                             f"after t = {self.times[bad[0]]:g} s")
        if kind == "translation":  # a pure quaternion [0, x, y, z]: drop the round-off of 2 D P*
            if np.abs(values[:, 0]).max() > 1e-12:
                raise ValueError("translations as pure quaternions [0, x, y, z] [m]")
            values[:, 0] = 0.0
        if kind in ("pose", "orientation"):  # one sheet along the path: each row on the previous one's side
            for i in range(1, len(values)):
                values[i] = _same_sheet(values[i - 1], values[i])
        self.values = values
        self.duration = float(self.times[-1])  # [s] the time the reference comes to rest
        # per segment: what s multiplies (log of the step for rotations, the difference otherwise)
        self._steps = [self._step(values[i], values[i + 1]) for i in range(len(values) - 1)]

    def _step(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        if self.kind == "pose":
            return dq.log(dq.mul(dq.conj(a), b))  # L = ½ φ n + ε ½ p of x_i* x_{i+1}
        if self.kind == "orientation":
            return dq.qlog(dq.qmul(dq.qconj(a), b))  # u = ½ φ n of r_i* r_{i+1}
        if self.kind == "distance":
            return np.array([math.sqrt(b[0]) - math.sqrt(a[0])])  # Δd [m] (coefficients are d²)
        return b - a  # Δp [m]

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        times = self.times
        if t <= times[0] or len(times) == 1:
            return self.values[0].copy(), np.zeros(self.values.shape[1])
        if t >= times[-1]:
            return self.values[-1].copy(), np.zeros(self.values.shape[1])
        i = int(np.searchsorted(times, t, side="right")) - 1
        span = times[i + 1] - times[i]
        s, ds = timing(self.timing, (t - times[i]) / span)
        return interpolate(self.kind, self.values[i], self._steps[i], s, ds / span)


def interpolate(kind: str, a: np.ndarray, step: np.ndarray, s: float, sdot: float) -> tuple[np.ndarray, np.ndarray]:
    """``(h, ḣ)`` at path parameter s with rate ṡ [1/s] from ``a`` along ``step`` (see :class:`Waypoints`)."""
    if kind == "pose":  # y = exp(s L) = r(s) + ε ½ (s p) r(s), r(s) = exp(s u), u = P(L), p = 2 D(L)
        u, p = step[:4], 2.0 * step[4:]
        r = dq.qexp(s * u)
        ur = dq.qmul(u, r)  # dr/ds = u r(s) (u commutes with exp(s u))
        y = np.concatenate([r, 0.5 * s * dq.qmul(p, r)])
        dy = np.concatenate([ur, 0.5 * (dq.qmul(p, r) + s * dq.qmul(p, ur))])
        return dq.mul(a, y), sdot * dq.mul(a, dy)
    if kind == "orientation":
        h = dq.qmul(a, dq.qexp(s * step))
        return h, sdot * dq.qmul(h, step)
    if kind == "distance":
        d = math.sqrt(a[0]) + s * step[0]
        return np.array([d * d]), np.array([2.0 * d * sdot * step[0]])
    return a + s * step, sdot * step


class Circle:
    """A periodic circle of ``radius`` [m] and ``period`` [s] in the plane normal to ``normal``,
    starting at ``start`` (a pose: its translation, the rotation held; or a translation
    ``[0, x, y, z]``), moving counter-clockwise about ``normal``:
    ``p(t) = c + ρ (cos ωt a + sin ωt b)``, ``c = p0 − ρ a``."""

    def __init__(self, kind: str, start: np.ndarray, radius: float, period: float,
                 normal: np.ndarray = np.array([0.0, 0.0, 1.0])):
        if kind not in ("pose", "translation"):
            raise ValueError(f"a circle for a pose or a translation, not a {kind}")
        n = np.asarray(normal, dtype=float)
        if not (np.isfinite(n).all() and np.linalg.norm(n) > 1e-9 and radius > 0 and period > 0):
            raise ValueError("a non-zero normal, radius > 0 [m] and period > 0 [s]")
        n = n / np.linalg.norm(n)
        seed = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0.0, 1, 0])
        a = seed - n.dot(seed) * n
        self.a = a / np.linalg.norm(a)
        self.b = np.cross(n, self.a)
        self.kind, self.radius, self.period = kind, float(radius), float(period)
        self.omega = 2.0 * math.pi / self.period  # [rad/s]
        start = np.asarray(start, dtype=float)
        self.rotation = start[:4] / np.linalg.norm(start[:4]) if kind == "pose" else None
        p0 = dq.translation(start) if kind == "pose" else np.asarray(start[1:4], dtype=float)
        self.center = p0 - self.radius * self.a
        self.duration = math.inf

    def position(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(p, ṗ)`` [m], [m/s] at time t [s]."""
        c, s = math.cos(self.omega * t), math.sin(self.omega * t)
        p = self.center + self.radius * (c * self.a + s * self.b)
        v = self.radius * self.omega * (-s * self.a + c * self.b)
        return p, v

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        p, v = self.position(t)
        if self.kind == "translation":
            return np.concatenate([[0.0], p]), np.concatenate([[0.0], v])
        r = self.rotation
        return dq.from_rt(r, p), np.concatenate([np.zeros(4), 0.5 * dq.qmul(np.concatenate([[0.0], v]), r)])


class Shifted:
    """``ref`` started at time ``t0`` [s]: ``at(t) = ref.at(t − t0)`` (a trajectory set at run time)."""

    def __init__(self, ref: Reference, t0: float):
        self.ref, self.t0, self.kind = ref, float(t0), ref.kind

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return self.ref.at(t - self.t0)


class Held:
    """A target ``h`` moving at ``rate`` = ḣ_des, both given from outside at each update (the
    service's feed-forward): ``at(t) = (h, rate)``."""

    def __init__(self, kind: str, h: np.ndarray, rate: np.ndarray):
        self.kind, self.h, self.rate = kind, np.asarray(h, dtype=float), np.asarray(rate, dtype=float)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return self.h, self.rate
