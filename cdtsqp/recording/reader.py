"""Read a cdtsqp recording back into a RunLog with Rerun's own reader, and export it to CSV.

``read_recording`` goes through ``rr.chunk.RrdReader`` (the tick-indexed data through the
DataFusion reader, the sparse events and the static metadata through the chunks). Every failure
is a :class:`~cdtsqp.errors.RecordingError` naming the file: missing, truncated, corrupt, or a
valid .rrd that is not a cdtsqp recording.
"""

from __future__ import annotations

import csv
import json
import warnings
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pyarrow as pa
import rerun as rr

from cdtsqp.errors import RecordingError
from cdtsqp.recording import layout as L
from cdtsqp.recording.closest import PLOT_CONSTRAINTS
from cdtsqp.recording.paths import atomic_path
from cdtsqp.run.runlog import Event, RunLog, RunMeta

_LEVELS = {"INFO": "info", "WARN": "warn", "ERROR": "error"}


class RecordingInfo(NamedTuple):
    """What a recording holds: its entities and the range of each timeline."""

    path: str
    application_id: str
    recording_id: str
    entities: list[str]
    timelines: dict[str, tuple[float, float]]  # tick: (first, last); sim_time: [s]

    def to_dict(self) -> dict[str, Any]:
        return {"path": self.path, "application_id": self.application_id,
                "recording_id": self.recording_id, "entities": self.entities,
                "timelines": {k: list(v) for k, v in self.timelines.items()}}


def _open(path: Path) -> tuple[rr.chunk.RrdReader, rr.chunk.ChunkStore]:
    """Open and load a .rrd, turning every reader failure into a RecordingError."""
    src = str(path)
    if not Path(path).is_file():
        raise RecordingError(src, "", "an existing .rrd recording", "no such file")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            reader = rr.chunk.RrdReader(path)
            if any("no footer" in str(w.message) for w in caught):
                raise RecordingError(src, "", "a complete .rrd recording",
                                     "a file with no footer: truncated, or its writer was interrupted")
            return reader, reader.stream().collect()  # (a bundle's "several stores" warning: not for users)
    except RecordingError:
        raise
    except Exception as e:  # the reader raises RuntimeError / ValueError with a reason
        msg = str(e)
        if "FourCC" in msg or "Not an RRD" in msg:
            raise RecordingError(src, "", "a Rerun .rrd recording", "not an RRD file") from None
        if "exceeds file size" in msg or "too small" in msg or "decode" in msg:
            raise RecordingError(src, "", "a complete .rrd recording",
                                 f"truncated or corrupt ({msg.split(': ', 1)[-1]})") from None
        raise RecordingError(src, "", "a readable .rrd recording", msg) from None


def _batches(store: rr.chunk.ChunkStore, entity: str) -> list[pa.RecordBatch]:
    return [c.to_record_batch() for c in store.stream().to_chunks() if c.entity_path == entity]


def _meta(store: rr.chunk.ChunkStore, src: str) -> dict[str, Any]:
    batches = [b for b in _batches(store, L.META) if "TextDocument:text" in b.schema.names]
    if not batches:
        raise RecordingError(src, L.META, "a cdtsqp recording (static entity with the run's "
                             "metadata)", "no such entity: not written by cdtsqp")
    try:
        doc = json.loads(batches[-1].column("TextDocument:text")[0].as_py()[0])
    except (ValueError, TypeError, IndexError) as e:
        raise RecordingError(src, L.META, "a JSON document", f"unparsable ({e})") from None
    if not isinstance(doc, dict) or doc.get("format") != L.FORMAT_NAME:
        raise RecordingError(src, L.META, f"format '{L.FORMAT_NAME}'",
                             repr(doc.get("format") if isinstance(doc, dict) else doc))
    raw = doc.get("format_version", 0)
    if isinstance(raw, bool) or not isinstance(raw, int):  # "2", 1.5, None: not a version this reader knows
        raise RecordingError(src, f"{L.META}.format_version", f"an integer format version (≤ {L.FORMAT_VERSION})",
                             repr(raw))
    version = raw
    if version > L.FORMAT_VERSION:
        raise RecordingError(src, L.META, f"format version ≤ {L.FORMAT_VERSION} (upgrade cdtsqp)",
                             str(doc["format_version"]))
    if version < L.FORMAT_VERSION:
        raise RecordingError(src, L.META, f"format version {L.FORMAT_VERSION}",
                             f"{version}, written by an older cdtsqp: run the spec again")
    return doc


