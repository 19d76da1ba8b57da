"""A task's target as written in a spec or sent at runtime: which fields a task type takes.

The fields are shared by every task type (a position, a rotation, a distance, joints, a value);
each task type says which it needs (:meth:`cdtsqp.tasks.base.Task.check_target`) and turns them
into its coefficients (:meth:`~cdtsqp.tasks.base.Task.from_spec`, ``with_target``).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from cdtsqp import dq
from cdtsqp.data.numbers import WORKSPACE_M, TargetAngle, TargetCoordinate, TargetNumber
from cdtsqp.tasks.trajectory_spec import CircleSpec, Waypoint, check_waypoint_times

Vec3 = Annotated[list[TargetCoordinate], Field(min_length=3, max_length=3)]
Vec4 = Annotated[list[TargetNumber], Field(min_length=4, max_length=4)]
Rpy = Annotated[list[TargetAngle], Field(min_length=3, max_length=3)]
Positive = Annotated[float, Field(strict=True, gt=0, allow_inf_nan=False)]
Distance = Annotated[float, Field(strict=True, gt=0, le=WORKSPACE_M, allow_inf_nan=False)]
FIELDS = ("position", "quaternion", "rpy", "distance", "joints", "value")
TRAJECTORY_FIELDS = ("waypoints", "samples", "circle")  # a time-varying target (tasks/trajectory_spec.py)


class Target(BaseModel):
    """A task's target. Which fields apply depends on the task type (``Task.check_target``).

    Numbers are strict (no bool, no string) and range-checked when finite; a NaN or inf is refused
    by the spec loader (naming the field) and answered NON_FINITE by the service."""

    model_config = ConfigDict(extra="forbid")
    position: Vec3 | None = Field(
        None, description=f"translation [m] (x, y, z), each within ±{WORKSPACE_M:g} m (the workspace bound)")
    quaternion: Vec4 | None = Field(None, description="unit quaternion (w, x, y, z)")
    rpy: Rpy | None = Field(None, description="roll, pitch, yaw [rad], each within ±2π: "
                                              "R = Rz(yaw) Ry(pitch) Rx(roll)")
    distance: Distance | None = Field(None, description=f"distance between the hands [m], at most {WORKSPACE_M:g} m")
    joints: dict[str, TargetNumber] | Literal["home", "start", "center"] | None = Field(
        None, description="posture target: joint name -> [rad] (others keep home), or 'home'/'start'/'center' (the range centres)")
    value: Positive | None = Field(None, description="manipulability target [task-matrix units]")
    relative: bool = Field(False, description="target given relative to the value at the start: "
                                              "translations/distances add, rotations compose on the right")
    waypoints: list[Waypoint] | None = Field(
        None, min_length=1, description="a trajectory: waypoints {t [s], and the value fields of the task}, "
                                        "t increasing strictly (docs/design.md §4.1)")
    samples: str | None = Field(None, description="a trajectory: CSV file of rows t, coefficients "
                                                  "(relative to the spec; docs/design.md §4.1)")
    circle: CircleSpec | None = Field(None, description="a periodic circle through the start value "
                                                        "(relative: true), orientation held")
    rate: list[TargetNumber] | None = Field(
        None, max_length=8, description="the service's feed-forward: ḣ_des, the rate of this constant "
                                        "target's coefficients [unit/s] (8 for a pose, 4 for an orientation or a "
                                        "translation, 1 for a squared distance), held until the next set_targets")
    timing: Literal["quintic", "linear"] = Field(
        "quintic", description="between waypoints or samples: quintic (minimum jerk, at rest at each) or linear")

    @field_validator("quaternion")
    @classmethod
    def _unit(cls, q: list[float] | None) -> list[float] | None:
        if q is not None and all(math.isfinite(v) for v in q) and abs(sum(v * v for v in q) ** 0.5 - 1.0) > 1e-6:
            raise ValueError("a unit quaternion (w, x, y, z) with norm 1 (±1e-6)")
        return q

    @field_validator("waypoints")
    @classmethod
    def _times(cls, w: list[Waypoint] | None) -> list[Waypoint] | None:
        check_waypoint_times(w)
        for i, p in enumerate(w or ()):
            q = p.quaternion
            if q is not None and all(math.isfinite(v) for v in q) and abs(sum(v * v for v in q) ** 0.5 - 1.0) > 1e-6:
                raise ValueError(f"waypoints[{i}].quaternion: a unit quaternion (w, x, y, z) with norm 1 (±1e-6)")
        return w

    def given(self) -> set[str]:
        """The value, trajectory and rate fields that are set (``relative``, ``timing`` aside)."""
        return {k for k in FIELDS + TRAJECTORY_FIELDS + ("rate",) if getattr(self, k) is not None}

    def trajectory(self) -> str | None:
        """Which trajectory field is set (waypoints, samples, circle), or None for a constant target."""
        return next((k for k in TRAJECTORY_FIELDS if getattr(self, k) is not None), None)

    def rotation(self) -> np.ndarray:
        """The unit quaternion this target gives (identity when it gives none)."""
        if self.quaternion is not None:
            return np.asarray(self.quaternion, dtype=float) / np.linalg.norm(self.quaternion)
        if self.rpy is not None:
            return dq.quat_from_rpy(*self.rpy)
        return np.array([1.0, 0, 0, 0])

    def non_finite(self) -> str | None:
        """The first NaN/inf field of this target (``rpy[1]``), or None when every number is finite."""
        for name in ("position", "quaternion", "rpy"):
            for i, v in enumerate(getattr(self, name) or []):
                if not math.isfinite(v):
                    return f"{name}[{i}] = {v}"
        for name in ("distance", "value"):
            v = getattr(self, name)
            if v is not None and not math.isfinite(v):
                return f"{name} = {v}"
        if isinstance(self.joints, dict):
            for j, v in self.joints.items():
                if not math.isfinite(v):
                    return f"joints.{j} = {v}"
        for i, w in enumerate(self.waypoints or ()):
            for name in ("position", "quaternion", "rpy"):
                for k, v in enumerate(getattr(w, name) or []):
                    if not math.isfinite(v):
                        return f"waypoints[{i}].{name}[{k}] = {v}"
        for k, v in enumerate(self.rate or []):
            if not math.isfinite(v):
                return f"rate[{k}] = {v}"
        return None

    def numbers(self) -> list[float]:
        """Every number in the target (for finiteness checks of runtime targets)."""
        out: list[float] = []
        for name in ("position", "quaternion", "rpy"):
            out += list(getattr(self, name) or [])
        out += [v for v in (self.distance, self.value) if v is not None]
        if isinstance(self.joints, dict):
            out += list(self.joints.values())
        for w in self.waypoints or ():
            for name in ("position", "quaternion", "rpy"):
                out += list(getattr(w, name) or [])
        return out + list(self.rate or [])
