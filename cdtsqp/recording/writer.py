"""Recordings written off the service's tick path, in a worker process.

Writing a recording takes about 0.3 ms per tick of Python and Rerun work; in a thread of the
service it would hold the GIL for seconds and stall every other session's ticks (measured: max
tick latency 5 ms → 22 ms). So logs are pickled to one spawned worker process that ignores
SIGINT/SIGTERM (a Ctrl-C reaches the whole process group; the service, not the worker, decides
when to stop). :meth:`RecordingWriter.close` waits for every write; a log whose worker died is
written in this process instead, so none is lost.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import NamedTuple

from cdtsqp.recording.recorder import write_recording
from cdtsqp.run.runlog import RunLog


def _exit_with_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(0)  # the service was killed (SIGKILL): nothing is left to write for


def _worker_init() -> None:
    """The worker ignores stop signals and exits when its service process dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()


def _noop() -> None:
    return None


class WriteResult(NamedTuple):
    written: list[Path]
    failed: list[str]  # "path: why"


class RecordingWriter:
    """Queue of recordings to write (``submit``), finished by ``close``."""

    def __init__(self, model_path: Path | None):
        self.model_path = model_path
        self._jobs: list[list] = []  # [log or None once written, path, future or None]
        try:
            ctx = multiprocessing.get_context("spawn")
            self._pool: ProcessPoolExecutor | None = ProcessPoolExecutor(
                max_workers=1, mp_context=ctx, initializer=_worker_init)
            self._pool.submit(_noop)  # start the worker now, not at the first session's end
        except (OSError, ValueError):
            self._pool = None  # no worker process possible here: write at close, in this process

    def submit(self, log: RunLog, path: Path) -> None:
        fut = None
        if self._pool is not None:
            try:
                fut = self._pool.submit(write_recording, log, path, model_path=self.model_path)
            except (BrokenProcessPool, RuntimeError):
                fut = None
        job = [log, path, fut]
        self._jobs.append(job)
        if fut is not None:  # once written, drop the log: a long-running service keeps no old logs
            fut.add_done_callback(lambda f, job=job: job.__setitem__(0, None) if f.exception() is None else None)

    def close(self) -> WriteResult:
        """Wait for every write (those the worker could not do are done here)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
        written, failed = [], []
        for log, path, fut in self._jobs:
            exc = fut.exception() if fut is not None else BrokenProcessPool("no worker")
            if isinstance(exc, BrokenProcessPool):
                try:
                    write_recording(log, path, model_path=self.model_path)
                    exc = None
                except Exception as again:  # noqa: BLE001 — reported, the others are still written
                    exc = again
            if exc is None:
                written.append(path)
            else:
                failed.append(f"{path}: {exc}")
        self._jobs.clear()
        return WriteResult(written, failed)
