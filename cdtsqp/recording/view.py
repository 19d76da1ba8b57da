"""The view a reviewer opens: the Rerun blueprint stored as a recording's default (docs/design.md §7).

The 3D view (robot, payload and CDTS frames, the camera on the start's absolute position) and the
events panel on the left; the task errors, σ_min and damping, and tabs of joint, q̇, timing,
status and constraint plots on the right; the time panel on the seconds timeline. The blueprint
is built once per process per joint list, constraint set and camera target, and sent as chunks.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
import rerun_bindings

from cdtsqp.recording import closest
from cdtsqp.recording import layout as L
from cdtsqp.recording.rrd_columns import cached
from cdtsqp.run.runlog import RunLog, RunMeta


def eye(target: np.ndarray) -> rrb.EyeControls3D:
    """A camera on the robot: looking at ``target`` (the start's x_a position) [m] from the front
    right, at three times the target's distance from the model root (so NAO and Panda both fill it)."""
    d = 3.0 * max(float(np.linalg.norm(target)), 0.15)
    return rrb.EyeControls3D(position=(target + d * np.array([0.75, -0.55, 0.37])).tolist(),
                             look_target=target.tolist())


CORNERS = ("RightTop", "RightBottom", "LeftTop", "LeftBottom")  # preference order on a tie
LEGEND_BOX = (0.3, 0.35)  # share of the plot's width and height a legend may cover  [1]


def legend_corner(values: np.ndarray) -> str:
    """The corner of a plot of ``values`` (ticks × series, all on one axis) that its curves cross
    least: the samples in each corner box of LEGEND_BOX, over the plot's own x and y ranges."""
    v = np.asarray(values, dtype=np.float64)
    if v.ndim != 2 or not v.size or not np.isfinite(v).any():
        return CORNERS[0]
    lo, hi = np.nanmin(np.where(np.isfinite(v), v, np.nan)), np.nanmax(np.where(np.isfinite(v), v, np.nan))
    y = (v - lo) / (hi - lo) if hi > lo else np.full(v.shape, 0.5)
    x = np.broadcast_to(np.linspace(0.0, 1.0, len(v))[:, None], v.shape)
    w, h = LEGEND_BOX
    right, left, top, bottom = x >= 1.0 - w, x <= w, y >= 1.0 - h, y <= h
    counts = [np.count_nonzero(a & b) for a, b in ((right, top), (right, bottom), (left, top), (left, bottom))]
    return CORNERS[int(np.argmin(counts))]


SECONDARY = f"{L.PLOT_TASKS}#secondary"  # the key of the secondary tasks' view in ``corners``


def task_series(meta: RunMeta) -> tuple[np.ndarray, np.ndarray]:
    """Masks over /plots/tasks' series (‖e‖ of each task, then its tolerance): the judged tasks
    (finite tolerance) with their tolerances, and the others (secondary tasks, tolerance inf)."""
    judged = np.array([np.isfinite(meta.tolerances[t]) for t in meta.task_names], dtype=bool)
    return np.concatenate([judged, judged]), np.concatenate([~judged, np.zeros_like(judged)])


def legend_corners(log: RunLog) -> dict[str, str]:
    """:func:`legend_corner` of each multi-series plot of the recording of ``log``, by entity."""
    m, T = log.meta, log.ticks
    if not T:
        return {}
    tol = np.broadcast_to([m.tolerances[t] for t in m.task_names], (T, len(m.task_names)))
    main, sec = task_series(m)
    tasks = np.hstack([log.err, tol])
    plots = {L.PLOT_TASKS: tasks[:, main], SECONDARY: tasks[:, sec], L.PLOT_QDOT: log.qdot,
             L.PLOT_TIMING: np.column_stack([log.tick_us, log.solve_us]),
             L.PLOT_STATUS: np.column_stack([log.status, log.fallback, log.chi])}
    if m.constraints:
        plots[closest.PLOT_CONSTRAINTS] = log.margin
    return {k: legend_corner(v) for k, v in plots.items()}


def blueprint(meta: RunMeta, target: np.ndarray | None = None,
              corners: dict[str, str] | None = None) -> rrb.Blueprint:
    """3D view and events on the left; task errors, σ_min/damping and tabbed plots on the right;
    the time panel on the seconds timeline (``sim_time``).

    Legends stay off the curves: in the corner ``corners[entity]`` (:func:`legend_corner` of the
    plotted values; default top right) where there are several series to tell apart (task
    errors, q̇, timing, status, constraints); hidden where the title names the series (σ_min and
    damping, the joint panels, titled by their short names; q is blue, its limits grey).
    ``target`` [m]: where the 3D camera looks (default: the world origin)."""
    hidden = rrb.PlotLegend(visible=False)
    corners = corners or {}

    def corner(entity: str) -> rrb.PlotLegend:
        return rrb.PlotLegend(corner=corners.get(entity, CORNERS[0]))
    joints = [rrb.TimeSeriesView(origin=L.plot_q(p), name=short, plot_legend=hidden)
              for short, p in zip(L.short_names(meta.joint_names), L.parts(meta.joint_names))]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin=L.WORLD, name="robot, payload and CDTS frames",
                                  eye_controls=eye(np.zeros(3) if target is None else target)),
                rrb.TextLogView(origin=L.LOG, name="events (run and analysis)"),
                row_shares=[3, 1]),
            rrb.Vertical(
                _task_views(meta, corner),
                rrb.TimeSeriesView(origin=L.PLOT_SIGMA, name="σ_min (blue) and damping λ (orange)",
                                   plot_legend=hidden),
                rrb.Tabs(
                    rrb.Grid(*joints, name="joints: q (blue), limits (grey) [rad]"),
                    rrb.TimeSeriesView(origin=L.PLOT_QDOT, name="q̇ [rad/s]", plot_legend=corner(L.PLOT_QDOT)),
                    rrb.TimeSeriesView(origin=L.PLOT_TIMING, name="tick and solve time [µs]",
                                       plot_legend=corner(L.PLOT_TIMING)),
                    rrb.TimeSeriesView(origin=L.PLOT_STATUS, name="solver status, fallback and χ",
                                       plot_legend=corner(L.PLOT_STATUS)),
                    *([rrb.TimeSeriesView(origin=closest.PLOT_CONSTRAINTS, name="constraint margins d − d_safe",
                                          plot_legend=corner(closest.PLOT_CONSTRAINTS))]
                      if meta.constraints else []),
                    rrb.TextDocumentView(origin=L.META, name="run metadata"),
                    active_tab=0),
                row_shares=[1, 1, 2]),
            column_shares=[3, 2]),
        rrb.TimePanel(timeline=L.SIM_TIME, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"))


def _task_views(meta: RunMeta, corner) -> rrb.TimeSeriesView | rrb.Horizontal:
    """The task errors: one view, or, when some tasks are not judged (secondary, tolerance inf),
    the judged ones with their tolerances beside the others, each on its own scale."""
    main, sec = task_series(meta)
    if not main.any() or not sec.any():
        return rrb.TimeSeriesView(origin=L.PLOT_TASKS, name="task error norms ‖e‖ and tolerances",
                                  plot_legend=corner(L.PLOT_TASKS))
    return rrb.Horizontal(
        rrb.TimeSeriesView(origin=L.PLOT_TASKS, name="main tasks: ‖e‖ and tolerances", plot_legend=corner(L.PLOT_TASKS),
                           overrides={L.PLOT_TASKS: rr.SeriesLines.from_fields(visible_series=main.tolist())}),
        rrb.TimeSeriesView(origin=L.PLOT_TASKS, name="secondary tasks: ‖e‖", plot_legend=corner(SECONDARY),
                           overrides={L.PLOT_TASKS: rr.SeriesLines.from_fields(visible_series=sec.tolist())}),
        column_shares=[3, 2])


def blueprint_chunks(meta: RunMeta, target: np.ndarray, corners: dict[str, str] | None = None) -> list[Chunk]:
    """The blueprint of :func:`blueprint` as chunks, built once per process per joint list and view."""
    def build() -> list[Chunk]:
        from rerun.blueprint.api import create_in_memory_blueprint

        data = create_in_memory_blueprint(application_id=L.APPLICATION_ID,
                                          blueprint=blueprint(meta, target, corners)).storage.drain_as_bytes()
        with tempfile.TemporaryDirectory(prefix="cdtsqp_bp_") as tmp:
            f = Path(tmp) / "blueprint.rrd"
            f.write_bytes(data)
            reader = rr.chunk.RrdReader(f)
            return list(reader.stream(store=reader.blueprints()[0]).collect().stream().to_chunks())
    key = tuple(sorted((corners or {}).items()))
    return cached(("blueprint", tuple(meta.joint_names), bool(meta.constraints), tuple(np.round(target, 2)), key,
                   tuple(task_series(meta)[0])),
                  build)


def blueprint_storage(meta: RunMeta, target: np.ndarray, corners: dict[str, str] | None = None):
    """A fresh in-memory blueprint stream holding the cached blueprint chunks (≈0.7 ms, not 5)."""
    from rerun.recording_stream import RecordingStream

    stream = RecordingStream._from_native(rerun_bindings.new_blueprint(
        application_id=L.APPLICATION_ID, make_default=False, make_thread_default=False,
        default_enabled=True))
    stream.send_chunks(blueprint_chunks(meta, target, corners))
    return stream.memory_recording().storage
