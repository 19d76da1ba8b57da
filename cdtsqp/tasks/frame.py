"""Tasks on one hand or on any frame of the model: the pose, orientation and translation of
arm 1's end-effector ``x1``, arm 2's ``x2`` (DQ Robotics' single-arm primitives) or a named frame,
with the error and priority machinery of every primitive task (docs/design.md §4).

- ``arm1_pose`` / ``arm2_pose``: ``x1`` / ``x2`` and ``J1`` / ``J2`` (8 rows, dof 6), invariant error;
- ``arm1_orientation`` / ``arm2_orientation``: ``P(x)``, the upper 4 rows (dof 3), invariant error;
- ``arm1_translation`` / ``arm2_translation``: ``p = 2 D(x) P(x)*`` [m], world frame, with
  ``J_p = 2 H⁺₄(D) C4 J_P + 2 H⁻₄(P*) J_D`` (Lemma 2 applied to one hand; dof 3);
- ``frame_pose`` / ``frame_orientation`` / ``frame_translation``: the same of the spec's
  ``frame:`` (any Pinocchio frame: a body, joint, site or link), from its own kinematics
  (cdtsqp/robot/frames.py), evaluated in Python (no compiled plan).

The hands' poses and orientations run in the compiled level kernel (they read ``x1``, ``x2`` of
the tick arrays); the translations and frames on the Python path of docs/design.md §1.2.
"""

from __future__ import annotations

import numpy as np

from cdtsqp import dq
from cdtsqp.cdts.primitives import Primitive
from cdtsqp.cdts.space import Cdts
from cdtsqp.robot.frames import FrameKinematics
from cdtsqp.tasks.base import BuildContext
from cdtsqp.tasks.primitive import PrimitiveTask

_SHAPE = {"pose": (8, 6), "orientation": (4, 3), "translation": (4, 3)}  # rows, dof
_UNIT = {"pose": "1", "orientation": "1", "translation": "m"}


def translation_and_jacobian(x: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``p = 2 D P*`` (4,) [m] of a pose and ``J_p = 2 H⁺₄(D) C4 J_P + 2 H⁻₄(P*) J_D`` (4, n)."""
    P, D = x[:4], x[4:]
    p = 2.0 * dq.qmul(D, dq.qconj(P))
    Jp = 2.0 * (dq.hplus4(D) @ dq.C4) @ J[:4] + 2.0 * dq.hminus4(dq.qconj(P)) @ J[4:]
    p[0] = 0.0  # a pure quaternion (drop round-off)
    Jp[0] = 0.0
    return p, Jp


def _cut(kind: str, x: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if kind == "pose":
        return x, J
    if kind == "orientation":
        return x[:4], J[:4]
    return translation_and_jacobian(x, J)


class HandPrimitive(Primitive):
    """The pose, orientation or translation of end-effector ``arm`` (1 or 2) at this tick."""

    def __init__(self, arm: int, kind: str):
        self.arm, self.kind = arm, kind
        self.name = f"arm{arm}_{kind}"
        self.size, self.dof = _SHAPE[kind]
        self.unit = _UNIT[kind]
        self.reads = f"x{arm}" if kind != "translation" else None  # translations: Python path

    def value_and_jacobian(self, c: Cdts) -> tuple[np.ndarray, np.ndarray]:
        x, J = (c.x1, c.J1) if self.arm == 1 else (c.x2, c.J2)
        return _cut(self.kind, x, J)


class FramePrimitive(Primitive):
    """The pose, orientation or translation of a named model frame, at Θ (not from the CDTS)."""

    def __init__(self, kinematics: FrameKinematics, kind: str):
        self.kinematics, self.kind = kinematics, kind
        self.name = f"frame_{kind}"
        self.size, self.dof = _SHAPE[kind]
        self.unit = _UNIT[kind]
        self.reads = None

    def at(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return _cut(self.kind, *self.kinematics.at(theta))

    def value_and_jacobian(self, c: Cdts) -> tuple[np.ndarray, np.ndarray]:
        raise TypeError("a frame primitive is evaluated at Θ: FramePrimitive.at(theta)")


class _Maker:
    """A primitive's kind (what check_target reads) and how to build it (``maker()``)."""

    def __init__(self, kind: str, arm: int | None = None):
        self.kind, self.arm = kind, arm

    def __call__(self) -> HandPrimitive:
        if self.arm is None:
            raise TypeError("a frame primitive needs the robot and the frame: FrameTask.make_primitive")
        return HandPrimitive(self.arm, self.kind)


class HandTask(PrimitiveTask):
    """A primitive task on one hand: ``arm1_pose``, ``arm2_translation``, …"""

    spec_names = tuple(f"arm{a}_{k}" for a in (1, 2) for k in _SHAPE)
    primitive_types = {f"arm{a}_{k}": _Maker(k, a) for a in (1, 2) for k in _SHAPE}


class FrameTask(PrimitiveTask):
    """A primitive task on any named frame (spec: ``frame: <name>``): ``frame_pose``, …"""

    spec_names = tuple(f"frame_{k}" for k in _SHAPE)
    primitive_types = {f"frame_{k}": _Maker(k) for k in _SHAPE}

    def with_target(self, target, ctx: BuildContext) -> FrameTask:
        return super().with_target(target, ctx._replace(frame=self.frame))

    @property
    def frame(self) -> str:
        return self.primitive.kinematics.frame

    def value_and_jacobian(self, c: Cdts, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.primitive.at(theta)

    @classmethod
    def make_primitive(cls, spec_name: str, ctx: BuildContext) -> Primitive:
        field = ctx.field.rsplit(".target", 1)[0] + ".frame"
        if ctx.frame is None:
            raise ctx.error(ctx.source, field, f"the name of a frame of the model for a {spec_name} task")
        kin = FrameKinematics(ctx.robot, ctx.frame, ctx.source, field)
        return FramePrimitive(kin, spec_name.split("_", 1)[1])

    @classmethod
    def start_value(cls, prim: Primitive, ctx: BuildContext) -> np.ndarray:
        return prim.at(ctx.theta0)[0]
