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
from cdtsqp.run.runlog import RunMeta


def eye(target: np.ndarray) -> rrb.EyeControls3D:
    """A camera on the robot: looking at ``target`` (the start's x_a position) [m] from the front
    right, at four times the target's distance from the model root (so NAO and Panda both fill it)."""
    d = 4.0 * max(float(np.linalg.norm(target)), 0.15)
    return rrb.EyeControls3D(position=(target + d * np.array([0.75, -0.55, 0.37])).tolist(),
                             look_target=target.tolist())


def blueprint(meta: RunMeta, target: np.ndarray | None = None) -> rrb.Blueprint:
    """3D view and events on the left; task errors, σ_min/damping and tabbed plots on the right;
    the time panel on the seconds timeline (``sim_time``).

    Legends stay off the curves: in the top-right corner where the curves decay toward zero
    (task errors, q̇), hidden where the title names the series (σ_min and damping, the joint
    panels, titled by their short names; q is blue, its limits grey). ``target`` [m]: where the
    3D camera looks (default: the world origin)."""
    hidden = rrb.PlotLegend(visible=False)
    corner = rrb.PlotLegend(corner="RightTop")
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
                rrb.TimeSeriesView(origin=L.PLOT_TASKS, name="task error norms ‖e‖ and tolerances",
                                   plot_legend=corner),
                rrb.TimeSeriesView(origin=L.PLOT_SIGMA, name="σ_min (blue) and damping λ (orange)",
                                   plot_legend=hidden),
                rrb.Tabs(
                    rrb.Grid(*joints, name="joints: q (blue), limits (grey) [rad]"),
                    rrb.TimeSeriesView(origin=L.PLOT_QDOT, name="q̇ [rad/s]", plot_legend=corner),
                    rrb.TimeSeriesView(origin=L.PLOT_TIMING, name="tick and solve time [µs]", plot_legend=corner),
                    rrb.TimeSeriesView(origin=L.PLOT_STATUS, name="solver status, fallback and χ", plot_legend=corner),
                    *([rrb.TimeSeriesView(origin=closest.PLOT_CONSTRAINTS, name="constraint margins d − d_safe",
                                          plot_legend=corner)]
                      if meta.constraints else []),
                    rrb.TextDocumentView(origin=L.META, name="run metadata"),
                    active_tab=0),
                row_shares=[1, 1, 2]),
            column_shares=[3, 2]),
        rrb.TimePanel(timeline=L.SIM_TIME, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"))


def blueprint_chunks(meta: RunMeta, target: np.ndarray) -> list[Chunk]:
    """The blueprint of :func:`blueprint` as chunks, built once per process per joint list and view."""
    def build() -> list[Chunk]:
        from rerun.blueprint.api import create_in_memory_blueprint

        data = create_in_memory_blueprint(application_id=L.APPLICATION_ID,
                                          blueprint=blueprint(meta, target)).storage.drain_as_bytes()
        with tempfile.TemporaryDirectory(prefix="cdtsqp_bp_") as tmp:
            f = Path(tmp) / "blueprint.rrd"
            f.write_bytes(data)
            reader = rr.chunk.RrdReader(f)
            return list(reader.stream(store=reader.blueprints()[0]).collect().stream().to_chunks())
    return cached(("blueprint", tuple(meta.joint_names), bool(meta.constraints), tuple(np.round(target, 2))), build)


def blueprint_storage(meta: RunMeta, target: np.ndarray):
    """A fresh in-memory blueprint stream holding the cached blueprint chunks (≈0.7 ms, not 5)."""
    from rerun.recording_stream import RecordingStream

    stream = RecordingStream._from_native(rerun_bindings.new_blueprint(
        application_id=L.APPLICATION_ID, make_default=False, make_thread_default=False,
        default_enabled=True))
    stream.send_chunks(blueprint_chunks(meta, target))
    return stream.memory_recording().storage
