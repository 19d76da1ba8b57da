"""Write a run to a Rerun recording (.rrd) after the run, and open it in the viewer.

Everything per tick goes through ``send_columns``, one call per entity (each call has a fixed
cost of ~0.1–0.3 ms whatever its length, so series are batched per entity). The analysed
quantities are float64 Scalars so that :func:`cdtsqp.recording.read_recording` gives back the
exact RunLog; transforms (float32) only serve the 3D view. The layout is in
:mod:`cdtsqp.recording_layout`.

The relative pose is drawn as an arrow from hand 2 to ``x2·x_r``: its translation, seen in the
world, is ``R2 p_r``, so the arrow tip lands on hand 1 exactly when the logged ``x_r`` is
consistent with the logged hands (a visible check). Its rotation is the one between the two
hand frames, which are drawn.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from cdtsqp import mjcf_scene
from cdtsqp import recording_layout as L
from cdtsqp.runlog import RunLog, RunMeta

_PRIM_SIZE = {"pose": 8, "orientation": 4, "translation": 4, "distance": 1}
_GREY = [150, 150, 150, 255]
_HAND_AXIS = 0.05  # [m]
_XA_AXIS = 0.08  # [m]


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of rows of quaternions [w, x, y, z] (…, 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw],
                    axis=-1)


def _conj(r: np.ndarray) -> np.ndarray:
    return r * np.array([1.0, -1.0, -1.0, -1.0])


def _pose(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation p [m] (…, 3) and rotation r (…, 4) of unit dual quaternions x = r + ε ½ p r."""
    r = x[..., :4]
    return 2.0 * _qmul(x[..., 4:], _conj(r))[..., 1:], r


def _rotate(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    """r v r* for rows of quaternions r (…, 4) and vectors v (…, 3)."""
    pv = np.concatenate([np.zeros(v.shape[:-1] + (1,)), v], axis=-1)
    return _qmul(_qmul(r, pv), _conj(r))[..., 1:]


def _tf_columns(p: np.ndarray, r: np.ndarray):
    return rr.Transform3D.columns(translation=p, quaternion=r[..., [1, 2, 3, 0]])


def blueprint(meta: RunMeta) -> rrb.Blueprint:
    """3D view and events on the left; task errors, σ_min/damping and tabbed plots on the right."""
    joints = [rrb.TimeSeriesView(origin=L.plot_q(p), name=j)
              for j, p in zip(meta.joint_names, L.parts(meta.joint_names))]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin=L.WORLD, name="robot and CDTS frames"),
                rrb.TextLogView(origin=L.LOG, name="events"),
                row_shares=[4, 1]),
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/plots/tasks", name="task error norms ‖e‖ and tolerances"),
                rrb.TimeSeriesView(origin=L.PLOT_SIGMA, name="σ_min and damping"),
                rrb.Tabs(
                    rrb.Grid(*joints, name="joint positions and limits [rad]"),
                    rrb.TimeSeriesView(origin=L.PLOT_QDOT, name="q̇ [rad/s]"),
                    rrb.TimeSeriesView(origin=L.PLOT_TIMING, name="tick and solve time [µs]"),
                    rrb.TimeSeriesView(origin=L.PLOT_STATUS, name="solver status and fallback"),
                    rrb.TimeSeriesView(origin=L.PLOT_CHI, name="χ"),
                    rrb.TextDocumentView(origin=L.META, name="run metadata"),
                    active_tab=0),
                row_shares=[1, 1, 2]),
            column_shares=[3, 2]),
        collapse_panels=True)


def meta_document(log: RunLog) -> str:
    """The JSON stored at /cdtsqp/meta: marks the file as a cdtsqp recording."""
    return json.dumps({"format": L.FORMAT_NAME, "format_version": L.FORMAT_VERSION,
                       "ticks": log.ticks, "status_names": list(log.status_names),
                       "meta": log.meta.to_dict()}, indent=1)


class _Writer:
    """One file's stream; counts its send_columns calls (the fixed cost that dominates)."""

    def __init__(self, rec: rr.RecordingStream, log: RunLog):
        self.rec, self.log, self.calls = rec, log, 0
        T = log.ticks
        self.idx = [rr.TimeColumn(L.TICK, sequence=np.arange(T)),
                    rr.TimeColumn(L.SIM_TIME, duration=log.t)] if T else None

    def columns(self, path: str, columns) -> None:
        if self.idx is not None:
            self.rec.send_columns(path, indexes=self.idx, columns=columns)
            self.calls += 1

    def scalars(self, path: str, values: np.ndarray, names: list[str] | None = None,
                colors: list | None = None, widths: list | None = None) -> None:
        if names is not None:
            self.rec.log(path, rr.SeriesLines(names=names, colors=colors, widths=widths), static=True)
        self.columns(path, rr.Scalars.columns(scalars=np.ascontiguousarray(values, np.float64)))