def _matrix(tbl: pa.Table, entity: str, width: int, ticks: int, src: str) -> np.ndarray:
    """Scalars of an entity as a float64 (ticks, width) array; RecordingError if rows are missing."""
    name = f"{entity}:Scalars:scalars"
    if name not in tbl.column_names:
        raise RecordingError(src, entity, f"{ticks} rows of Scalars", "no such entity: truncated?")
    col = tbl[name].combine_chunks()
    if col.null_count or len(col) != ticks:
        raise RecordingError(src, entity, f"{ticks} rows of Scalars",
                             f"{len(col) - col.null_count} rows: truncated or edited file")
    values = col.flatten().to_numpy(zero_copy_only=False)
    if values.size != ticks * width:
        raise RecordingError(src, entity, f"{width} values per row", f"{values.size} in all")
    return values.astype(np.float64, copy=False).reshape(ticks, width)


def _events(store: rr.chunk.ChunkStore) -> list[Event]:
    rows = []
    for b in _batches(store, L.LOG):
        ticks, ids = b.column(L.TICK).to_pylist(), b.column("rerun.controls.RowId").to_pylist()
        for t, rid, text, lvl in zip(ticks, ids, b.column("TextLog:text").to_pylist(),
                                     b.column("TextLog:level").to_pylist()):
            rows.append((t, rid, text[0], _LEVELS.get((lvl or ["INFO"])[0], "info")))
    rows.sort(key=lambda r: (r[0], r[1]))  # RowIds grow in logging order
    return [Event(t, lvl, text) for t, _, text, lvl in rows]


def read_recording(path: Path) -> RunLog:
    """Rebuild the RunLog that :func:`cdtsqp.recording.recorder.write_recording` wrote to ``path``."""
    src = str(path)
    _, store = _open(Path(path))
    doc = _meta(store, src)
    try:
        meta = RunMeta.from_dict(doc["meta"])
    except (TypeError, ValueError, KeyError) as e:
        raise RecordingError(src, L.META, "a complete RunMeta", str(e)) from None
    T, n, k = int(doc["ticks"]), len(meta.joint_names), len(meta.task_names)
    arrays: dict[str, np.ndarray] = {}
    if T:
        jp = L.parts(meta.joint_names)
        c = len(meta.constraints)
        entities = ([L.DATA, *([L.PLOT_TASKS] if k else []), L.PLOT_SIGMA, L.PLOT_QDOT, L.PLOT_TIMING, L.PLOT_STATUS]
                    + [L.plot_q(p) for p in jp] + ([PLOT_CONSTRAINTS] if c else []))
        tbl = store.reader(index=L.TICK, contents=entities).to_arrow_table()
        tbl = tbl.sort_by(L.TICK)
        if tbl.num_rows != T or tbl[L.TICK].to_numpy().tolist() != list(range(T)):
            raise RecordingError(src, L.TICK, f"ticks 0..{T - 1}", f"{tbl.num_rows} ticks: truncated?")
        get = lambda e, w: _matrix(tbl, e, w, T, src)  # noqa: E731
        data = get(L.DATA, 1 + n + 32)
        x = data[:, 1 + n:]
        sig, tim, stat = get(L.PLOT_SIGMA, 2), get(L.PLOT_TIMING, 2), get(L.PLOT_STATUS, 3)
        arrays = dict(
            t=data[:, 0].copy(), at_stop=data[:, 1:1 + n] != 0.0,
            x1=x[:, 0:8], x2=x[:, 8:16], x_a=x[:, 16:24], x_r=x[:, 24:32],
            sigma_min=sig[:, 0], damping=sig[:, 1], chi=stat[:, 2],
            tick_us=tim[:, 0], solve_us=tim[:, 1], status=stat[:, 0].astype(np.int16),
            fallback=stat[:, 1] != 0.0, qdot=get(L.PLOT_QDOT, n),
            err=get(L.PLOT_TASKS, 2 * k)[:, :k] if k else np.zeros((T, 0)),
            q=np.column_stack([get(L.plot_q(p), 3)[:, 0] for p in jp]) if n else np.zeros((T, 0)))
        if c:
            arrays["margin"] = get(PLOT_CONSTRAINTS, c)
    else:
        arrays = {name: np.zeros((0,)) for name in RunLog._ARRAYS}
        for name, w in (("q", n), ("qdot", n), ("at_stop", n), ("err", k), ("x1", 8),
                        ("x2", 8), ("x_a", 8), ("x_r", 8)):
            arrays[name] = np.zeros((0, w))
    return RunLog.from_arrays(meta, arrays, list(doc.get("status_names", [])), _events(store))


