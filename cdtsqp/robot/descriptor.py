"""The robot descriptor (YAML) schema, validated by pydantic.

A descriptor names a model file (MJCF or URDF, or ``PACKAGE:ROBOT``), the two arms (joints,
end-effector frame), the home pose, limit overrides, the world placement of the model root and,
optionally, how a simulator should actuate the joints and what MuJoCo needs for a URDF (``mujoco``:
a compiled MJCF, contact exclusions, a camera). This module checks only the *shape* of the file; checks
against the model (joint names, frames, limits) live in :mod:`cdtsqp.robot.model`.
Every problem becomes a :class:`~cdtsqp.errors.RobotError` naming the file and the field path
(``arms[1].joints[3]``, ``limits.velocity.LWristYaw``).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from cdtsqp.data import numbers as _num
from cdtsqp.data.yaml_io import load_yaml
from cdtsqp.errors import RobotError

# Strict (no bool, no string) and finite numbers; bounds: cdtsqp/data/numbers.py.
Finite, Positive, NonNegative, Coordinate = _num.Finite, _num.Positive, _num.NonNegative, _num.Coordinate
Pair = tuple[Finite, Finite]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ArmSpec(_Strict):
    """One arm: its joints in order (root to tip) and its end-effector frame."""

    name: str = Field(min_length=1)
    joints: list[str] = Field(min_length=1)
    end_effector: str = Field(min_length=1)  # MJCF site, URDF link, or any pinocchio frame


class LimitsSpec(_Strict):
    """Overrides of the model's limits, by joint name."""

    position: dict[str, Pair] = {}  # [rad] (lo, hi)
    velocity: dict[str, Positive] = {}  # [rad/s]


class BaseSpec(_Strict):
    """World placement of the model root."""

    position: tuple[Coordinate, Coordinate, Coordinate] = (0.0, 0.0, 0.0)  # [m], each within ±10 m
    rpy: tuple[Finite, Finite, Finite] = (0.0, 0.0, 0.0)  # [rad] roll, pitch, yaw (R = Rz Ry Rx)


ForceRange = Positive | Pair  # [N·m] a bound b (meaning [-b, b]) or [lo, hi]


class ActuationSpec(_Strict):
    """How a simulator drives the joints: one global value or one value per joint name."""

    type: Literal["position", "velocity"]
    kp: Positive | dict[str, Positive] | None = None  # [N·m/rad] position servo stiffness
    kv: NonNegative | dict[str, NonNegative] | None = None  # [N·m·s/rad] damping / velocity gain
    forcerange: ForceRange | dict[str, ForceRange] | None = None  # [N·m]

    @model_validator(mode="after")
    def _gains(self) -> ActuationSpec:
        if self.type == "position" and self.kp is None:
            raise ValueError("kp [N·m/rad] for a position actuation")
        if self.type == "velocity" and self.kv is None:
            raise ValueError("kv [N·m·s/rad] for a velocity actuation")
        return self


class CameraSpec(_Strict):
    """The free camera of MuJoCo's rendered frames (``simulator.render``)."""

    azimuth: Finite = 150.0  # [deg] 180 looks along -x
    elevation: Finite = -20.0  # [deg]
    distance: NonNegative = 0.0  # [m], 0 = from the model's extent
    lookat: tuple[Coordinate, Coordinate, Coordinate] | None = None  # [m] world point; None = the robot's centre of mass


class MujocoSpec(_Strict):
    """What the MuJoCo simulator needs beyond ``model`` (written by ``cdtsqp robots add`` for a URDF)."""

    model: str | None = None  # the file MuJoCo loads (MJCF, or a URDF it reads), relative to the descriptor; None = ``model``
    exclude: list[tuple[str, str]] = []  # body pairs whose contacts are switched off
    camera: CameraSpec | None = None