def _plots(w: _Writer) -> None:
    log, m = w.log, w.log.meta
    T = log.ticks
    for j, (name, p) in enumerate(zip(m.task_names, L.parts(m.task_names))):
        tol = np.full(T, m.tolerances[name])
        w.scalars(L.plot_task(p), np.column_stack([log.err[:, j], tol]),
                  names=[f"‖e‖ {name}", f"tol {name}"], widths=[2.0, 1.0])
    w.scalars(L.PLOT_SIGMA, np.column_stack([log.sigma_min, log.damping]),
              names=["σ_min", "damping λ"])
    w.scalars(L.PLOT_CHI, log.chi, names=["χ"])
    for j, (name, p) in enumerate(zip(m.joint_names, L.parts(m.joint_names))):
        lim = np.column_stack([log.q[:, j], np.full(T, m.q_min[j]), np.full(T, m.q_max[j])])
        w.scalars(L.plot_q(p), lim, names=[name, "q_min", "q_max"],
                  colors=[[31, 119, 180, 255], _GREY, _GREY], widths=[2.0, 1.0, 1.0])
    w.scalars(L.PLOT_QDOT, log.qdot, names=list(m.joint_names))
    w.scalars(L.PLOT_TIMING, np.column_stack([log.tick_us, log.solve_us]),
              names=["tick µs", "solve µs"])
    legend = ", ".join(f"{c}={s}" for c, s in enumerate(log.status_names))
    w.scalars(L.PLOT_STATUS, np.column_stack([log.status, log.fallback]),
              names=[f"status ({legend})", "fallback"])
    w.scalars(L.DATA_T, log.t)
    w.scalars(L.DATA_STOP, log.at_stop.astype(np.float64))
    w.scalars(L.DATA_POSES, np.hstack([log.x1, log.x2, log.x_a, log.x_r]))


def _frames(w: _Writer) -> None:
    log, rec = w.log, w.rec
    (p1, r1), (p2, r2), (pa, ra) = _pose(log.x1), _pose(log.x2), _pose(log.x_a)
    for path, p, r in ((L.HANDS[0], p1, r1), (L.HANDS[1], p2, r2)):
        rec.log(path, rr.TransformAxes3D(_HAND_AXIS), static=True)
        w.columns(path, _tf_columns(p, r))
    rec.log(L.X_A, rr.TransformAxes3D(_XA_AXIS), static=True)
    w.columns(L.X_A, _tf_columns(pa, ra))
    p_r, _ = _pose(log.x_r)
    rec.log(L.X_R, rr.Arrows3D.from_fields(labels=["x_r"], colors=[[255, 200, 0, 255]],
                                           radii=[0.002]), static=True)
    w.columns(L.X_R, rr.Arrows3D.columns(origins=p2, vectors=_rotate(r2, p_r)))
    _targets(w, p1, r2, p2, pa)


def _split_target(meta: RunMeta, task: str) -> list[tuple[str, np.ndarray]]:
    """(primitive, coefficients) pairs of a task's target; [] when they cannot be matched."""
    prims, target = meta.task_primitives.get(task, []), np.asarray(meta.targets.get(task, []))
    sizes = [_PRIM_SIZE.get(p.split("_", 1)[-1], -1) for p in prims]
    if len(prims) == 1 and prims[0].endswith("translation") and len(target) == 3:
        return [(prims[0], np.concatenate([[0.0], target]))]
    if not prims or -1 in sizes or sum(sizes) != len(target):
        return []
    out, k = [], 0
    for p, s in zip(prims, sizes):
        out.append((p, target[k:k + s]))
        k += s
    return out


