"""The controller service's wire protocol: message models, status codes and MessagePack frames.

A robot (or ``cdtsqp run --via``) talks to ``cdtsqp serve`` over ZeroMQ: each request is one
MessagePack map in one frame, each reply likewise; every map has a ``type``. The models below
are the reference (docs/protocol.md explains them, docs/protocol.schema.json is generated from
them with ``python -m cdtsqp.service.protocol``). Values are SI: positions [rad], velocities [rad/s],
times [s], compute times [µs].

Numbers are validated strictly (no strings for numbers, no booleans for integers); NaN and ±inf
are answered with their own code (``NON_FINITE``) instead of a generic ``BAD_MESSAGE``: the
service looks for them in ``q``, ``t`` and ``targets`` before the models (:func:`non_finite_field`),
so a model that refuses NaN itself (a positive distance, a unit quaternion) cannot turn them into
``BAD_MESSAGE``. Finite values outside their bound (``WORKSPACE_M``, ``MAX_TIME_S``) get ``OUT_OF_RANGE``.
"""

from __future__ import annotations

import json
import math
import sys
from enum import IntEnum
from typing import Annotated, Any, Literal, Union

import msgpack
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter

from cdtsqp.scenario.spec import Target

#: Protocol version: a hello with a version not in SUPPORTED_VERSIONS is refused (VERSION_MISMATCH).
#: 2: set_targets (and a tick's targets) take trajectories (waypoints, circle) and a feed-forward
#: ``rate``; version 1 is its subset and still accepted.
PROTOCOL_VERSION = 2
SUPPORTED_VERSIONS = (1, 2)
#: Largest request frame the service decodes [bytes]; larger ones get FRAME_TOO_LARGE.
MAX_FRAME = 64 * 1024
#: Frames above this are never buffered: ZeroMQ drops the sender's connection (ZMQ_MAXMSGSIZE) [bytes].
HARD_FRAME_LIMIT = 32 * 1024 * 1024
#: Workspace bound [m]: a target position (or relative offset) or distance longer than this is refused
#: (OUT_OF_RANGE); no arm the service drives reaches that far, and squaring it stays finite.
WORKSPACE_M = 10.0
#: Largest other target number (quaternion/rpy/joint/manipulability values) accepted, in its unit.
MAX_TARGET_VALUE = 1e3
#: Largest |t| of a tick [s] (~31.7 years): recordings store time as int64 nanoseconds (limit ~9.2e9 s).
MAX_TIME_S = 1e9
#: Longest hello token [characters].
MAX_TOKEN = 256


class Status(IntEnum):
    """The status code of every reply. Below 10: a command was computed; 10 and above: an error,
    and the request changed no state."""

    OK = 0  # the controller's command
    FALLBACK = 1  # the solver failed: q̇ is the controller's configured fallback command
    SAFE_STOP = 2  # the control step failed or gave a non-finite value: q̇ = 0
    BAD_FRAME = 10  # not one MessagePack map (garbage bytes, wrong multipart layout, trailing data)
    FRAME_TOO_LARGE = 11  # request frame above MAX_FRAME bytes
    BAD_MESSAGE = 12  # a field is missing, unknown or of the wrong type
    UNKNOWN_TYPE = 13  # 'type' is not hello, tick, set_targets or bye
    VERSION_MISMATCH = 20  # hello: another protocol version
    ROBOT_MISMATCH = 21  # hello: robot name or joint names differ from the spec's
    UNKNOWN_CONTROLLER = 22  # hello: no such controller in the spec
    SERVICE_FULL = 23  # hello: as many sessions open as the service allows
    CLIENT_LIMIT = 24  # hello: this client (peer address) holds as many sessions as one client may
    RATE_LIMITED = 25  # hello: this client sent hellos faster than the service allows; retry later
    UNAUTHORIZED = 26  # hello: the service requires a token and this one is missing or wrong
    UNKNOWN_SESSION = 30  # no open session with this id (never opened, closed, or timed out)
    BAD_LENGTH = 31  # tick: q does not have one value per joint
    NON_FINITE = 32  # tick/set_targets: NaN or ±inf in q, t or a target
    BAD_SEQUENCE = 33  # tick: seq not greater than the last accepted one (repeated or out of order)
    BAD_TARGET = 34  # targets: unknown task, or a target that does not fit the task's primitive
    OUT_OF_RANGE = 35  # tick/set_targets: a finite value outside its bound (workspace, |t| ≤ MAX_TIME_S)
    INTERNAL = 50  # an unexpected error inside the service (reported, the service keeps serving)

    @property
    def is_error(self) -> bool:
        return self >= 10


_STRICT = ConfigDict(extra="forbid", strict=True)
SessionId = Annotated[str, Field(min_length=1, max_length=64, description="session id from the welcome reply")]
Seq = Annotated[int, Field(ge=0, lt=2**63, description="tick sequence number, strictly increasing per session")]
Ref = Annotated[int | None, Field(None, ge=0, lt=2**63,
                                  description="optional request reference, echoed in the reply (to match replies)")]
