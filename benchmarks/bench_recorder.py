"""Cost of logging a run: ``RunLog.append`` per tick, ``write_recording`` and ``read_recording``.

Run: ``python benchmarks/bench_recorder.py [--ticks 2000] [--repeats 10]``. NAO size: 10 joints,
4 tasks, geometry from robots/nao_h25.xml (when present). Shares are of a 60 µs control step
× ticks, the budget the recorder is measured against (target: writing < 10 % of it).
The first write of a process is reported apart: it pays one-time lazy imports inside rerun and
pyarrow (pyarrow imports pandas on its first array of strings).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the synthetic-log factory of the tests

from runlog_factory import make_log, make_meta  # noqa: E402

from cdtsqp.recording.reader import read_recording  # noqa: E402
from cdtsqp.recording.recorder import write_recording  # noqa: E402
from cdtsqp.run.runlog import RunLog  # noqa: E402

STEP_US = 60.0  # [µs] the control step the shares refer to
NAO = ROOT / "robots" / "nao_h25.xml"


def nao_meta():
    if not NAO.is_file():
        return make_meta(n=10, k=4)
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(NAO))
    joints = tuple(m.joint(j).name for j in range(m.njnt))
    return make_meta(n=len(joints), k=4, joint_names=joints, model_path=str(NAO),
                     q_min=m.jnt_range[:, 0], q_max=m.jnt_range[:, 1])


def bench_append(meta, ticks: int, repeats: int) -> np.ndarray:
    """Wall time [µs] of each append call (perf_counter overhead included, ~0.1 µs)."""
    n, k = len(meta.joint_names), len(meta.task_names)
    q, e, stop, x = np.zeros(n), np.zeros(k), np.zeros(n, bool), np.zeros(8)
    out = np.empty(ticks * repeats)
    for r in range(repeats):
        log = RunLog(meta, ticks)
        for i in range(ticks):
            t0 = time.perf_counter()
            log.append(i * 0.005, q, q, e, 0.1, 0.01, 0.5, 55.0, 20.0, "ok", False, stop,
                       x, x, x, x)
            out[r * ticks + i] = (time.perf_counter() - t0) * 1e6
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    T, budget_ms = args.ticks, args.ticks * STEP_US / 1e3
    meta = nao_meta()
    print(f"NAO size: {len(meta.joint_names)} joints, {len(meta.task_names)} tasks, {T} ticks, "
          f"geometry {'from ' + NAO.name if meta.model_path else 'none'}; "
          f"budget {T} × {STEP_US:.0f} µs = {budget_ms:.0f} ms")

    a = bench_append(meta, T, args.repeats)
    print(f"RunLog.append: median {np.median(a):.2f} µs, p99 {np.percentile(a, 99):.2f} µs "
          f"({100 * np.median(a) / STEP_US:.1f} % of a {STEP_US:.0f} µs step)")

    log = make_log(T=T, meta=meta)
    calls = [0]  # chunks sent (the recorder sends all of a file's chunks in one send_chunks call)
    send = rr.RecordingStream.send_chunks

    def counting(self, chunks, *a, **kw):
        chunks = list(chunks) if isinstance(chunks, (list, tuple)) else [chunks]
        calls[0] += len(chunks)
        return send(self, chunks, *a, **kw)

    rr.RecordingStream.send_chunks = counting
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.rrd"
        t0 = time.perf_counter()
        write_recording(log, path)
        first = (time.perf_counter() - t0) * 1e3
        per_file = calls[0]
        w, r = [], []
        for i in range(args.repeats):
            path = Path(tmp) / f"run{i}.rrd"  # a new file each time, as `cdtsqp run` writes
            t0 = time.perf_counter()
            write_recording(log, path)
            w.append((time.perf_counter() - t0) * 1e3)
            t0 = time.perf_counter()
            read_recording(path)
            r.append((time.perf_counter() - t0) * 1e3)
        size = path.stat().st_size
    rr.RecordingStream.send_chunks = send
    w_med = float(np.median(w))
    print(f"write_recording: first in process {first:.0f} ms; then median {w_med:.1f} ms, "
          f"p99 {np.percentile(w, 99):.1f} ms = {100 * w_med / budget_ms:.0f} % of the budget "
          f"({per_file} chunks, {size / 1e6:.2f} MB)")
    print(f"read_recording: median {np.median(r):.1f} ms, p99 {np.percentile(r, 99):.1f} ms")


if __name__ == "__main__":
    main()
