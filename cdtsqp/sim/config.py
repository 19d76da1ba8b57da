"""Typed simulator specs: the ``sim:`` block of a task spec, a union discriminated on ``type``.

Parsed and validated once, before anything runs (docs/design.md §1.1). ``{type: kinematic}`` needs no
parameters; ``{type: mujoco, ...}`` carries the timestep, actuation override, measurement noise,
disturbances and offscreen rendering.
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal, Mapping, Union

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    model_validator,
)

from cdtsqp.data.numbers import Finite, StrictInt
from cdtsqp.errors import SpecError

# Every float is strict (a number, not a bool or a string) and finite (no .nan/.inf): data/numbers.py.
NonNegativeFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]
PositiveFloat = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
PositiveInt = Annotated[int, Field(strict=True, gt=0)]
NOISE_MAX = 1.0  # [rad] a measurement noise std above this is no measurement
FORCE_MAX = 1e4  # [N] per component of a push
TIMESTEP_MIN, TIMESTEP_MAX = 1e-6, 0.1  # [s] MuJoCo step

# A gain given once for every joint or as {joint name: value}, as in the robot descriptor.
PerJoint = Union[NonNegativeFloat, dict[str, NonNegativeFloat]]
# A torque limit b (meaning [-b, b]) or [lo, hi], once or per joint.
ForceRange = Union[PositiveFloat, tuple[Finite, Finite]]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ActuationConfig(_Strict):
    """How the simulated joints are driven: each field set here replaces the descriptor's.

    type: ``position`` (servo on the integrated command q_cmd, NAO's mode) or ``velocity``.
    kp: servo stiffness  # [N·m/rad], position mode only
    kv: gain on the velocity error  # [N·m·s/rad]; position mode default: critically damped
    forcerange: actuator torque limit per joint  # [N·m], None = unlimited
    """

    type: Literal["position", "velocity"] | None = None
    kp: PerJoint | None = None
    kv: PerJoint | None = None
    forcerange: ForceRange | dict[str, ForceRange] | None = None


class NoiseConfig(_Strict):
    """Gaussian noise added to every measured joint position."""

    std: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=NOISE_MAX)]  # [rad], at most 1 rad


Force = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-FORCE_MAX, le=FORCE_MAX)]


class PushConfig(_Strict):
    """A constant force on a body's centre of mass during a time window."""

    body: str
    force: tuple[Force, Force, Force]  # [N], world frame, each component within ±1e4 N
    start: NonNegativeFloat = 0.0  # [s]
    duration: PositiveFloat  # [s]


class PayloadConfig(_Strict):
    """A box tray carried between the two hand frames, grasped at reset (mujoco_sim.py, docs/design.md §6.1).

    grasp: ``rigid`` welds a free box to both hands: a closed chain that fixes the hands' relative
        pose, so only a task that holds it can move the tray (a box squeezed between grippers).
        ``carried``: the hands carry the tray's weight and inertia (half each, fixed a third of the
        way from each hand to the tray's centre) without the closed chain, so a task that moves the hands' relative
        translation (the paper's 9-DOF tray task, whose null space spreads the hands) can carry
        it; the force the tray would transmit between the hands is not modelled.
    """

    mass: PositiveFloat = Field(description="the tray's mass [kg]")
    size: tuple[PositiveFloat, PositiveFloat, PositiveFloat] = Field(
        (0.06, 0.12, 0.005), description="the box's half sizes [m]")
    grasp: Literal["rigid", "carried"] = Field(
        "rigid", description="rigid: welded to both hands (a closed chain that holds their relative pose); "
        "carried: half the weight and inertia on each hand, no closed chain (docs/design.md §6.1)")


class DisturbanceConfig(_Strict):
    push: PushConfig | None = None
    payload: PayloadConfig | None = None

    @model_validator(mode="after")
    def _some(self) -> "DisturbanceConfig":
        if self.push is None and self.payload is None:
            raise ValueError("give 'push' and/or 'payload'")
        return self


class RenderConfig(_Strict):
    """Offscreen PNG frames, one every ``every`` control ticks."""

    width: Annotated[int, Field(strict=True, ge=16, le=4096)] = 640  # [px]
    height: Annotated[int, Field(strict=True, ge=16, le=4096)] = 480  # [px]
    every: PositiveInt = 10  # [ticks]


class KinematicSimConfig(_Strict):
    """Pure integration ``Θ += q̇ dt`` with joint ranges as rigid stops."""

    type: Literal["kinematic"] = "kinematic"


class MujocoSimConfig(_Strict):
    """Rigid-body simulation of the robot's own MJCF with servos, gravity and soft stops.

    timestep: MuJoCo step [s]; every control dt must be a whole multiple of it. ``"model"``
        takes the MJCF's ``<option timestep>`` (NAO's 2 ms does not divide a 5 ms tick).
    stop_tol: a joint driven into its stop counts as at it within this distance of the range
        [rad] (MuJoCo's stops are soft and gravity sags the servos, see mujoco_sim.py).
    """

    type: Literal["mujoco"]
    timestep: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=TIMESTEP_MIN, le=TIMESTEP_MAX)] | Literal[
        "model"] = 0.001  # [s], within [1e-6, 0.1] s
    actuation: ActuationConfig | None = None
    noise: NoiseConfig | None = None
    seed: StrictInt = 0
    disturbance: DisturbanceConfig | None = None
    render: RenderConfig | None = None
    stop_tol: PositiveFloat = 0.01  # [rad]


SimConfig = Annotated[Union[KinematicSimConfig, MujocoSimConfig], Field(discriminator="type")]
_ADAPTER: TypeAdapter = TypeAdapter(SimConfig)


def parse_sim_config(
    data: Mapping[str, Any] | KinematicSimConfig | MujocoSimConfig,
    source: str = "sim config",
    prefix: str = "simulator",
) -> KinematicSimConfig | MujocoSimConfig:
    """Validate a ``sim:`` mapping; errors name the file (``source``) and the dotted field."""
    if isinstance(data, (KinematicSimConfig, MujocoSimConfig)):
        return data
    try:
        return _ADAPTER.validate_python(data)
    except ValidationError as err:
        errors = err.errors()
        loc = _clean_loc(errors[0]["loc"], data)
        # a union field fails once per member: join the alternatives of the same field
        msgs = [e["msg"] for e in errors if _clean_loc(e["loc"], data) == loc]
        expected = " or ".join(dict.fromkeys(msgs))
        if errors[0]["type"] in ("union_tag_invalid", "union_tag_not_found"):
            expected = "type: kinematic or type: mujoco"
        got = errors[0].get("input")
        field = ".".join([prefix, *loc]) if prefix else ".".join(loc)
        raise SpecError(source, field, expected, None if isinstance(got, Mapping) else repr(got)) from None


_TYPE_TAG = re.compile(r"^(float|int|str|bool|list|dict)$|[-\[]")


def _clean_loc(loc: tuple, data: Any) -> list[str]:
    """Field path without pydantic's union-member tags (``mujoco``, ``constrained-float``...)."""
    parts = [str(p) for p in loc]
    if parts and isinstance(data, Mapping) and parts[0] == data.get("type"):
        parts = parts[1:]
    return [p for p in parts if not _TYPE_TAG.search(p)]