Targets = Annotated[dict[str, Target], Field(
    description="task name -> new target, in the format of a spec's `target:` mapping; relative targets "
                "refer to the task's value at the tick's q (set_targets: at the last tick's q)")]


# ------------------------------------------------------------------ requests (robot -> service)


class Hello(BaseModel):
    """Open a session: the robot says who it is; the service checks it against the spec."""

    model_config = _STRICT
    type: Literal["hello"]
    version: int = Field(description="protocol version the robot speaks (PROTOCOL_VERSION)")
    robot: str = Field(description="robot name, as the spec's robot descriptor names it")
    joint_names: list[str] = Field(description="joint names in the order q and q̇ use (Θ order of the spec)")
    controller: str | None = Field(None, description="a controller of the spec (default: the service's)")
    token: str | None = Field(None, max_length=MAX_TOKEN,
                              description="shared secret, required when the service runs with --token-file")
    ref: Ref


class Tick(BaseModel):
    """One control period: the measured joint positions; the reply is the command."""

    model_config = _STRICT
    type: Literal["tick"]
    session: SessionId
    seq: Seq
    t: float = Field(description="robot time of the measurement [s], |t| ≤ MAX_TIME_S")
    q: list[float] = Field(description="measured joint positions Θ [rad], one per joint, in joint_names order")
    targets: Targets | None = None
    ref: Ref


class SetTargets(BaseModel):
    """Change task targets between ticks (they apply from the next tick on)."""

    model_config = _STRICT
    type: Literal["set_targets"]
    session: SessionId
    targets: Targets
    ref: Ref


class Bye(BaseModel):
    """Close a session; its recording is written."""

    model_config = _STRICT
    type: Literal["bye"]
    session: SessionId
    ref: Ref


Request = Annotated[Union[Hello, Tick, SetTargets, Bye], Field(discriminator="type")]
REQUESTS: dict[str, type[BaseModel]] = {"hello": Hello, "tick": Tick, "set_targets": SetTargets, "bye": Bye}


# ------------------------------------------------------------------ replies (service -> robot)


class Welcome(BaseModel):
    """Reply to hello: the session and what the service runs for it."""

    model_config = _STRICT
    type: Literal["welcome"]
    status: int = Field(description="Status.OK")
    session: SessionId
    version: int = Field(description="PROTOCOL_VERSION of the service")
    robot: str
    joint_names: list[str]
    controller: str = Field(description="the controller of this session")
    controllers: list[str] = Field(description="every controller of the spec")
    task_names: list[str] = Field(description="task names, in the spec's order")
    dt: float = Field(description="control period the controller assumes [s] (the spec's dt)")
    timeout: float = Field(description="a session idle for this long is closed [s]")
    max_frame: int = Field(description="largest request frame accepted [bytes]")
    recording: str | None = Field(description="path of the session's Rerun recording (written on close), or null")
    ref: Ref


class Diagnostics(BaseModel):
    """What the command was computed from (the same quantities a `cdtsqp run` records)."""

    model_config = _STRICT
    task_errors: dict[str, float] = Field(description="task name -> error norm ‖e‖, in the task's unit")
    sigma_min: float = Field(description="intrinsic σ_min of the main task matrix [unit of N] (NaN: not computed)")
    damping: float = Field(description="damping λ used on the main task's v_min direction [unit of N]")
    chi: float = Field(description="blend χ of the two secondary tasks, eq. (9) [1]")
    solver_status: str = Field(description="'ok', the solver's status, or why the fallback or safe stop was used")
    compute_us: float = Field(description="service time from the decoded tick to the command (kinematics to q̇) [µs]")
    service_us: float = Field(description="service time from reading the frame to the reply built (decoding, "
                                          "checks, control step, logging) [µs]; the rest of a round trip is transport")
    solve_us: float = Field(description="time inside the QP solver(s) [µs] (0 for closed form)")
    iterations: int = Field(description="solver iterations summed over priority levels (0 for closed form)")
    x1: list[float] = Field(description="pose of hand 1, unit dual quaternion (8) [η, μ, η', μ']")
    x2: list[float] = Field(description="pose of hand 2 (8)")
    x_a: list[float] = Field(description="absolute pose x_a (8)")
    x_r: list[float] = Field(description="relative pose x_r = x2* x1 (8), on the session's continuous branch")


class CommandReply(BaseModel):
    """Reply to tick: the joint-velocity command (never NaN)."""

    model_config = _STRICT
    type: Literal["command"]
    status: int = Field(description="Status.OK, FALLBACK or SAFE_STOP")
    session: SessionId
    seq: Seq
    qdot: list[float] = Field(description="joint-velocity command q̇ [rad/s], joint_names order")
    fallback: bool = Field(description="True when q̇ is not the controller's law (FALLBACK or SAFE_STOP)")
    diagnostics: Diagnostics
    ref: Ref


class Ack(BaseModel):
    """Reply to set_targets: the new targets as the controller uses them."""

    model_config = _STRICT
    type: Literal["ack"]
    status: int = Field(description="Status.OK")
    session: SessionId
    targets: dict[str, list[float]] = Field(description="task name -> target coefficients (dual quaternion, "
                                                        "quaternion, [0, x, y, z] [m], d² [m²] or Θ [rad])")
    ref: Ref


