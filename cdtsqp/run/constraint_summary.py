"""Per constraint of a run: the smallest margin, the ticks active and the ticks violated.

A constraint's margin is its smallest ``d − d_safe`` at a tick (cdtsqp/limits/damper.py, in the
margin's unit: m, or rad for an angle); it is *active* while the margin is below its influence
distance (the QP then has its rows) and *violated* while it is below −VIOLATION_EPS. The closed-
form laws ignore constraints (docs/design.md §5.2): for them the counts are what they did not
prevent, and the summary says so in a sentence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cdtsqp.run.runlog import RunLog

VIOLATION_EPS = 1e-4  # a margin below −this counts as a violation  [m] or [rad]


@dataclass(frozen=True)
class ConstraintSummary:
    """One constraint over a run."""

    name: str
    unit: str  # of the margin
    min_margin: float | None  # smallest d − d_safe over the run (None: never measured)
    min_margin_tick: int | None
    ticks_active: int  # margin below the influence distance
    ticks_violated: int  # margin below −VIOLATION_EPS
    enforced: bool  # False: a controller that ignores constraints (closed form)


def constraint_summaries(log: RunLog) -> tuple[ConstraintSummary, ...]:
    """The summaries of every constraint of ``log`` (none for a run without constraints)."""
    m = log.meta
    out = []
    for j, (name, info) in enumerate(m.constraints.items()):
        a = log.margin[:, j] if log.margin.shape[1] > j else np.zeros(0)
        ok = np.isfinite(a)
        low = int(np.argmin(np.where(ok, a, np.inf))) if ok.any() else None
        influence = info.get("influence")
        infl = float(influence) if influence is not None else math.inf
        out.append(ConstraintSummary(
            name=name, unit=str(info.get("unit", "?")),
            min_margin=float(a[low]) if low is not None else None, min_margin_tick=low,
            ticks_active=int(np.count_nonzero(ok & (a < infl))),
            ticks_violated=int(np.count_nonzero(ok & (a < -VIOLATION_EPS))),
            enforced=m.constraints_enforced))
    return tuple(out)


def constraint_warnings(log: RunLog, cons: tuple[ConstraintSummary, ...], status_counts: dict[str, int]) -> list[str]:
    """Sentences for the summary: violations (and that the closed form ignores constraints), relaxations."""
    out = []
    bad = [c for c in cons if c.ticks_violated]
    if bad:
        what = "; ".join(f"{c.name} on {c.ticks_violated} ticks (min margin {c.min_margin:.3g} {c.unit} at tick "
                         f"{c.min_margin_tick})" for c in bad)
        why = ("this closed-form controller ignores constraints" if not log.meta.constraints_enforced
               else "constraint violated though enforced (a start inside a bound, or relaxed rows)")
        out.append(f"constraint violations: {what} — {why}")
    elif cons and not log.meta.constraints_enforced:
        out.append(f"constraints not enforced by this closed-form controller (none violated): "
                   f"{', '.join(c.name for c in cons)}")
    relaxed = status_counts.get("relaxed", 0)
    if relaxed:
        out.append(f"constraint rows relaxed on {relaxed} ticks: box and constraints could not all hold "
                   f"(the box held; the constraints gave way as little as it allowed)")
    return out
