"""Constraints in a recording: each constraint's margin as a time series, and for the collision
constraints the closest pair of points of each tick drawn as an arrow (docs/design.md §5.7).

The margins are the run log's (what summaries are computed from, float64 exact). The closest
points are recomputed here from the recorded Θ with the spec's constraint objects, so they are
for viewing only: a spec that no longer loads, or constraints that are not collision constraints,
simply draw no arrows.
"""

from __future__ import annotations

import numpy as np

from cdtsqp.recording import layout as L

PLOT_CONSTRAINTS = "/plots/constraints"  # Scalars (c): each constraint's margin d − d_safe  [m] / [rad]
CONSTRAINTS = "/world/constraints"  # /<name>: Arrows3D from body A's closest point to body B's


def margins(w, log) -> None:
    """The margin series of every constraint (one entity, one series per constraint)."""
    names = list(log.meta.constraints)
    if names:
        w.scalars(PLOT_CONSTRAINTS, log.margin,
                  names=[f"margin {n} [{log.meta.constraints[n].get('unit', '?')}]" for n in names])


def _objects(log):
    """The spec's collision constraint objects, or [] when the spec cannot be loaded any more."""
    try:
        from cdtsqp.scenario.scenario import load_scenario

        s = load_scenario(log.meta.spec_path)
    except Exception:  # noqa: BLE001 - drawing only: a moved or edited spec draws nothing
        return []
    return [k for k in s.constraints if k.name in log.meta.constraints and hasattr(k, "closest_points")]


def closest_points(w, log) -> None:
    """Per tick, the closest pair of each collision constraint, as an arrow A → B."""
    if not log.meta.constraints or not log.ticks:
        return
    for k in _objects(log):
        origins, vectors = np.empty((log.ticks, 3)), np.empty((log.ticks, 3))
        for t, theta in enumerate(log.q):
            pts, d = k.closest_points(theta)
            i = int(np.argmin(d))
            origins[t], vectors[t] = pts[i, 0], pts[i, 1] - pts[i, 0]
        path = f"{CONSTRAINTS}/{L.part(k.name)}"
        w.static.append(w.arrow_style(path, k.name))
        w.cols.vectors(path, "Arrows3D", "origins", origins)
        w.cols.vectors(path, "Arrows3D", "vectors", vectors)