class Goodbye(BaseModel):
    """Reply to bye: the session is closed."""

    model_config = _STRICT
    type: Literal["goodbye"]
    status: int = Field(description="Status.OK")
    session: SessionId
    ticks: int = Field(description="ticks the session computed (and recorded)")
    recording: str | None = Field(description="path the recording is being written to, or null")
    ref: Ref


class ErrorReply(BaseModel):
    """Reply to a request that was refused; it changed no state."""

    model_config = _STRICT
    type: Literal["error"]
    status: int = Field(description="a Status ≥ 10")
    error: str = Field(description="what was wrong and what was expected")
    request: str | None = Field(None, description="the request's type, when it could be read")
    session: str | None = Field(None, description="the request's session, when it could be read")
    seq: int | None = Field(None, description="the request's seq, when it could be read")
    ref: Ref


Reply = Annotated[Union[Welcome, CommandReply, Ack, Goodbye, ErrorReply], Field(discriminator="type")]
REPLIES: dict[str, type[BaseModel]] = {"welcome": Welcome, "command": CommandReply, "ack": Ack,
                                       "goodbye": Goodbye, "error": ErrorReply}
_REPLY = TypeAdapter(Reply)


def validate_reply(data: dict[str, Any]) -> BaseModel:
    """Parse a reply map into its model (pydantic.ValidationError if it does not conform)."""
    return _REPLY.validate_python(data)


# ------------------------------------------------------------------ frames


class FrameError(ValueError):
    """A frame that is not one MessagePack map, or too large (carries the status code)."""

    def __init__(self, status: Status, why: str):
        self.status = status
        super().__init__(why)


def encode(message: dict[str, Any]) -> bytes:
    """One message as a MessagePack frame (floats as float64, so values round-trip exactly)."""
    return msgpack.packb(message, use_bin_type=True)


def decode(frame: bytes, max_frame: int = MAX_FRAME) -> dict[str, Any]:
    """One MessagePack map from ``frame`` (FrameError: too large, garbage, trailing bytes, not a map)."""
    if len(frame) > max_frame:
        raise FrameError(Status.FRAME_TOO_LARGE, f"frame of {len(frame)} bytes; at most {max_frame} bytes")
    try:
        data = msgpack.unpackb(frame, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several types (ExtraData, FormatError, ValueError...)
        raise FrameError(Status.BAD_FRAME, f"not a MessagePack map ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict):
        raise FrameError(Status.BAD_FRAME, f"a MessagePack map, got a {type(data).__name__}")
    return data


def non_finite_field(raw: dict[str, Any]) -> str | None:
    """The first field of a tick or set_targets map holding NaN or ±inf (``q[3]``,
    ``targets.tray_pose.position[0]``), or None. Looks at ``t``, ``q`` and ``targets`` only, at most 6
    levels deep (a valid target is 3), so a hostile nesting costs nothing."""

    def walk(x: Any, where: str, depth: int) -> str | None:
        if isinstance(x, float):
            return None if math.isfinite(x) else where
        if depth >= 6:
            return None
        if isinstance(x, list):  # a list of numbers with a finite sum holds no NaN or inf: one call
            try:
                if math.isfinite(sum(x)):
                    return None
            except (TypeError, OverflowError):  # not all numbers (or an int past float range): item by item
                pass
        if isinstance(x, dict):
            items = ((f"{where}.{k}", v) for k, v in x.items())
        elif isinstance(x, list):
            items = ((f"{where}[{i}]", v) for i, v in enumerate(x))
        else:
            return None
        for w, v in items:
            bad = walk(v, w, depth + 1)
            if bad is not None:
                return bad
        return None

    for key in ("t", "q", "targets"):
        if key in raw:
            bad = walk(raw[key], key, 0)
            if bad is not None:
                return bad
    return None


def json_schema() -> dict[str, Any]:
    """JSON Schema of every message (docs/protocol.schema.json is this, pretty-printed)."""
    requests = TypeAdapter(Request).json_schema()
    replies = _REPLY.json_schema()
    defs = {**requests.pop("$defs", {}), **replies.pop("$defs", {})}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": f"cdtsqp controller service protocol, version {PROTOCOL_VERSION}",
        "description": "MessagePack maps over ZeroMQ; see docs/protocol.md. A message is a request "
                       "(robot -> service) or a reply (service -> robot).",
        "x-protocol-version": PROTOCOL_VERSION,
        "x-max-frame-bytes": MAX_FRAME,
        "x-workspace-m": WORKSPACE_M,
        "x-max-time-s": MAX_TIME_S,
        "x-status-codes": {s.name: int(s) for s in Status},
        "oneOf": [{"$ref": "#/$defs/request"}, {"$ref": "#/$defs/reply"}],
        "$defs": {"request": requests, "reply": replies, **defs},
    }


def schema_text() -> str:
    """The schema file's exact text."""
    return json.dumps(json_schema(), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":  # python -m cdtsqp.service.protocol > docs/protocol.schema.json
    sys.stdout.write(schema_text())
