"""Tracking metrics of a run with moving targets (docs/design.md §4.1, §7).

Per task with a trajectory, after an optional settle time [s]: ``rms`` and ``max`` of ‖e‖ (the task's unit), and for
a moving pose or translation of the absolute or relative frame the position error
``‖p − p_des(t)‖`` [m] against the reference sampled at each logged tick (``position_rms``,
``position_max``). The reference is re-evaluated from the task's trajectory at the logged times,
so nothing per tick is added to the loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from cdtsqp import dq
from cdtsqp.run.runlog import RunLog

FRAMES = {"x_a": "x_a", "p_a": "x_a", "x_r": "x_r", "p_r": "x_r"}  # primitive reads -> the logged pose


def reference_samples(task: Any, t: np.ndarray) -> np.ndarray | None:
    """h_des at the times ``t`` [s] (T, size) of a task with a trajectory, else None."""
    ref = getattr(task, "trajectory", None)
    if ref is None or len(t) == 0:
        return None
    return np.array([ref.at(float(s))[0] for s in t])


def reference_positions(task: Any, t: np.ndarray) -> np.ndarray | None:
    """p_des [m] (T, 3) of a moving pose or translation task, else None."""
    h = reference_samples(task, t)
    kind = getattr(getattr(task, "primitive", None), "kind", None)
    if h is None or kind not in ("pose", "translation"):
        return None
    return np.array([dq.translation(x) for x in h]) if kind == "pose" else h[:, 1:4]


def tracking(log: RunLog, tasks: Sequence[Any], settle: float = 0.0,
             path_points: int = 2000) -> tuple[dict[str, dict[str, float | None]], dict[str, list[list[float]]]]:
    """For every task with a trajectory: ``{task: {settle, rms, max[, position_rms, position_max]}}``
    over the ticks with t ≥ settle, and ``{task: p_des [m] at up to path_points logged ticks}``
    (for drawing) of the moving poses and translations."""
    t = log.t
    keep = t - (t[0] if len(t) else 0.0) >= settle - 1e-12
    out: dict[str, dict[str, float | None]] = {}
    paths: dict[str, list[list[float]]] = {}
    for j, task in enumerate(tasks):
        if getattr(task, "trajectory", None) is None:
            continue
        e = np.asarray(log.err[:, j])[keep]
        row: dict[str, float | None] = {"settle": float(settle),
                                        "rms": float(np.sqrt(np.mean(e * e))) if e.size else None,
                                        "max": float(e.max()) if e.size else None}
        reads = getattr(getattr(task, "primitive", None), "reads", None)
        p_des = reference_positions(task, t[keep]) if reads in FRAMES else None
        if p_des is not None:
            poses = getattr(log, FRAMES[reads])[keep]
            p = np.array([dq.translation(x) for x in poses]).reshape(-1, 3)
            d = np.linalg.norm(p - p_des.reshape(-1, 3), axis=1)
            row["position_rms"] = float(np.sqrt(np.mean(d * d))) if d.size else None
            row["position_max"] = float(d.max()) if d.size else None
        out[task.name] = row
        every = t[::max(1, -(-len(t) // path_points))]
        pts = reference_positions(task, every) if reads in FRAMES else None
        if pts is not None:
            paths[task.name] = pts.tolist()
    return out, paths


def tracking_lines(metrics: dict[str, dict[str, float | None]]) -> list[str]:
    """One sentence per task that tracked a moving position (for ``cdtsqp run``)."""
    lines = []
    for name, m in metrics.items():
        if m.get("position_rms") is not None:
            lines.append(f"tracking {name}: position error {1e3 * m['position_rms']:.3g} mm RMS, "
                         f"{1e3 * m['position_max']:.3g} mm max after {m['settle']:g} s "
                         f"(‖e‖ {m['rms']:.3g} RMS, {m['max']:.3g} max)")
    return lines
