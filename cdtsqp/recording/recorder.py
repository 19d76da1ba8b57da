"""Write a run to a Rerun recording (.rrd) after the run, and open it in the viewer.

Every per-tick entity is a column of one Arrow record batch, split into one chunk per entity by
Rerun in a single native call (:mod:`cdtsqp.recording.rrd_columns`); static content (geometry, styles,
axes) goes out as chunks built once per process. All chunks are sent in one ``send_chunks``
call. The analysed quantities are float64 Scalars so that
:func:`cdtsqp.recording.reader.read_recording` gives back the exact RunLog; transforms (float32) only
serve the 3D view. The layout is in :mod:`cdtsqp.recording.layout`.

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
import rerun_bindings
from rerun.chunk import Chunk

from cdtsqp.recording import closest, events, view
from cdtsqp.recording import layout as L
from cdtsqp.recording import mjcf_scene, pin_scene
from cdtsqp.recording.paths import atomic_path
from cdtsqp.recording.rrd_columns import Columns, cached, static_chunk
from cdtsqp.run.runlog import RunLog, RunMeta

_PRIM_SIZE = {"pose": 8, "orientation": 4, "translation": 4, "distance": 1}
_GREY = (150, 150, 150, 255)
_BLUE = (31, 119, 180, 255)
_ORANGE = (255, 127, 14, 255)
_TARGET = (220, 40, 200, 255)
_PAYLOAD = (140, 90, 50, 255)  # the MuJoCo tray's colour
_HAND_AXIS = 0.05  # [m]
_XA_AXIS = 0.08  # [m]
DISPLAY_TOL = 1e-3  # [rad] joint travel between two redraws of the 3D robot


def _hamilton() -> np.ndarray:
    """(16, 4) M with vec(a b) = vec(a ⊗ b outer) M: the Hamilton product as one matrix product."""
    m = np.zeros((4, 4, 4))
    for i, j, k, sign in [(0, 0, 0, 1), (0, 1, 1, -1), (0, 2, 2, -1), (0, 3, 3, -1),
                          (1, 0, 1, 1), (1, 1, 0, 1), (1, 2, 3, 1), (1, 3, 2, -1),
                          (2, 0, 2, 1), (2, 1, 3, -1), (2, 2, 0, 1), (2, 3, 1, 1),
                          (3, 0, 3, 1), (3, 1, 2, 1), (3, 2, 1, -1), (3, 3, 0, 1)]:
        m[j, k, i] = sign  # out_i += sign a_j b_k
    return m.reshape(16, 4)


_H = _hamilton()


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of rows of quaternions [w, x, y, z] (…, 4)."""
    a, b = np.broadcast_arrays(a, b)
    outer = a[..., :, None] * b[..., None, :]
    return outer.reshape(*outer.shape[:-2], 16) @ _H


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


def meta_document(log: RunLog) -> str:
    """The JSON stored at /cdtsqp/meta: marks the file as a cdtsqp recording."""
    return json.dumps({"format": L.FORMAT_NAME, "format_version": L.FORMAT_VERSION,
                       "ticks": log.ticks, "status_names": list(log.status_names),
                       "meta": log.meta.to_dict()}, indent=1)


def _static(path: str, kind: str, *args) -> Chunk:
    """A static chunk of ``_ARCHETYPES[kind](*args)``, built once per process per (path, kind, args)."""
    return cached(("recorder", path, kind, args), lambda: static_chunk(path, _ARCHETYPES[kind](*args)))


_ARCHETYPES = {
    "lines": lambda names, colors, widths: rr.SeriesLines(
        names=list(names), colors=list(colors) if colors else None, widths=list(widths) if widths else None),
    "axes": lambda length: rr.TransformAxes3D(length),
    "arrow": lambda label: rr.Arrows3D.from_fields(labels=[label], colors=[[255, 200, 0, 255]], radii=[0.002]),
    "mark": lambda label: rr.Points3D.from_fields(colors=[_TARGET], radii=[0.008], labels=[label]),
    "coords": lambda: rr.ViewCoordinates.RIGHT_HAND_Z_UP,
}