class Descriptor(_Strict):
    """A whole descriptor file."""

    name: str = Field(min_length=1)
    description: str = ""
    model: str = Field(min_length=1)  # path relative to the descriptor file
    arms: list[ArmSpec]
    home: list[Finite] | dict[str, Finite]  # [rad] in Θ order, or by joint name
    limits: LimitsSpec = LimitsSpec()
    base: BaseSpec | None = None
    actuation: ActuationSpec | None = None
    mujoco: MujocoSpec | None = None

    @field_validator("arms")
    @classmethod
    def _two(cls, v: list[ArmSpec]) -> list[ArmSpec]:
        if len(v) != 2:
            raise ValueError(f"exactly two arms (arm 1 then arm 2), got {len(v)}")
        return v


_MODELS: dict[tuple, type[BaseModel]] = {
    (): Descriptor, ("arms", int): ArmSpec, ("limits",): LimitsSpec,
    ("base",): BaseSpec, ("actuation",): ActuationSpec, ("mujoco",): MujocoSpec, ("mujoco", "camera"): CameraSpec,
}
# Pydantic adds the branch of a union to the error location ("list[float]", "function-after[...]").
_BRANCH = re.compile(r"^(list|dict|tuple|float|int|str|bool|function-\w+|constrained-\w+|literal)\b|\[")


def field_path(loc: tuple) -> str:
    """Pydantic location -> ``arms[1].joints[3]`` (union branch labels dropped)."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif not _BRANCH.search(part):
            out += ("." if out else "") + part
    return out


def _expected(err: dict[str, Any]) -> str:
    kind, msg, loc = err["type"], err["msg"], tuple(p for p in err["loc"] if not (isinstance(p, str) and _BRANCH.search(p)))
    if kind == "missing":
        return "this field (it is required)"
    if kind == "extra_forbidden":
        parent = tuple(int if isinstance(p, int) else p for p in loc[:-1])
        known = _MODELS.get(parent)
        return "no such field" + (f"; known fields: {', '.join(known.model_fields)}" if known else "")
    if kind == "value_error":
        return msg.removeprefix("Value error, ")
    return msg.removeprefix("Input should be ")


def _short(x: Any, width: int = 80) -> str:
    s = repr(x)
    return s if len(s) <= width else s[: width - 3] + "..."


def parse_descriptor(raw: Any, source: Path) -> Descriptor:
    """Validate an already-loaded YAML document; raise RobotError(source, field, expected)."""
    if not isinstance(raw, dict):
        raise RobotError(str(source), "", "a YAML mapping with fields name, model, arms, home, ...",
                         got=type(raw).__name__)
    try:
        return Descriptor.model_validate(raw)
    except ValidationError as e:
        errs = e.errors(include_url=False)
        # A union reports every branch; a type mismatch of a branch the input did not take is noise.
        # (The mismatch is at the branch itself, loc ending in its label; one inside it is real.)
        real = [x for x in errs if not (x["type"].endswith("_type") and x["loc"] and isinstance(x["loc"][-1], str)
                                        and _BRANCH.search(x["loc"][-1]))]
        errs = real or errs
        first = errs[0]
        expected = _expected(first)
        if len(errs) > 1:
            others = ", ".join(field_path(x["loc"]) or "(top level)" for x in errs[1:4])
            expected += f" (and {len(errs) - 1} more problem(s): {others}{', ...' if len(errs) > 4 else ''})"
        got = None if first["type"] in ("missing", "value_error") else _short(first.get("input"))
        raise RobotError(str(source), field_path(first["loc"]), expected, got=got) from None


def schema() -> dict[str, Any]:
    """JSON Schema of a descriptor (``cdtsqp schema --descriptor``)."""
    return Descriptor.model_json_schema()


def read_descriptor(path: Path) -> Descriptor:
    """Read and validate a descriptor YAML file."""
    raw = load_yaml(path, RobotError, "descriptor YAML file").data  # limits: cdtsqp/data/yaml_io.py
    return parse_descriptor(raw, path)
