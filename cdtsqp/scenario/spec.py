"""YAML task specs: the pydantic schema, and loading with errors that name file, line and field.

A spec is parsed and validated once, before anything runs (docs/design.md §1.1); ``cdtsqp schema``
prints the JSON Schema for editor completion, ``cdtsqp validate`` checks a file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from cdtsqp.control.config import ControllerConfig
from cdtsqp.data import numbers as _num
from cdtsqp.data.yaml_io import load_yaml
from cdtsqp.errors import SpecError
from cdtsqp.scenario.constraints import ConstraintSpec
from cdtsqp.scenario.sweep_spec import SweepSpec
from cdtsqp.tasks import TASK_TYPES, Target
from cdtsqp.sim import SimulatorConfig

# Numbers are strict and finite (no bool, no string, no NaN/inf): cdtsqp/data/numbers.py states the bounds.
Positive = _num.Positive
Unit = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class TaskSpec(_Strict):
    """One task: a primitive, its target, gain, weight and priority."""

    name: str = Field(description="unique task name")
    primitive: str = Field(description="the task type: a CDTS primitive (relative_pose, absolute_pose, "
                           "relative_orientation, relative_translation, relative_distance, "
                           "absolute_orientation, absolute_translation), one hand's (arm1_pose, arm2_orientation, "
                           "arm1_translation, …), a model frame's (frame_pose, frame_orientation, frame_translation "
                           "with frame:) or a joint task (posture, joint_limits, manipulability)", json_schema_extra={"enum": list(TASK_TYPES)})
    target: Target | None = None
    gain: Positive = Field(description="K [1/s]")
    weight: _num.NonNegative = Field(1.0, description="QP weight [1]")
    priority: Literal[1, 2] = Field(1, description="1 = main task, 2 = secondary (null space / lower QP level)")
    tolerance: Positive | None = Field(None, description="converged when the error norm stays below this "
                                                         "(unit of the error); default 1e-3 for priority-1 tasks, "
                                                         "none (an objective, not in the verdict) for priority 2")
    group: str | None = Field(None, description="priority-2 tasks of one group form ONE secondary task "
                                                "(stacked) for the closed-form laws (8)–(10) and the χ blend; "
                                                "default: the task's own name")
    frame: str | None = Field(None, description="frame_pose / frame_orientation / frame_translation: the "
                                                "name of a frame of the robot's model (a body, joint, site or link)")
    feedforward: bool = Field(True, strict=True, description="with a trajectory target: add the feed-forward "
                              "of ḣ_des (docs/design.md §4.1); the controller's own switch must be on too")

    @field_validator("primitive")
    @classmethod
    def _known_type(cls, v: str) -> str:
        if v not in TASK_TYPES:
            raise ValueError(f"a task type: {', '.join(TASK_TYPES)}")
        return v

    @field_validator("priority", mode="before")
    @classmethod
    def _no_bool(cls, v: Any) -> Any:
        if isinstance(v, bool):  # True == 1 would pass Literal[1, 2]
            raise ValueError("1 or 2 (a number, not a bool)")
        return v

    @field_validator("target")
    @classmethod
    def _finite(cls, v: Target | None) -> Target | None:
        bad = v.non_finite() if v is not None else None
        if bad:
            raise ValueError(f"finite target numbers (no NaN/inf), got {bad}")
        return v

    @model_validator(mode="after")
    def _target_fits(self) -> TaskSpec:
        TASK_TYPES[self.primitive].check_target(self.primitive, self.target)  # ValueError says what is needed
        if self.target is not None and self.target.rate is not None:
            raise ValueError("target.rate is the service's feed-forward (set_targets); in a spec give a "
                             "trajectory (waypoints, samples, circle)")
        if (self.frame is not None) != self.primitive.startswith("frame_"):
            raise ValueError("frame: a model frame's name, for frame_pose/frame_orientation/frame_translation "
                             "tasks only")
        return self


class ChiSpec(_Strict):
    """χ(Θ) for eq. (9): weight of the FIRST secondary task, rising smoothly near joint limits.

    With ``d`` the smallest distance of any joint to its nearest limit as a fraction of its range,
    χ = 0 for d ≥ far, 1 for d ≤ near, and a smoothstep in between.
    """

    type: Literal["joint_limit_proximity"]
    near: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, lt=0.5)] = 0.05
    far: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=0.5)] = 0.25

    @model_validator(mode="after")
    def _order(self) -> ChiSpec:
        if self.near >= self.far:
            raise ValueError("near < far")
        return self


class ReachSpec(_Strict):
    """What a bounded IK (:func:`cdtsqp.scenario.reach.check_reach`) found for the main tasks' targets.

    Recorded in the spec so a reader sees, before running it, whether a target can be met within
    the joint limits and how far from singular; `cdtsqp reproduce` recomputes it and reports both.
    """

    residual: _num.NonNegative = Field(description="max_k ‖e_k‖ / tol_k at the best solution within the limits [1]")
    sigma_min: _num.NonNegative = Field(description="intrinsic σ_min of the main task matrix there [unit of N]")
    limit_margin: _num.Finite = Field(description="smallest distance of that solution to a joint limit [rad]")
    reachable: bool = Field(strict=True, description="residual ≤ 1: every main task within its tolerance")

    @model_validator(mode="after")
    def _agrees(self) -> ReachSpec:
        if self.reachable != (self.residual <= 1.0):
            raise ValueError(f"reachable: {self.reachable} disagrees with residual {self.residual:g} "
                             "(reachable means residual ≤ 1)")
        return self


class Spec(_Strict):
    """A scenario: a robot, a timeline, tasks, controllers to compare, a simulator, an output dir."""

    name: str | None = Field(None, description="defaults to the file name")
    description: str = ""
    robot: str = Field(description="a shipped robot name or a path to a descriptor (relative to the spec)")
    dt: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=_num.DT_MIN, le=_num.DT_MAX)] = Field(
        description=f"control period [s], within [{_num.DT_MIN:g}, {_num.DT_MAX:g}] s")
    duration: Positive = Field(description=f"simulated time [s]; duration / dt at most {_num.MAX_TICKS:.0e} ticks")
    initial: Literal["home"] | dict[str, _num.Finite] | list[_num.Finite] = Field(
        "home", description="initial Θ: 'home', joint name -> [rad] (others home), or n values; "
                            "inside the joint limits unless allow_initial_outside_limits")
    allow_initial_outside_limits: bool = Field(
        False, strict=True, description="accept an initial Θ outside the joint position limits (to test "
                                        "recovery); otherwise such a start is refused, naming the joint")
    tasks: list[TaskSpec] = Field(min_length=1)
    chi: Unit | ChiSpec = Field(1.0, description="χ of eq. (9)")
    controllers: dict[str, ControllerConfig] = Field(min_length=1)
    constraints: list[ConstraintSpec] = Field(
        default_factory=list, description="inequalities (velocity dampers, docs/design.md §5.7): enforced by "
                                          "QP controllers, ignored (and their violations counted) by closed-form ones")
    simulator: SimulatorConfig = Field(default_factory=lambda: {"type": "kinematic"})
    output: str = Field("logs", description="directory for recordings (relative to the current dir)")
    sweep: SweepSpec | None = Field(None, description="what `cdtsqp sweep` varies per sample (initial Θ, target "
                                                      "offsets, gains, controller parameters, payload, noise, "
                                                      "simulator); `cdtsqp run` ignores it")
    reach: ReachSpec | None = Field(None, description="the recorded bounded-IK check of the main targets "
                                                      "(cdtsqp.scenario.reach); none if not checked")
    settle: _num.NonNegative = Field(0.0, description="tracking metrics (summary 'tracking') leave out the "
                                                      "first settle seconds [s]")

    @field_validator("duration")
    @classmethod
    def _tick_count(cls, v: float, info: ValidationInfo) -> float:
        dt = info.data.get("dt")  # (absent when dt itself was refused)
        if dt and v / dt > _num.MAX_TICKS:
            raise ValueError(f"duration / dt at most {_num.MAX_TICKS} ticks (a run log is preallocated), "
                             f"got {v / dt:.3g} ticks ({v:g} s / {dt:g} s)")
        return v

    @model_validator(mode="after")
    def _consistent(self) -> Spec:
        names = [t.name for t in self.tasks]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"task names must be unique; repeated: {sorted(dup)}")
        if not any(t.priority == 1 for t in self.tasks):
            raise ValueError("at least one task with priority 1 (the main task)")
        if self.duration < self.dt:
            raise ValueError("duration ≥ dt")
        return self


def schema() -> dict[str, Any]:
    """JSON Schema of a spec (for editor completion)."""
    return Spec.model_json_schema()


# ------------------------------------------------------------------ loading with line numbers


def _field_path(loc: tuple) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def load_spec(path: str | Path) -> Spec:
    """Parse and validate a spec file; any problem is a SpecError naming file, line and field.

    The file is read by :func:`cdtsqp.data.yaml_io.load_yaml` (size, encoding, alias, depth and
    duplicate-key limits, stated there)."""
    path = Path(path)
    doc = load_yaml(path, SpecError, "YAML spec file")
    data, lines = doc.data, doc.lines
    if not isinstance(data, dict):
        raise SpecError(path, "", "a YAML mapping with robot, dt, duration, tasks, controllers")
    try:
        spec = Spec.model_validate(data)
    except ValidationError as exc:
        raise _spec_error(path, exc, lines) from None
    if spec.name is None:
        spec.name = path.stem
    return spec


def load_sweep_file(path: str | Path) -> SweepSpec:
    """A sweep file: the fields of a ``sweep:`` block, at the top level or under ``sweep:``
    (SpecError naming file, line and field)."""
    path = Path(path)
    doc = load_yaml(path, SpecError, "YAML sweep file")
    data, lines = doc.data, doc.lines
    if isinstance(data, dict) and set(data) == {"sweep"}:
        data = data["sweep"]
        lines = {k[1:]: v for k, v in lines.items() if k[:1] == ("sweep",)}
    if not isinstance(data, dict):
        raise SpecError(path, "", "a YAML mapping with the fields of a sweep block (initial, targets, gains, ...)")
    try:
        return SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise _spec_error(path, exc, lines) from None


def _clean(loc: tuple) -> tuple:
    return tuple(p for p in loc if not (isinstance(p, str) and (p in _UNION_TAGS or p.startswith(_TAG_PREFIXES))))


def _mismatch(err: dict) -> bool:
    """A union branch the input did not take ('should be a valid list', "should be 'home'")."""
    return err["type"].endswith("_type") or err["type"] == "literal_error"


def _relevant(errors: list[dict]) -> list[dict]:
    """Drop a union branch's mismatch when another error at or below the same field says more."""
    locs = [_clean(e["loc"]) for e in errors]
    keep = []
    for e, loc in zip(errors, locs):
        if _mismatch(e) and any(f is not e and floc[:len(loc)] == loc and (len(floc) > len(loc) or not _mismatch(f))
                                for f, floc in zip(errors, locs)):
            continue
        keep.append(e)
    return keep or errors


def _spec_error(path: Path, exc: ValidationError, lines: dict[tuple, int]) -> SpecError:
    errors = _relevant(exc.errors())
    problems = []
    for err in errors[:5]:
        loc = _clean(err["loc"])
        line = next((lines[loc[:k]] for k in range(len(loc), -1, -1) if loc[:k] in lines), None)
        msg = err["msg"].removeprefix("Value error, ")
        problems.append(f"line {line}, field '{_field_path(loc) or '(top level)'}': {msg}")
    loc = _clean(errors[0]["loc"])
    more = f" ({len(errors) - 5} more)" if len(errors) > 5 else ""
    return SpecError(path, _field_path(loc), "a valid spec; " + "; ".join(problems) + more)


# pydantic puts union member tags into error locations; they are not fields of the file
_UNION_TAGS = {"closed_form", "qp", "kinematic", "mujoco", "ChiSpec", "float", "str", "list[float]", "Range", "Grid",
               "dict[str,float]", "literal['home']", "literal['model']", "constrained-float", "Target"}
_TAG_PREFIXES = ("function-", "constrained-", "literal[", "list[", "dict[")
