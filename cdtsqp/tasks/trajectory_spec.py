"""A trajectory target as a spec (or the service) writes it, and the reference built from it
(docs/design.md §4.1).

Inside a task's ``target`` exactly one of

- ``waypoints``: a list of ``{t [s], position, quaternion|rpy, distance}`` (the fields the task's
  primitive takes), ``t`` increasing strictly, timed by ``timing`` (``quintic``: minimum jerk,
  at rest at each waypoint; ``linear``: constant speed per segment);
- ``samples``: a CSV file (relative to the spec) of rows ``t, coefficients...``: a pose
  ``t, w, x, y, z, px, py, pz`` (unit quaternion, then the translation [m]), an orientation
  ``t, w, x, y, z``, a translation ``t, x, y, z`` [m], a distance ``t, d`` [m]; a first row
  that is not numbers is a header; interpolated like waypoints;
- ``circle``: ``{radius [m], period [s], normal}``: a circle through the start value
  (``relative: true`` is required), the orientation held;

with ``relative: true`` meaning each value is relative to the primitive's value at the start, as
for a constant target.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from cdtsqp.data.numbers import WORKSPACE_M, TargetAngle, TargetCoordinate, TargetNumber
from cdtsqp.errors import InputError
from cdtsqp.tasks.trajectory import Circle, Reference, Waypoints

Time = Annotated[float, Field(strict=True, ge=0, le=1e7, allow_inf_nan=False)]
Positive = Annotated[float, Field(strict=True, gt=0, allow_inf_nan=False)]
MAX_SAMPLES = 1_000_000  # rows of a samples file
SAMPLE_FIELDS = {"pose": ["w", "x", "y", "z", "px", "py", "pz"], "orientation": ["w", "x", "y", "z"],
                 "translation": ["x", "y", "z"], "distance": ["d"]}


class Waypoint(BaseModel):
    """One waypoint: a time and the value fields of a constant target."""

    model_config = ConfigDict(extra="forbid")
    t: Time = Field(description="time [s] since the trajectory started")
    position: Annotated[list[TargetCoordinate], Field(min_length=3, max_length=3)] | None = None
    quaternion: Annotated[list[TargetNumber], Field(min_length=4, max_length=4)] | None = None
    rpy: Annotated[list[TargetAngle], Field(min_length=3, max_length=3)] | None = None
    distance: Annotated[float, Field(strict=True, gt=0, le=WORKSPACE_M, allow_inf_nan=False)] | None = None


class CircleSpec(BaseModel):
    """A periodic circle through the start value, counter-clockwise about ``normal``."""

    model_config = ConfigDict(extra="forbid")
    radius: Annotated[float, Field(strict=True, gt=0, le=WORKSPACE_M, allow_inf_nan=False)] = Field(
        description="radius [m]")
    period: Positive = Field(description="time of one turn [s]")
    normal: Annotated[list[Annotated[float, Field(strict=True, allow_inf_nan=False)]],
                      Field(min_length=3, max_length=3)] = Field([0.0, 0.0, 1.0], description="normal of the "
                                                                 "plane (world axes; need not be unit, not zero)")

    @model_validator(mode="after")
    def _normal(self) -> CircleSpec:
        if math.hypot(*self.normal) < 1e-9:
            raise ValueError("a non-zero normal")
        return self


def check_waypoint_times(waypoints: list[Waypoint] | None) -> None:
    """ValueError naming the first waypoint whose time does not increase strictly."""
    for i in range(1, len(waypoints or ())):
        if waypoints[i].t <= waypoints[i - 1].t:
            raise ValueError(f"waypoint times increasing strictly: waypoints[{i}].t = {waypoints[i].t:g} s "
                             f"after waypoints[{i - 1}].t = {waypoints[i - 1].t:g} s")


def read_samples(path: Path, kind: str, field: str) -> tuple[np.ndarray, list[dict]]:
    """Times [s] and per-row value fields from a CSV samples file (InputError naming file, row, field)."""
    names = SAMPLE_FIELDS[kind]
    try:
        if path.stat().st_size > 64 * 2**20:
            raise InputError(path, field, "a samples file of at most 64 MiB")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(path, field, "a readable CSV samples file", exc.strerror or str(exc)) from None
    except UnicodeDecodeError:
        raise InputError(path, field, "a UTF-8 CSV samples file") from None
    rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
    times, values = [], []
    for i, row in enumerate(rows):
        where = f"row {i + 1}"
        try:
            nums = [float(c) for c in row]
        except ValueError:
            if i == 0:
                continue  # a header
            raise InputError(path, where, f"numbers: t, {', '.join(names)}", ",".join(row)[:80]) from None
        if len(nums) != 1 + len(names):
            raise InputError(path, where, f"{1 + len(names)} columns: t, {', '.join(names)}", f"{len(nums)} columns")
        bad = [k for k, v in zip(["t"] + names, nums) if not math.isfinite(v)]
        if bad:
            raise InputError(path, f"{where}, column {bad[0]}", "a finite number", "NaN or inf")
        if times and nums[0] <= times[-1]:
            raise InputError(path, f"{where}, column t", f"times increasing strictly (> {times[-1]:g} s)", f"{nums[0]:g}")
        v = nums[1:]
        if kind == "pose":
            vals = {"quaternion": v[:4], "position": v[4:]}
        elif kind == "orientation":
            vals = {"quaternion": v}
        elif kind == "translation":
            vals = {"position": v}
        else:
            vals = {"distance": v[0]}
        q = vals.get("quaternion")
        if q is not None and abs(math.sqrt(sum(c * c for c in q)) - 1.0) > 1e-6:
            raise InputError(path, f"{where}, columns w..z", "a unit quaternion (norm 1 ± 1e-6)",
                             f"norm {math.sqrt(sum(c * c for c in q)):.6g}")
        if "position" in vals and max(abs(c) for c in vals["position"]) > WORKSPACE_M:
            raise InputError(path, f"{where}, columns {'px..pz' if kind == 'pose' else 'x..z'}",
                             f"coordinates within ±{WORKSPACE_M:g} m")
        if kind == "distance" and not 0 < vals["distance"] <= WORKSPACE_M:
            raise InputError(path, f"{where}, column d", f"a distance in (0, {WORKSPACE_M:g}] m", f"{v[0]:g}")
        if len(times) >= MAX_SAMPLES:
            raise InputError(path, field, f"at most {MAX_SAMPLES} samples")
        times.append(nums[0])
        values.append(vals)
    if not times:
        raise InputError(path, field, "at least one sample row: t, " + ", ".join(names))
    return np.array(times), values


def build_reference(kind: str, target, coefficients: Callable[[dict], np.ndarray], source: str,
                    field: str) -> Reference | None:
    """The reference a trajectory target describes, or None for a constant target.

    ``coefficients(fields)`` turns one waypoint's value fields (``position``, ``quaternion``,
    ``rpy``, ``distance``) into the primitive's coefficients, absolute or relative to the start
    as the target says; ``source``, ``field``: what errors name (a samples file is read
    relative to ``source``'s folder)."""
    if target.circle is not None:
        c = target.circle
        return Circle(kind, coefficients({"position": [0.0, 0.0, 0.0], "quaternion": [1.0, 0, 0, 0]}
                                         if kind == "pose" else {"position": [0.0, 0.0, 0.0]}),
                      c.radius, c.period, np.asarray(c.normal, dtype=float))
    if target.waypoints is not None:
        times = np.array([w.t for w in target.waypoints])
        rows = [w.model_dump(exclude={"t"}, exclude_none=True) for w in target.waypoints]
    elif target.samples is not None:
        path = Path(target.samples)
        if not path.is_absolute() and Path(source).suffix:
            path = Path(source).parent / path
        times, rows = read_samples(path, kind, f"{field}.samples")
    else:
        return None
    values = np.array([coefficients(r) for r in rows])
    return Waypoints(kind, times, values, target.timing)