def recording_info(path: Path) -> RecordingInfo:
    """Entities and timeline ranges of any .rrd (cdtsqp or not)."""
    reader, store = _open(Path(path))
    entry = reader.recordings()[0]
    entities: set[str] = set()
    ranges: dict[str, list[float]] = {}
    for c in store.stream().to_chunks():
        if c.entity_path.startswith("/__"):
            continue  # Rerun's own properties
        entities.add(c.entity_path)
        if c.is_static:
            continue
        b = c.to_record_batch()
        for tl in c.timeline_names:
            col = b.column(tl)
            v = col.cast(pa.int64()).to_numpy() if pa.types.is_duration(col.type) else col.to_numpy()
            lo, hi = float(v.min()), float(v.max())
            if pa.types.is_duration(col.type):
                lo, hi = lo * 1e-9, hi * 1e-9  # [ns] -> [s]
            r = ranges.setdefault(tl, [lo, hi])
            r[0], r[1] = min(r[0], lo), max(r[1], hi)
    return RecordingInfo(str(path), entry.application_id, entry.recording_id, sorted(entities),
                         {k: (v[0], v[1]) for k, v in sorted(ranges.items())})


def _task_unit(meta: RunMeta, task: str) -> str:
    """The task's unit in ASCII for CSV headers."""
    return meta.task_unit(task).replace("²", "^2")


def _write(path: Path, header: list[str], columns: list[np.ndarray]) -> Path:
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:  # docs/design.md §7
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(zip(*(c.tolist() for c in columns)))  # float repr round-trips exactly
    return path


CSV_FILES = ("joints.csv", "tasks.csv", "controller.csv", "poses.csv")


def export_csv(log: RunLog, directory: Path) -> list[Path]:
    """joints.csv, tasks.csv, controller.csv, poses.csv (headers carry units) for pandas users."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    m, T = log.meta, log.ticks
    base, bh = [np.arange(T), log.t], ["tick", "t [s]"]
    J, K = m.joint_names, m.task_names
    joints = _write(d / "joints.csv", bh + [f"q_{j} [rad]" for j in J] + [f"qdot_{j} [rad/s]" for j in J]
                    + [f"at_stop_{j} [bool]" for j in J],
                    base + list(log.q.T) + list(log.qdot.T) + list(log.at_stop.astype(int).T))
    tasks = _write(d / "tasks.csv", bh + [f"err_{k} [{_task_unit(m, k)}]" for k in K],
                   base + list(log.err.T))
    names = np.array(log.status_names + [""], dtype=object)[log.status] if T else np.array([])
    ctrl = _write(d / "controller.csv",
                  bh + ["sigma_min [1]", "damping [1]", "chi [1]", "tick [us]", "solve [us]",
                        "status_code", "status", "fallback [bool]"],
                  base + [log.sigma_min, log.damping, log.chi, log.tick_us, log.solve_us,
                          log.status, names, log.fallback.astype(int)])
    coef = ["eta", "mu1", "mu2", "mu3", "eta'", "mu1'", "mu2'", "mu3'"]
    poses = _write(d / "poses.csv", bh + [f"{x}_{c} [dq]" for x in ("x1", "x2", "x_a", "x_r")
                                         for c in coef],
                   base + [a[:, i] for a in (log.x1, log.x2, log.x_a, log.x_r) for i in range(8)])
    return [joints, tasks, ctrl, poses]