class _Writer:
    """The columns of one file's per-tick entities, and its static chunks."""

    def __init__(self, log: RunLog):
        self.log = log
        self.static: list[Chunk] = []
        self.cols = Columns(L.TICK, np.arange(log.ticks), L.SIM_TIME, log.t) if log.ticks else None

    def scalars(self, path: str, values: np.ndarray, names: list[str] | None = None,
                colors: list | None = None, widths: list | None = None) -> None:
        if names is not None:
            self.static.append(_static(path, "lines", tuple(names), tuple(map(tuple, colors or ())),
                                       tuple(widths or ())))
        self.cols.scalars(path, values)

    def arrow_style(self, path: str, label: str) -> Chunk:
        """The static style of an arrow entity (recording/closest.py draws closest points with it)."""
        return _static(path, "arrow", label)


def _plots(w: _Writer) -> None:
    log, m = w.log, w.log.meta
    T, k = log.ticks, len(m.task_names)
    if k:
        tol = np.broadcast_to([m.tolerances[name] for name in m.task_names], (T, k))
        w.scalars(L.PLOT_TASKS, np.hstack([log.err, tol]), widths=[2.0] * k + [1.0] * k,
                  names=[f"‖e‖ {name}" for name in m.task_names] + [f"tol {name}" for name in m.task_names])
    w.scalars(L.PLOT_SIGMA, np.column_stack([log.sigma_min, log.damping]),
              names=["σ_min", "damping λ"], colors=[_BLUE, _ORANGE])
    for j, (name, p) in enumerate(zip(m.joint_names, L.parts(m.joint_names))):
        lim = np.column_stack([log.q[:, j], np.full(T, m.q_min[j]), np.full(T, m.q_max[j])])
        w.scalars(L.plot_q(p), lim, names=[name, "q_min", "q_max"],
                  colors=[_BLUE, _GREY, _GREY], widths=[2.0, 1.0, 1.0])
    w.scalars(L.PLOT_QDOT, log.qdot, names=list(m.joint_names))
    w.scalars(L.PLOT_TIMING, np.column_stack([log.tick_us, log.solve_us]),
              names=["tick µs", "solve µs"])
    legend = ", ".join(f"{c}={s}" for c, s in enumerate(log.status_names))
    w.scalars(L.PLOT_STATUS, np.column_stack([log.status, log.fallback, log.chi]),
              names=[f"status ({legend})", "fallback", "χ"])
    w.cols.scalars(L.DATA, np.hstack([log.t[:, None], log.at_stop, log.x1, log.x2, log.x_a, log.x_r]))


def _frame(w: _Writer, path: str, p: np.ndarray, r: np.ndarray) -> None:
    w.cols.vectors(path, "Transform3D", "translation", p)
    w.cols.vectors(path, "Transform3D", "quaternion", r[..., [1, 2, 3, 0]])


def _frames(w: _Writer) -> None:
    log = w.log
    (p1, r1), (p2, r2), (pa, ra) = _pose(log.x1), _pose(log.x2), _pose(log.x_a)
    for path, p, r in ((L.HANDS[0], p1, r1), (L.HANDS[1], p2, r2)):
        w.static.append(_static(path, "axes", _HAND_AXIS))
        _frame(w, path, p, r)
    w.static.append(_static(L.X_A, "axes", _XA_AXIS))
    _frame(w, L.X_A, pa, ra)
    p_r, _ = _pose(log.x_r)
    w.static.append(_static(L.X_R, "arrow", "x_r"))
    w.cols.vectors(L.X_R, "Arrows3D", "origins", p2)
    w.cols.vectors(L.X_R, "Arrows3D", "vectors", _rotate(r2, p_r))
    _targets(w, p1, r2, p2, pa)
    if log.meta.payload is not None:
        _payload(w, p1, r1, p2, pa, ra)
    _paths(w, pa)


