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

LOGGED = {"absolute": "x_a", "relative": "x_r", "arm1": "x1", "arm2": "x2"}  # primitive name prefix -> logged pose


def logged_pose(primitive: str | None) -> str | None:
    """Which pose of the run log (x_a, x_r, x1, x2) a primitive's position is read from, or None."""
    return LOGGED.get((primitive or "").split("_", 1)[0])


def path_stride(ticks: int, points: int = 2000) -> int:
    """Every how many ticks the reference path is kept (at most ``points`` points)."""
    return max(1, -(-ticks // points))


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
        pose = logged_pose(getattr(getattr(task, "primitive", None), "name", None))
        p_des = reference_positions(task, t[keep]) if pose is not None else None
        if p_des is not None:
            poses = getattr(log, pose)[keep]
            p = np.array([dq.translation(x) for x in poses]).reshape(-1, 3)
            d = np.linalg.norm(p - p_des.reshape(-1, 3), axis=1)
            row["position_rms"] = float(np.sqrt(np.mean(d * d))) if d.size else None
            row["position_max"] = float(d.max()) if d.size else None
        out[task.name] = row
        every = t[::path_stride(len(t), path_points)]
        pts = reference_positions(task, every) if pose is not None else None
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


def path_errors(log: RunLog) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per task with a recorded reference path: the times [s] and the position error
    ``‖p − p_des‖`` [m] at the path's points (from the log alone: RunMeta.reference_paths)."""
    m, out = log.meta, {}
    every = path_stride(log.ticks)
    for task, ref in m.reference_paths.items():
        pose = logged_pose((m.task_primitives.get(task) or [None])[0])
        if pose is None:
            continue
        poses = getattr(log, pose)[::every]
        if len(poses) != len(ref):
            continue
        p = np.array([dq.translation(x) for x in poses]).reshape(-1, 3)
        out[task] = (log.t[::every], np.linalg.norm(p - np.asarray(ref).reshape(-1, 3), axis=1))
    return out
