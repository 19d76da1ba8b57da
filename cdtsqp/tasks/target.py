"""A task's target as written in a spec or sent at runtime: which fields a task type takes.

The fields are shared by every task type (a position, a rotation, a distance, joints, a value);
each task type says which it needs (:meth:`cdtsqp.tasks.base.Task.check_target`) and turns them
into its coefficients (:meth:`~cdtsqp.tasks.base.Task.from_spec`, ``with_target``).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from cdtsqp import dq

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Vec4 = Annotated[list[float], Field(min_length=4, max_length=4)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
FIELDS = ("position", "quaternion", "rpy", "distance", "joints", "value")


class Target(BaseModel):
    """A task's target. Which fields apply depends on the task type (``Task.check_target``)."""

    model_config = ConfigDict(extra="forbid")
    position: Vec3 | None = Field(None, description="translation [m] (x, y, z)")
    quaternion: Vec4 | None = Field(None, description="unit quaternion (w, x, y, z)")
    rpy: Vec3 | None = Field(None, description="roll, pitch, yaw [rad]: R = Rz(yaw) Ry(pitch) Rx(roll)")
    distance: Positive | None = Field(None, description="distance between the hands [m]")
    joints: dict[str, float] | Literal["home", "start"] | None = Field(
        None, description="posture target: joint name -> [rad] (others keep home), or 'home'/'start'")
    value: Positive | None = Field(None, description="manipulability target [task-matrix units]")
    relative: bool = Field(False, description="target given relative to the value at the start: "
                                              "translations/distances add, rotations compose on the right")

    @field_validator("quaternion")
    @classmethod
    def _unit(cls, q: list[float] | None) -> list[float] | None:
        if q is not None and abs(sum(v * v for v in q) ** 0.5 - 1.0) > 1e-6:
            raise ValueError("a unit quaternion (w, x, y, z) with norm 1 (±1e-6)")
        return q

    def given(self) -> set[str]:
        """The value fields that are set (``relative`` aside)."""
        return {k for k in FIELDS if getattr(self, k) is not None}

    def rotation(self) -> np.ndarray:
        """The unit quaternion this target gives (identity when it gives none)."""
        if self.quaternion is not None:
            return np.asarray(self.quaternion, dtype=float) / np.linalg.norm(self.quaternion)
        if self.rpy is not None:
            return dq.quat_from_rpy(*self.rpy)
        return np.array([1.0, 0, 0, 0])

    def numbers(self) -> list[float]:
        """Every number in the target (for finiteness checks of runtime targets)."""
        out: list[float] = []
        for name in ("position", "quaternion", "rpy"):
            out += list(getattr(self, name) or [])
        out += [v for v in (self.distance, self.value) if v is not None]
        if isinstance(self.joints, dict):
            out += list(self.joints.values())
        return out
