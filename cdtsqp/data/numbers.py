"""The number types of every user-facing model (spec, descriptor, controller, simulator, target).

Every float a user writes is *strict* (a YAML/JSON number: ``true`` or ``"0.5"`` is refused, an
integer is accepted) and finite (``.nan`` / ``.inf`` are refused) unless stated; physical
quantities carry their documented range, which ``cdtsqp schema`` shows. The bounds:

- :data:`WORKSPACE_M`: every position coordinate (targets, the robot's base) within ±10 m;
- :data:`DT_MIN`, :data:`DT_MAX`: the control period dt within [1e-5, 1] s;
- :data:`MAX_TICKS`: duration / dt at most 10⁷ ticks (a run log holds ~ 100 floats a tick);
- :data:`ANGLE_MAX`: an rpy angle within ±2π rad (one turn either way).
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import AfterValidator, Field
from pydantic_core import PydanticCustomError

WORKSPACE_M = 10.0  # [m]
DT_MIN, DT_MAX = 1e-5, 1.0  # [s]
MAX_TICKS = 10_000_000
ANGLE_MAX = 2 * math.pi  # [rad]

Finite = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
NonNegative = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]
Coordinate = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-WORKSPACE_M, le=WORKSPACE_M)]
StrictInt = Annotated[int, Field(strict=True)]


OUT_OF_RANGE = "out_of_range"  # the pydantic error type of a finite value past its bound


def _bounded(limit: float, unit: str):
    def check(v: float) -> float:
        if math.isfinite(v) and abs(v) > limit:
            raise PydanticCustomError(OUT_OF_RANGE, "a value within ±{limit} {unit}", {"limit": f"{limit:.6g}", "unit": unit})
        return v
    return check


# Runtime targets (a spec's and the service's): finite values are range-checked here; a NaN/inf is
# left for the caller, which names it (a spec refuses it, the service answers NON_FINITE).
TargetCoordinate = Annotated[float, Field(strict=True, json_schema_extra={"minimum": -WORKSPACE_M, "maximum": WORKSPACE_M}),
                             AfterValidator(_bounded(WORKSPACE_M, 'm (the workspace bound)'))]
TargetAngle = Annotated[float, Field(strict=True, json_schema_extra={"minimum": -ANGLE_MAX, "maximum": ANGLE_MAX}),
                        AfterValidator(_bounded(ANGLE_MAX, 'rad (2π)'))]
TargetNumber = Annotated[float, Field(strict=True)]