def _payload(w: _Writer, p1: np.ndarray, r1: np.ndarray, p2: np.ndarray, pa: np.ndarray, ra: np.ndarray) -> None:
    """The carried box at its real size, as the simulator holds it (mujoco_sim.py): world-aligned
    between the hands at the start; then welded (``rigid``) it moves with hand 1, pose(t) =
    X1(t) X1(0)⁻¹ (I, mid₀); carried by both hands (``carried``) it is the tray of the CDTS, drawn
    at the absolute pose, pose(t) = (R_a(t) R_a(0)ᵀ, p_a(t))."""
    if w.log.meta.payload_grasp == "carried":
        pos, dr = pa, _qmul(ra, _conj(ra[0]))
    else:
        mid0 = 0.5 * (p1[0] + p2[0])
        dr = _qmul(r1, _conj(r1[0]))  # R1(t) R1(0)ᵀ
        pos = p1 + _rotate(dr, np.broadcast_to(mid0 - p1[0], p1.shape))
    w.static.append(static_chunk(L.PAYLOAD, rr.Boxes3D(half_sizes=[w.log.meta.payload], colors=[_PAYLOAD],
                                                     fill_mode="solid", labels=["payload"])))
    _frame(w, L.PAYLOAD, pos, dr)


def _paths(w: _Writer, pa: np.ndarray) -> None:
    """A moving absolute target's reference path (RunMeta.reference_paths, docs/design.md §4.1)
    as a static line beside the path x_a actually took."""
    m = w.log.meta
    for task, tp in zip(m.task_names, L.parts(m.task_names)):
        ref, prims = m.reference_paths.get(task), m.task_primitives.get(task, [])
        if not ref or not prims or not prims[0].startswith("absolute"):
            continue
        every = max(1, -(-len(pa) // 2000))
        w.static.append(static_chunk(f"{L.TARGETS}/{tp}/reference_path", rr.LineStrips3D(
            [ref], colors=[_TARGET], radii=[0.0015], labels=[f"{task} reference"])))
        w.static.append(static_chunk(f"{L.TARGETS}/{tp}/actual_path", rr.LineStrips3D(
            [pa[::every]], colors=[_BLUE], radii=[0.001], labels=[f"{task} actual"])))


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


def _targets(w: _Writer, p1: np.ndarray | None, r2: np.ndarray | None, p2: np.ndarray | None,
             pa: np.ndarray | None) -> None:
    """Absolute targets static in the world; relative ones where hand 1 should be (per tick).

    The poses are None when the log has no ticks (then only the absolute targets are drawn).
    """
    m, T = w.log.meta, w.log.ticks
    for task, tp in zip(m.task_names, L.parts(m.task_names)):
        for i, (prim, c) in enumerate(_split_target(m, task)):
            path = f"{L.TARGETS}/{tp}/{i}_{prim}"
            if prim == "absolute_pose":
                p, r = _pose(c)
                w.static.append(static_chunk(path, rr.Transform3D(translation=p, quaternion=r[[1, 2, 3, 0]]),
                                             rr.TransformAxes3D(_XA_AXIS)))
            elif prim == "absolute_translation":
                w.static.append(static_chunk(path, rr.Points3D([c[1:]], colors=[_TARGET], radii=[0.008],
                                                               labels=[task])))
            elif prim == "absolute_orientation" and T:
                w.static.append(static_chunk(path, rr.Transform3D(translation=pa[0], quaternion=c[[1, 2, 3, 0]]),
                                             rr.TransformAxes3D(_XA_AXIS)))
            elif prim in ("relative_pose", "relative_translation") and T:
                pr = _pose(c)[0] if prim == "relative_pose" else c[1:]
                w.static.append(_static(path, "mark", task))
                w.cols.vectors(path, "Points3D", "positions", p2 + _rotate(r2, np.broadcast_to(pr, p2.shape)))
            elif prim == "relative_orientation" and T:
                w.static.append(_static(path, "axes", _HAND_AXIS))
                _frame(w, path, p1, _qmul(r2, np.broadcast_to(c, r2.shape)))


def _scene(model_path: Path):
    """The MJCF model and its geometry chunks, loaded once per process per file version."""
    model_path = Path(model_path)
    if not model_path.is_file():
        mjcf_scene.load_model(model_path)  # raises the RobotError naming the file
    st = model_path.stat()

    def load():
        model = mjcf_scene.load_model(model_path)
        return model, mjcf_scene.geometry(model, model_path)
    return cached(("recorder_model", str(model_path.resolve()), st.st_mtime_ns, st.st_size), load)


def display_rows(q: np.ndarray, tol: float = DISPLAY_TOL) -> np.ndarray:
    """Ticks at which the 3D robot is redrawn: the first, the last, and each one after which the
    joints have travelled ``tol`` [rad] (max over joints, summed over ticks) since the last.

    Between two drawn ticks no joint has moved more than ``tol`` plus one tick's motion, so the
    drawn links are off by at most that (display only: Θ itself is in /plots/q at every tick).
    """
    if len(q) < 3:
        return np.arange(len(q))
    travel = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(q, axis=0)).max(axis=1))])  # [rad]
    step = np.floor(travel / tol)
    keep = np.flatnonzero(np.diff(step) > 0) + 1
    return np.unique(np.concatenate([[0], keep, [len(q) - 1]]))


