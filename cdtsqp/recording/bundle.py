"""Several runs in ONE Rerun file: a recording per controller plus an overlay recording.

Rerun keeps runs apart by recording id; a viewer opening the file lists every controller's run
(application ``cdtsqp``, sharing the run blueprint) and one more recording (application
``cdtsqp-compare``) where the key series of all controllers sit side by side in the same plots:
task error norms, σ_min, damping, the largest |q̇| and the tick time. Rerun 0.41 writes a
footer with a chunk manifest into every file, so files cannot simply be concatenated: each
recording is written on its own (:func:`cdtsqp.recording.recorder.write_recording`) and the files are
joined with Rerun's own ``rerun rrd merge``. :func:`read_bundle` reads every cdtsqp run back.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import uuid
import warnings
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from cdtsqp.errors import RecordingError
from cdtsqp.recording import layout as L
from cdtsqp.recording.reader import read_recording
from cdtsqp.recording.recorder import write_recording
from cdtsqp.run.runlog import RunLog

OVERLAY_APP = "cdtsqp-compare"
OVERLAY = "/compare"


# One colour per run, the same in every overlay panel, so the one legend names them all [RGBA].
PALETTE = [(31, 119, 180, 255), (255, 127, 14, 255), (44, 160, 44, 255), (214, 39, 40, 255),
           (148, 103, 189, 255), (140, 86, 75, 255), (227, 119, 194, 255), (127, 127, 127, 255),
           (188, 189, 34, 255), (23, 190, 207, 255), (174, 199, 232, 255), (255, 187, 120, 255),
           (152, 223, 138, 255), (255, 152, 150, 255), (197, 176, 213, 255), (196, 156, 148, 255),
           (247, 182, 210, 255), (199, 199, 199, 255), (219, 219, 141, 255), (158, 218, 229, 255)]


def _overlay_blueprint(task_names: list[str]) -> rrb.Blueprint:
    """Task errors in a grid, σ_min, damping, max |q̇| and tick time below; one legend (the first
    task panel's top-right corner, where the errors have decayed), the others hidden: every run
    has one colour in every panel. The time panel is on seconds."""
    tp = L.parts(task_names)
    hidden = rrb.PlotLegend(visible=False)
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Grid(*[rrb.TimeSeriesView(origin=f"{OVERLAY}/tasks/{p}", name=f"‖e‖ {n}",
                                          plot_legend=rrb.PlotLegend(corner="RightTop") if i == 0 else hidden)
                       for i, (n, p) in enumerate(zip(task_names, tp))], name="task error norms"),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin=f"{OVERLAY}/sigma_min", name="σ_min [1]", plot_legend=hidden),
                rrb.TimeSeriesView(origin=f"{OVERLAY}/damping", name="damping λ [1]", plot_legend=hidden),
                rrb.TimeSeriesView(origin=f"{OVERLAY}/qdot_max", name="max |q̇| [rad/s]", plot_legend=hidden),
                rrb.TimeSeriesView(origin=f"{OVERLAY}/tick_us", name="tick time [µs]", plot_legend=hidden)),
            row_shares=[3, 2]),
        rrb.TimePanel(timeline=L.SIM_TIME, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"))


def write_overlay(logs: list[RunLog], path: Path, title: str) -> Path:
    """The overlay recording: one series per controller in each of the comparison plots."""
    tasks: list[str] = []
    for log in logs:
        tasks += [t for t in log.meta.task_names if t not in tasks]
    rec = rr.RecordingStream(OVERLAY_APP, recording_id=f"{title}-{uuid.uuid4().hex[:8]}")
    rec.set_log_time_enabled(False)
    rec.save(path, default_blueprint=_overlay_blueprint(tasks))
    try:
        rec.send_recording_name(title)
        tparts = dict(zip(tasks, L.parts(tasks)))
        cparts = L.parts([log.meta.controller for log in logs])
        for i, (log, cp) in enumerate(zip(logs, cparts)):
            if not log.ticks:
                continue
            idx = [rr.TimeColumn(L.TICK, sequence=np.arange(log.ticks)),
                   rr.TimeColumn(L.SIM_TIME, duration=log.t)]

            def send(entity: str, values: np.ndarray, log=log, idx=idx, color=PALETTE[i % len(PALETTE)]) -> None:
                rec.log(entity, rr.SeriesLines(names=[log.meta.controller], colors=[color]), static=True)
                rec.send_columns(entity, indexes=idx, columns=rr.Scalars.columns(
                    scalars=np.ascontiguousarray(values, np.float64)))

            for j, name in enumerate(log.meta.task_names):
                send(f"{OVERLAY}/tasks/{tparts[name]}/{cp}", log.err[:, j])
            send(f"{OVERLAY}/sigma_min/{cp}", log.sigma_min)
            send(f"{OVERLAY}/damping/{cp}", log.damping)
            send(f"{OVERLAY}/qdot_max/{cp}", np.abs(log.qdot).max(axis=1))
            send(f"{OVERLAY}/tick_us/{cp}", log.tick_us)
        rec.flush()
    finally:
        rec.disconnect()
    return path


def _merge(parts: list[Path], out: Path) -> None:
    """``rerun rrd merge`` (the bundled CLI of rerun-sdk) into ``out``."""
    cmd = [sys.executable, "-m", "rerun_cli", "rrd", "merge", *map(str, parts), "-o", str(out)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise RecordingError(out, "", "a merged .rrd written by `rerun rrd merge`", str(exc)) from None
    if proc.returncode != 0 or not out.is_file():
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["no output"]
        raise RecordingError(out, "", "a merged .rrd written by `rerun rrd merge`", tail[0])


def write_bundle(logs: list[RunLog], path: Path, *, title: str = "compare",
                 model_path: Path | None = None) -> Path:
    """Write every run (one recording each) and the overlay into the single file ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="cdtsqp-bundle-", dir=path.parent) as tmp:
        parts = []
        for i, log in enumerate(logs):
            parts.append(write_recording(log, Path(tmp) / f"run{i}.rrd", model_path=model_path))
        parts.append(write_overlay(logs, Path(tmp) / "overlay.rrd", title))
        merged = Path(tmp) / "merged.rrd"
        _merge(parts, merged)
        os.replace(merged, path)
    return path


def read_bundle(path: Path) -> list[RunLog]:
    """Every cdtsqp run in a bundle (or a single recording), in the file's order (match by controller)."""
    path = Path(path)
    if not path.is_file():
        raise RecordingError(path, "", "an existing .rrd recording", "no such file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # (read_recording reports a missing footer itself)
            reader = rr.chunk.RrdReader(path)
            entries = [e for e in reader.recordings() if e.application_id == L.APPLICATION_ID]
    except Exception:  # truncated, corrupt, not an RRD: read_recording names the cause precisely
        entries = []
    if len(entries) <= 1:
        return [read_recording(path)]
    logs = []
    with tempfile.TemporaryDirectory(prefix="cdtsqp-read-") as tmp:
        for i, e in enumerate(entries):
            one = Path(tmp) / f"{i}.rrd"
            reader.stream(store=e).write_rrd(one, application_id=e.application_id, recording_id=e.recording_id)
            logs.append(read_recording(one))
    return logs
