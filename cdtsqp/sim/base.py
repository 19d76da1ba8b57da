"""The simulator interface: what the run loop (and so the controller) may know about a simulator.

The controller sends a joint velocity command q̇ and gets back the *measured* Θ, whichever
simulator (kinematic, MuJoCo, a real robot) is behind it (docs/design.md §1.1).
Also here: the joint-stop rule and stop-event bookkeeping that both simulators share.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from cdtsqp.errors import InputError, NumericalError


@runtime_checkable
class Simulator(Protocol):
    """A simulated two-arm robot driven by joint velocity commands (Θ order).

    at_stop: (n,) bool, joint pressed against a mechanical stop after the last step.
    stop_events: cumulative count of joints arriving at a stop (False→True transitions).
    time: simulated time [s] since the last reset.
    """

    name: str
    at_stop: np.ndarray
    stop_events: int
    time: float

    def reset(self, theta0: np.ndarray) -> np.ndarray:
        """Put the robot at rest at Θ0 [rad]; return the measured Θ [rad]."""
        ...

    def step(self, qdot: np.ndarray, dt: float) -> np.ndarray:
        """Apply the command q̇ [rad/s] for dt [s]; return the measured Θ [rad]."""
        ...


class StopStep(NamedTuple):
    """One integration step against the stops: the new position and which joints were blocked."""

    q: np.ndarray
    blocked: np.ndarray


def integrate_with_stops(
    q: np.ndarray, qdot: np.ndarray, dt: float, q_min: np.ndarray, q_max: np.ndarray
) -> StopStep:
    """``q + q̇ dt`` with the range [q_min, q_max] as rigid stops.

    A joint inside the range stops at its bound. A joint that starts outside may move toward the
    range freely, but motion further out is blocked (it stays where it is): the allowed interval
    is ``[min(q, q_min), max(q, q_max)]``. ``blocked`` marks joints whose motion was cut.
    """
    q_new = q + qdot * dt
    lo = np.minimum(q, q_min)
    hi = np.maximum(q, q_max)
    blocked = (q_new < lo) | (q_new > hi)
    return StopStep(np.clip(q_new, lo, hi), blocked)


class StopTracker:
    """Holds ``at_stop`` and counts arrivals at a stop (False→True transitions per joint)."""

    def __init__(self, n: int):
        self.at_stop = np.zeros(n, dtype=bool)
        self.stop_events = 0

    def reset(self) -> None:
        self.at_stop[:] = False
        self.stop_events = 0

    def update(self, at_stop: np.ndarray) -> None:
        self.stop_events += int(np.count_nonzero(at_stop & ~self.at_stop))
        self.at_stop[:] = at_stop


class StopState:
    """``at_stop`` and ``stop_events`` of a simulator that keeps a StopTracker in ``self._stops``."""

    _stops: StopTracker

    @property
    def at_stop(self) -> np.ndarray:
        return self._stops.at_stop.copy()

    @property
    def stop_events(self) -> int:
        return self._stops.stop_events


def check_command(qdot: np.ndarray, dt: float, n: int, tick: int, source: str) -> np.ndarray:
    """Validate one command: (n,) finite q̇ [rad/s] and a finite dt > 0 [s].

    A non-finite q̇ raises NumericalError (the run loop catches it); nothing NaN is integrated.
    """
    qdot = np.asarray(qdot, dtype=np.float64)
    if qdot.shape != (n,):
        raise InputError(source, "qdot", f"a joint velocity vector of shape ({n},)", str(qdot.shape))
    if not np.all(np.isfinite(qdot)):
        bad = np.flatnonzero(~np.isfinite(qdot)).tolist()
        raise NumericalError(tick, f"non-finite joint velocity command at joints {bad}")
    if not (np.isfinite(dt) and dt > 0):
        raise InputError(source, "dt", "a finite control period dt > 0 [s]", repr(dt))
    return qdot


def check_theta0(robot, theta0: np.ndarray, source: str) -> np.ndarray:
    """(n,) finite Θ0 [rad], checked by the robot's own ``check_theta`` when it has one."""
    theta0 = np.asarray(theta0, dtype=np.float64)
    check = getattr(robot, "check_theta", None)
    if check is not None:
        out = check(theta0, source)
        theta0 = theta0 if out is None else np.asarray(out, dtype=np.float64)
    if theta0.shape != (robot.n,) or not np.all(np.isfinite(theta0)):
        raise InputError(source, "theta0", f"{robot.n} finite joint positions [rad]", repr(theta0))
    return theta0.copy()
