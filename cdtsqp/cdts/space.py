"""The cooperative dual task-space of one tick (eqs. 2–6): Cdts and the tracker that keeps x_r's branch."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from cdtsqp.cdts.kernel import TICK, _tick, _track, _translation
from cdtsqp.robot.kinematics import FA, FB, ArmPoses, KinematicsPlan, pinocchio_terms

if TYPE_CHECKING:
    from cdtsqp.robot.model import Robot


class _cached:
    """``functools.cached_property`` without its lock (taken at each first access)."""

    def __init__(self, fn):
        self.fn, self.name, self.__doc__ = fn, fn.__name__, fn.__doc__

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        value = obj.__dict__[self.name] = self.fn(obj)
        return value



# ---------------------------------------------------------------- the CDTS at one tick
def _value(name: str):
    """``(v, Js) -> v[…]``: the value of a quantity of :data:`cdtsqp.cdts.kernel.TICK`."""
    sl = TICK[name].values
    return lambda v, Js: v[sl]


def _jacobian(name: str):
    """``(v, Js) -> Js[…]``: the Jacobian of a quantity of :data:`cdtsqp.cdts.kernel.TICK`."""
    slot, rows = TICK[name].js, TICK[name].rows
    return lambda v, Js: Js[slot, rows]


_X1, _X2, _XR, _PR, _PA = (_value(k) for k in ("x1", "x2", "x_r", "p_r", "p_a"))
_J1, _J2, _JR, _JPR, _JPA = (_jacobian(k) for k in ("x1", "x2", "x_r", "p_r", "p_a"))


class _TickView:
    """A Cdts quantity read from its tick arrays ``(v, Js)`` by ``pick`` on first use, then cached.
    (``x1`` … ``J_r`` of a Cdts without tick arrays are set by its ``__init__``.)"""

    def __init__(self, pick, doc: str):
        self.pick, self.__doc__ = pick, doc

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        if obj.tick is None:
            raise ValueError("square root of the quaternion -1 is not unique: x_r/2 (and x_a) are undefined")
        value = obj.__dict__[self.name] = self.pick(*obj.tick)
        return value



class Cdts:
    """The CDTS at one configuration, in the world frame; Jacobians are over the full Θ (8×n,
    4×n). A tick of :class:`CdtsTracker` keeps its compiled arrays in ``tick`` and every quantity
    is a view into them, made on first use; translations of a Cdts without them are computed on
    first use.
    """

    def __init__(self, arms: ArmPoses, x_r: np.ndarray, J_r: np.ndarray):
        """A CDTS known only up to ``x_r`` and ``J_r`` (x_r/2 and x_a raise when asked for)."""
        self.x1, self.x2, self.J1, self.J2 = arms
        self.x_r = x_r  # (8,) relative pose, on the tracked branch
        self.J_r = J_r  # (8, n) eq. (5), sign-matched to x_r
        self.tick: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def from_tick(cls, v: np.ndarray, Js: np.ndarray) -> Cdts:
        """The Cdts of a complete tick (laid out by :data:`cdtsqp.cdts.kernel.TICK`, arm poses included)."""
        c = cls.__new__(cls)
        c.tick = (v, Js)
        return c

    @property
    def n(self) -> int:
        return self.J1.shape[1]

    x1 = _TickView(_X1, "Pose of end-effector 1 (8,).")
    x2 = _TickView(_X2, "Pose of end-effector 2 (8,).")
    J1 = _TickView(_J1, "Jacobian of x1 (8×n).")
    J2 = _TickView(_J2, "Jacobian of x2 (8×n).")
    x_r = _TickView(_XR, "Relative pose ``x_r = x2* x1`` (8,), eq. (2), on the tracked branch.")
    J_r = _TickView(_JR, "Eq. (5): ``J_r = H⁺₈(x2*) J1 + H⁻₈(x1) C8 J2`` (8×n), sign-matched to x_r.")
    x_r_half = _TickView(_value("x_r_half"), "``x_r/2`` (8,): half the relative rotation and translation.")
    J_r_half = _TickView(_jacobian("x_r_half"), "Exact Jacobian of ``x_r/2`` (8×n).")
    x_a = _TickView(_value("x_a"), "Absolute pose ``x_a = x2 x_r/2`` (8,), eq. (3).")
    J_a = _TickView(_jacobian("x_a"), "Exact absolute-pose Jacobian ``H⁺₈(x2) J_{x_r/2} + H⁻₈(x_r/2) J2`` (8×n).")

    # --- primitives' raw quantities (Lemmas 1–5) ----------------------------------
    # (each pair is computed together, whichever of the two is asked for first)
    def _relative(self) -> None:
        if self.tick is not None:
            self.relative_translation, self.relative_translation_jacobian = _PR(*self.tick), _JPR(*self.tick)
        else:
            self.relative_translation, self.relative_translation_jacobian = _translation(self.x_r, self.J_r)

    def _absolute(self) -> None:
        if self.tick is not None:
            self.absolute_translation, self.absolute_translation_jacobian = _PA(*self.tick), _JPA(*self.tick)
        else:  # x_a raises: x_r/2 is not unique
            self.absolute_translation, self.absolute_translation_jacobian = _translation(self.x_a, self.J_a)

    @_cached
    def relative_translation(self) -> np.ndarray:
        """``p_r = 2 D(x_r) P(x_r)*`` as a pure quaternion (4,) [m], in hand-2's frame."""
        self._relative()
        return self.relative_translation

    @_cached
    def relative_translation_jacobian(self) -> np.ndarray:
        """Lemma 2: ``J_pr = 2 H⁻₄(P(x_r)*) J_D + 2 H⁺₄(D(x_r)) C4 J_P`` (4×n)."""
        self._relative()
        return self.relative_translation_jacobian

    @_cached
    def absolute_translation(self) -> np.ndarray:
        """``p_a = 2 D(x_a) P(x_a)*`` (4,) [m], in the world frame."""
        self._absolute()
        return self.absolute_translation

    @_cached
    def absolute_translation_jacobian(self) -> np.ndarray:
        """Lemma 5 (4×n), on the exact ``J_a``."""
        self._absolute()
        return self.absolute_translation_jacobian



