"""The ``constraints:`` list of a spec: velocity-damper inequalities (docs/design.md §5.7).

Each entry has a ``name``, a ``kind``, its bodies or primitive, its bounds [m] or [rad], ``eta``
η [1/s] and ``influence`` (active while the margin is below it) [m] or [rad]. Kinds:

- ``arm_arm``: every capsule of arm 1 against every capsule of arm 2, ``d ≥ d_safe``;
- ``arm_body``: the arms' capsules against the robot's body (capsules on no arm joint: torso,
  head, the Panda's bases); ``body`` names some of them (default: all);
- ``arm_scene``: the arms' capsules against world ``planes`` (``nᵀx ≥ offset``) and axis-aligned
  ``boxes`` (``center``, ``half_sizes``);
- ``relative_distance``: ``min ≤ ‖p_r‖ ≤ max``;
- ``absolute_position``: ``p_a`` above ``planes`` and/or inside ``box``;
- ``absolute_orientation``: the absolute frame's ``axis`` within ``angle`` of the world
  ``direction`` (a cone).

``arms`` (arm names, default both) and ``geoms`` / ``exclude`` (capsule names of the model)
choose the capsules. Names are checked against the robot when the scenario is built (SpecError
naming file and field). Only QP controllers enforce constraints; the closed form ignores them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from cdtsqp.data import numbers as _num
from cdtsqp.errors import InputError, SpecError
from cdtsqp.limits.bodies import Capsule, robot_capsules
from cdtsqp.limits.cdts_bounds import AbsoluteOrientationCone, AbsolutePositionBound, RelativeDistanceBound
from cdtsqp.limits.collision import CapsulePairs, CapsuleScene
from cdtsqp.limits.damper import Damper, DistanceConstraint
from cdtsqp.robot.model import Robot

Vec3 = Annotated[list[_num.Coordinate], Field(min_length=3, max_length=3)]
KINDS = ("arm_arm", "arm_body", "arm_scene", "relative_distance", "absolute_position", "absolute_orientation")
_FIELDS = {  # the optional fields each kind takes
    "arm_arm": {"d_safe", "geoms", "exclude"},
    "arm_body": {"d_safe", "arms", "geoms", "exclude", "body"},
    "arm_scene": {"d_safe", "arms", "geoms", "exclude", "planes", "boxes"},
    "relative_distance": {"min", "max"},
    "absolute_position": {"planes", "box"},
    "absolute_orientation": {"angle", "axis", "direction"},
}


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PlaneSpec(_Strict):
    """The half-space ``nᵀx ≥ offset`` in the world (n need not be unit; it is normalised)."""

    normal: Vec3 = Field(description="outward normal (the free side) [1]")
    offset: _num.Coordinate = Field(0.0, description="nᵀx on the plane, n normalised [m]")


class BoxSpec(_Strict):
    """An axis-aligned box in the world."""

    center: Vec3 = Field(description="[m]")
    half_sizes: Annotated[list[_num.Positive], Field(min_length=3, max_length=3)] = Field(description="[m]")


class ConstraintSpec(_Strict):
    """One inequality, enforced by QP controllers as a velocity damper ``ḋ ≥ −η (d − d_safe)``."""

    name: str = Field(description="unique constraint name")
    kind: Literal[KINDS] = Field(description=f"one of {', '.join(KINDS)}")
    eta: _num.Positive = Field(description="η, the approach rate of the damper [1/s] (η·dt < 1)")
    influence: _num.Positive = Field(description="active while the margin is below this [m] (angle: [rad])")
    d_safe: _num.NonNegative | None = Field(None, description="safe distance [m] (capsule kinds; default 0)")
    arms: list[str] | None = Field(None, description="arm names whose capsules are guarded (default both)")
    geoms: list[str] | None = Field(None, description="only these capsules of the arms (model geom names)")
    exclude: list[str] | None = Field(None, description="capsules (geom names) left out")
    body: list[str] | None = Field(None, description="arm_body: the body capsules (default every capsule "
                                                     "on no arm joint)")
    planes: list[PlaneSpec] | None = None
    boxes: list[BoxSpec] | None = None
    box: BoxSpec | None = Field(None, description="absolute_position: stay inside this box")
    min: _num.NonNegative | None = Field(None, description="relative_distance: d_min [m]")
    max: _num.Positive | None = Field(None, description="relative_distance: d_max [m]")
    angle: _num.Positive | None = Field(None, description="absolute_orientation: cone half-angle α [rad]")
    axis: Vec3 | None = Field(None, description="absolute_orientation: axis in the x_a frame (default z)")
    direction: Vec3 | None = Field(None, description="absolute_orientation: world direction (default z)")

    @model_validator(mode="after")
    def _fields_of_kind(self) -> ConstraintSpec:
        allowed = _FIELDS[self.kind]
        extra = [f for f in sorted(set(_FIELDS["arm_body"] | _FIELDS["arm_scene"] | {"box", "min", "max", "angle",
                                                                                    "axis", "direction"}))
                 if getattr(self, f) is not None and f not in allowed]
        if extra:
            raise ValueError(f"kind {self.kind} takes {', '.join(sorted(allowed))}; not {', '.join(extra)}")
        if self.kind == "relative_distance" and self.min is None and self.max is None:
            raise ValueError("relative_distance needs min and/or max [m]")
        if self.kind == "relative_distance" and self.min is not None and self.max is not None \
                and not self.min < self.max:
            raise ValueError("min < max")
        if self.kind == "arm_scene" and not (self.planes or self.boxes):
            raise ValueError("arm_scene needs planes and/or boxes")
        if self.kind == "absolute_position" and not (self.planes or self.box):
            raise ValueError("absolute_position needs planes and/or a box")
        if self.kind == "absolute_orientation" and self.angle is None:
            raise ValueError("absolute_orientation needs angle [rad]")
        return self


def _capsules(robot: Robot, cs: ConstraintSpec, path: Path, field: str) -> tuple[list[list[Capsule]], list[Capsule]]:
    """(capsules of each chosen arm, body capsules), names checked against the model."""
    caps, _ = robot_capsules(robot)
    names = {c.name for c in caps}
    for key in ("geoms", "exclude", "body"):
        for k, g in enumerate(getattr(cs, key) or []):
            if g not in names:
                raise SpecError(path, f"{field}.{key}[{k}]", f"a capsule or sphere of {robot.name}: "
                                f"{', '.join(sorted(names))}", repr(g))
    arms = [0, 1]
    if cs.arms is not None:
        arms = []
        for k, a in enumerate(cs.arms):
            if a not in robot.arm_names:
                raise SpecError(path, f"{field}.arms[{k}]", f"an arm of {robot.name}: {', '.join(robot.arm_names)}", repr(a))
            arms.append(robot.arm_names.index(a))
    keep = set(cs.geoms) if cs.geoms else None
    drop = set(cs.exclude or [])
    per_arm = [[c for c in caps if c.arm == a and (keep is None or c.name in keep) and c.name not in drop]
               for a in arms]
    want = set(cs.body) if cs.body else None
    body = [c for c in caps if c.arm < 0 and (want is None or c.name in want) and c.name not in drop]
    return per_arm, body


def build_constraint(robot: Robot, cs: ConstraintSpec, path: Path, field: str) -> DistanceConstraint:
    """The constraint object of one spec entry (SpecError naming ``field`` on any problem)."""
    try:
        return _build(robot, cs, path, field)
    except SpecError:
        raise
    except InputError as exc:
        raise SpecError(path, f"{field}.{exc.field}" if exc.field else field, exc.expected, exc.got) from None


def _build(robot: Robot, cs: ConstraintSpec, path: Path, field: str) -> DistanceConstraint:
    damper = Damper(cs.d_safe or 0.0, cs.eta, cs.influence)
    planes = [(np.array(p.normal, float), p.offset) for p in cs.planes or []]
    if cs.kind in ("arm_arm", "arm_body", "arm_scene"):
        per_arm, body = _capsules(robot, cs, path, field)
        arm_caps = [c for a in per_arm for c in a]
        if cs.kind == "arm_arm":
            pairs = [(a, b) for a in per_arm[0] for b in per_arm[1]]
        elif cs.kind == "arm_body":
            pairs = [(a, b) for a in arm_caps for b in body]
        else:
            pairs = None
        if (pairs is not None and not pairs) or (pairs is None and not arm_caps):
            raise SpecError(path, field, "at least one pair of capsules to guard (check arms, geoms, exclude, body)")
        if pairs is not None:
            return CapsulePairs(robot, cs.name, pairs, damper)
        boxes = [(np.array(b.center, float), np.eye(3), np.array(b.half_sizes, float), f"box{k}")
                 for k, b in enumerate(cs.boxes or [])]
        named = [(n, o, f"plane{k}") for k, (n, o) in enumerate(planes)]
        return CapsuleScene(robot, cs.name, arm_caps, damper, planes=named, boxes=boxes)
    if cs.kind == "relative_distance":
        return RelativeDistanceBound(cs.name, cs.min, cs.max, cs.eta, cs.influence)
    if cs.kind == "absolute_position":
        box = (np.array(cs.box.center, float), np.array(cs.box.half_sizes, float)) if cs.box else None
        return AbsolutePositionBound(cs.name, cs.eta, cs.influence, planes=planes, box=box)
    return AbsoluteOrientationCone(cs.name, cs.angle, cs.eta, cs.influence,
                                   axis=cs.axis or (0.0, 0.0, 1.0), direction=cs.direction or (0.0, 0.0, 1.0))


def build_constraints(robot: Robot, specs: list[ConstraintSpec], path: Path) -> list[DistanceConstraint]:
    """Every constraint of a spec (unique names; SpecError naming file and field)."""
    names = [c.name for c in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SpecError(path, "constraints", "unique constraint names", f"repeated: {', '.join(dup)}")
    return [build_constraint(robot, cs, path, f"constraints[{i}]") for i, cs in enumerate(specs)]
