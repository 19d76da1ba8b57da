"""The ``sweep:`` block of a task spec (or a sweep file): what ``cdtsqp sweep`` varies per sample.

Pure schema, validated with the spec (docs/design.md §1.1); what needs the robot and the tasks
(joint names, task names, which target fields exist) is checked by ``cdtsqp.sweep.sampler``
before any sample runs. A varied number is a **range** ``[lo, hi]`` (drawn uniformly, from the
sample's own seeded generator) or a **grid** ``{grid: [v1, v2, ...]}`` (the grids of a sweep form
one Cartesian product, walked by sample index, the first grid fastest).
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator

from cdtsqp.data import numbers as _num

Finite = _num.Finite


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Range(_Strict):
    """A number drawn uniformly in [lo, hi] (written ``[lo, hi]``)."""

    lo: Finite
    hi: Finite

    @model_validator(mode="before")
    @classmethod
    def _pair(cls, v):
        if isinstance(v, (list, tuple)):
            if len(v) != 2:
                raise ValueError("a range [lo, hi] of two numbers")
            return {"lo": v[0], "hi": v[1]}
        return v

    @model_validator(mode="after")
    def _order(self) -> Range:
        if self.lo > self.hi:
            raise ValueError(f"lo ≤ hi in the range [lo, hi], got [{self.lo}, {self.hi}]")
        return self

    def values(self) -> tuple[float, float]:
        return self.lo, self.hi


class Grid(_Strict):
    """One of the listed numbers, by sample index (``{grid: [v1, v2, ...]}``)."""

    grid: Annotated[list[Finite], Field(min_length=1, max_length=1000)]

    def values(self) -> tuple[float, float]:
        return min(self.grid), max(self.grid)


Vary = Union[Range, Grid]


class InitialSweep(_Strict):
    """How the initial Θ is drawn, per joint, uniformly.

    ``around``: within ±radius of the spec's initial Θ; ``uniform``: anywhere in the joint range.
    Both keep ``margin`` away from each limit; only ``joints`` vary (default: all of Θ)."""

    mode: Literal["around", "uniform"] = "around"
    radius: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=_num.ANGLE_MAX)] = 0.1  # [rad]
    margin: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1.0)] = 0.05  # [rad]
    joints: list[str] | None = None


class TargetOffset(_Strict):
    """Offsets added to one task's spec target: position [m] per axis, rotation (rpy [rad], composed
    on the right of the target's rotation) per axis, distance [m]."""

    position: Annotated[list[Range], Field(min_length=3, max_length=3)] | None = None
    rpy: Annotated[list[Range], Field(min_length=3, max_length=3)] | None = None
    distance: Range | None = None


class SweepSpec(_Strict):
    """What varies from sample to sample; everything else is the spec's (docs/design.md §7)."""

    initial: InitialSweep | None = Field(None, description="initial Θ [rad]: around the spec's start or uniform "
                                                           "within the limits, a margin from them")
    targets: dict[str, TargetOffset] = Field(default_factory=dict, description="task name -> offsets of its target")
    gains: dict[str, Vary] = Field(default_factory=dict, description="task name -> K [1/s] (range or grid)")
    controllers: dict[str, dict[str, Vary]] = Field(
        default_factory=dict, description="controller name -> {parameter (as in the spec, e.g. lambda, mu): range or grid}")
    payload: Vary | None = Field(None, description="tray mass [kg] (MuJoCo: the payload welded between the hands)")
    noise: Vary | None = Field(None, description="measurement noise std [rad] (MuJoCo)")
    noise_seed: bool = Field(False, strict=True, description="a fresh simulator seed per sample (MuJoCo noise)")
    simulator: Annotated[list[Literal["kinematic", "mujoco"]], Field(min_length=1)] | None = Field(
        None, description="simulator types, one per sample by grid (default: the spec's)")


DEFAULT_SWEEP = SweepSpec(initial=InitialSweep())  # a spec without a sweep block: Θ₀ ± 0.1 rad