class CdtsTracker:
    """Computes the CDTS tick after tick, keeping ``x_r`` on a continuous branch.

    Unit dual quaternions double-cover SE(3): ``x_r`` and ``−x_r`` are the same pose, but
    ``x_r/2`` (so ``x_a``) differs by a half turn. The tracker flips ``x_r`` (and ``J_r``) so
    that ``vec(x_r) · vec(x_r,prev) ≥ 0``; the first tick picks ``P(x_r)₀ ≥ 0``.
    """

    def __init__(self) -> None:
        self._prev: np.ndarray | None = None

    def reset(self, x_r_prev: np.ndarray | None = None) -> None:
        """Forget the branch (or seed it with a known ``x_r``)."""
        self._prev = None if x_r_prev is None else np.array(x_r_prev, dtype=np.float64).reshape(8)

    def update(self, arms: ArmPoses) -> Cdts:
        """The CDTS of given arm poses, with ``x_r`` on the tracked branch (one compiled call)."""
        return self._cdts(*_tick(arms.x1, arms.x2, arms.J1, arms.J2, *self._reference()))

    def track(self, robot: Robot, theta: np.ndarray) -> Cdts:
        """The CDTS at Θ [rad]: ``update(arm_poses(robot, theta))`` with the DQ kinematics and the
        CDTS in one compiled call after Pinocchio's (same numbers)."""
        return self.from_pinocchio(*pinocchio_terms(robot, theta))

    def from_pinocchio(self, k: KinematicsPlan, xq1: np.ndarray, xq2: np.ndarray, J6_1: np.ndarray,
                       J6_2: np.ndarray) -> Cdts:
        """:meth:`track` after Pinocchio: from :func:`cdtsqp.robot.kinematics.pinocchio_terms`' output."""
        return self._cdts(*_track(xq1, xq2, J6_1, J6_2, k.LT, FA, FB, *self._reference()))

    @property
    def reference(self) -> np.ndarray | None:
        """The x_r the next tick's branch is chosen against (None before the first tick)."""
        return self._prev

    def _reference(self) -> tuple[np.ndarray, bool]:
        ref = self._prev
        return (_NO_REF, False) if ref is None else (ref, True)

    def _cdts(self, ok: bool, v: np.ndarray, Js: np.ndarray) -> Cdts:
        self._prev = x_r = _XR(v, Js)
        if ok:
            return Cdts.from_tick(v, Js)
        return Cdts(ArmPoses(_X1(v, Js), _X2(v, Js), _J1(v, Js), _J2(v, Js)), x_r, _JR(v, Js))  # x_r/2 is not unique



_NO_REF = np.zeros(8)



def cdts(arms: ArmPoses, x_r_ref: np.ndarray | None = None) -> Cdts:
    """One-off CDTS (branch chosen against ``x_r_ref``, or with ``P(x_r)₀ ≥ 0``)."""
    tracker = CdtsTracker()
    tracker.reset(x_r_ref)
    return tracker.update(arms)