def _start_target(log: RunLog) -> np.ndarray:
    """The absolute position x_a at the first tick [m] (the camera's target)."""
    if not log.ticks:
        return np.zeros(3)
    x = log.x_a[0]
    return 2.0 * _qmul(x[4:], _conj(x[:4]))[1:]


def _chunks(log: RunLog, model_path: Path | None) -> list[Chunk]:
    """Every chunk of the recording of ``log`` (geometry first, then plots, frames, events)."""
    w = _Writer(log)
    w.static += [static_chunk(L.META, rr.TextDocument(meta_document(log), media_type="text/plain")),
                 _static(L.WORLD, "coords")]
    robot = None
    if model_path is not None and Path(model_path).suffix.lower() == ".urdf":  # Pinocchio draws a URDF
        sc = pin_scene.scene(model_path)  # before any file is opened: a bad model leaves no file
        rows = display_rows(log.q)
        robot = Columns(L.TICK, rows, L.SIM_TIME, log.t[rows]) if log.ticks else None
        pos, quat = pin_scene.tracks(sc, tuple(log.meta.joint_names), log.q[rows], source=str(model_path))
        w.static += sc.chunks + pin_scene.poses(robot, sc.paths, pos, quat)
    elif model_path is not None:  # before any file is opened: a bad model leaves no file
        model, geometry = _scene(model_path)
        qadr = mjcf_scene.qpos_addresses(model, log.meta.joint_names, str(model_path))
        rows = display_rows(log.q)
        robot = Columns(L.TICK, rows, L.SIM_TIME, log.t[rows]) if log.ticks else None
        xpos, xquat = mjcf_scene.body_tracks(model, qadr, log.q[rows])
        w.static += geometry.chunks + mjcf_scene.body_poses(robot, geometry.paths, xpos, xquat)
    if log.ticks:
        _plots(w)
        _frames(w)
        closest.margins(w, log)  # constraints: margins, and closest points where the robot is drawn
        if model_path is not None:
            closest.closest_points(w, log)
    else:
        _targets(w, None, None, None, None)
    temporal = (w.cols.chunks() if w.cols is not None else []) + (robot.chunks() if robot else [])
    return w.static + temporal + events.event_chunks(log)


def write_recording(log: RunLog, path: Path, *, model_path: Path | None = None) -> Path:
    """Write the whole run to ``path`` (.rrd) and return it.

    ``model_path``: the MJCF (drawn through MuJoCo) or URDF (through Pinocchio) whose geometry is drawn; None uses ``log.meta.model_path`` (and an
    empty one draws no robot, only the frames). The file appears atomically (written aside,
    then renamed), so a reader never sees a half-written recording under ``path``.
    """
    path = Path(path)
    model_path = Path(model_path) if model_path else (
        Path(log.meta.model_path) if log.meta.model_path else None)
    chunks = _chunks(log, model_path)
    with atomic_path(path) as part:  # docs/design.md §7: temp file in the same folder, then os.replace
        rec = rr.RecordingStream(L.APPLICATION_ID, recording_id=str(uuid.uuid4()))
        rec.set_log_time_enabled(False)
        try:
            rerun_bindings.save(path=str(part), default_blueprint=view.blueprint_storage(
                log.meta, _start_target(log), view.legend_corners(log)),
                                recording=rec.to_native())
            rec.send_chunks(chunks)
            rec.flush()
        finally:
            rec.disconnect()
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