def _targets(w: _Writer, p1: np.ndarray, r2: np.ndarray, p2: np.ndarray, pa: np.ndarray) -> None:
    """Absolute targets static in the world; relative ones where hand 1 should be (per tick)."""
    rec, m, T = w.rec, w.log.meta, w.log.ticks
    color = [[220, 40, 200, 255]]
    for task, tp in zip(m.task_names, L.parts(m.task_names)):
        for i, (prim, c) in enumerate(_split_target(m, task)):
            path = f"{L.TARGETS}/{tp}/{i}_{prim}"
            if prim == "absolute_pose":
                p, r = _pose(c)
                rec.log(path, rr.Transform3D(translation=p, quaternion=r[[1, 2, 3, 0]]), static=True)
                rec.log(path, rr.TransformAxes3D(_XA_AXIS), static=True)
            elif prim == "absolute_translation":
                rec.log(path, rr.Points3D([c[1:]], colors=color, radii=[0.008],
                                          labels=[task]), static=True)
            elif prim == "absolute_orientation" and T:
                rec.log(path, rr.Transform3D(translation=pa[0], quaternion=c[[1, 2, 3, 0]]),
                        static=True)
                rec.log(path, rr.TransformAxes3D(_XA_AXIS), static=True)
            elif prim in ("relative_pose", "relative_translation") and T:
                pr = _pose(c)[0] if prim == "relative_pose" else c[1:]
                goal = p2 + _rotate(r2, np.broadcast_to(pr, p2.shape))
                rec.log(path, rr.Points3D.from_fields(colors=color, radii=[0.008],
                                                      labels=[task]), static=True)
                w.columns(path, rr.Points3D.columns(positions=goal))
            elif prim == "relative_orientation" and T:
                rg = _qmul(r2, np.broadcast_to(c, r2.shape))
                rec.log(path, rr.TransformAxes3D(_HAND_AXIS), static=True)
                w.columns(path, _tf_columns(p1, rg))


def _events(w: _Writer) -> None:
    ev = w.log.events
    if not ev:
        return
    levels = {"info": rr.TextLogLevel.INFO, "warn": rr.TextLogLevel.WARN,
              "error": rr.TextLogLevel.ERROR}
    log = w.log
    ticks = np.array([e.tick for e in ev])
    inside = (ticks >= 0) & (ticks < log.ticks)  # at a logged tick: the same sim_time as its data
    sim = np.where(inside, log.t[np.clip(ticks, 0, max(log.ticks - 1, 0))] if log.ticks else 0.0,
                   ticks * log.meta.dt)
    w.rec.send_columns(L.LOG, indexes=[rr.TimeColumn(L.TICK, sequence=ticks),
                                       rr.TimeColumn(L.SIM_TIME, duration=sim)],
                       columns=rr.TextLog.columns(text=[e.text for e in ev],
                                                  level=[levels[e.level] for e in ev]))
    w.calls += 1


def write_recording(log: RunLog, path: Path, *, model_path: Path | None = None) -> Path:
    """Write the whole run to ``path`` (.rrd) and return it.

    ``model_path``: the MJCF whose geometry is drawn; None uses ``log.meta.model_path`` (and an
    empty one draws no robot, only the frames). The file appears atomically (written aside,
    then renamed), so a reader never sees a half-written recording under ``path``.
    """
    path = Path(path)
    model_path = Path(model_path) if model_path else (
        Path(log.meta.model_path) if log.meta.model_path else None)
    scene = None
    if model_path is not None:  # load before opening the file: a bad model leaves no file
        model = mjcf_scene.load_model(model_path)
        qadr = mjcf_scene.qpos_addresses(model, log.meta.joint_names, str(model_path))
        scene = model, mjcf_scene.body_tracks(model, qadr, log.q)
    path.parent.mkdir(parents=True, exist_ok=True)
    part = path.with_name(path.name + ".part")
    rec = rr.RecordingStream(L.APPLICATION_ID, recording_id=str(uuid.uuid4()))
    rec.set_log_time_enabled(False)
    rec.save(part, default_blueprint=blueprint(log.meta))
    try:
        w = _Writer(rec, log)
        rec.log(L.META, rr.TextDocument(meta_document(log), media_type="text/plain"), static=True)
        rec.log(L.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if scene is not None:
            model, (xpos, xquat) = scene
            paths = mjcf_scene.log_geometry(rec, model)
            w.calls += mjcf_scene.send_body_poses(rec, paths, xpos, xquat, w.idx)
        if log.ticks:
            _plots(w)
            _frames(w)
        _events(w)
        rec.flush()
    finally:
        rec.disconnect()
    os.replace(part, path)
    return path


def spawn_viewer(path: Path) -> str:
    """Open the Rerun viewer on ``path`` if there is a display; return what happened (one line)."""
    path = Path(path).resolve()
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return f"recording written to {path}; no display here: open it with `rerun {path}`"
    exe = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(exe).exists():
        return f"recording written to {path}; rerun viewer not found: open it with `rerun {path}`"
    subprocess.Popen([exe, str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                     start_new_session=True)
    return f"opened {path} in the Rerun viewer"
