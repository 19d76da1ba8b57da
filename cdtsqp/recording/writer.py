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
    """Queue of recordings to write (``submit``), finished by ``close``.

    Memory stays bounded however many recordings a long-running service writes: a job is
    forgotten once its file is written (only its path is kept, for the report), and the worker
    process is replaced after ``recycle_after`` recordings — the Rerun SDK keeps about 1–2.5 MB
    per recording stream in the process that wrote it (measured with rerun-sdk 0.41), which only
    the process's exit frees. The retiring worker finishes its queue, then exits; its successor is
    started at once, so the import cost is off the tick path.
    """

    def __init__(self, model_path: Path | None, recycle_after: int = 40):
        self.model_path = model_path
        self.recycle_after = max(int(recycle_after), 1)
        self._lock = threading.Lock()
        self._pending: dict[int, list] = {}  # job id -> [log, path, future or None]; written ones leave
        self._written: list[Path] = []
        self._failed: list[str] = []
        self._next = 0
        self._retired: list[ProcessPoolExecutor] = []
        self._pool: ProcessPoolExecutor | None = self._new_pool()
        self._submitted = 0  # to the current pool

    @staticmethod
    def _new_pool() -> ProcessPoolExecutor | None:
        try:
            ctx = multiprocessing.get_context("spawn")
            pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_worker_init)
            pool.submit(_noop)  # start the worker now, not at the first session's end
            return pool
        except (OSError, ValueError):
            return None  # no worker process possible here: write at close, in this process

    def _done(self, jid: int, fut) -> None:
        exc = fut.exception()
        with self._lock:
            job = self._pending.get(jid)
            if job is None:
                return
            if exc is None:
                self._written.append(job[1])
                del self._pending[jid]
            elif not isinstance(exc, BrokenProcessPool):  # a real failure: reported, the log dropped
                self._failed.append(f"{job[1]}: {exc}")
                del self._pending[jid]
            # BrokenProcessPool: kept, written in this process at close

    def submit(self, log: RunLog, path: Path) -> None:
        if self._pool is not None and self._submitted >= self.recycle_after:
            self._pool.shutdown(wait=False)  # its queued writes still run; then the worker exits
            self._retired.append(self._pool)
            self._pool, self._submitted = self._new_pool(), 0
            self._retired = [p for p in self._retired if _busy(p)]
        fut = None
        if self._pool is not None:
            try:
                fut = self._pool.submit(write_recording, log, path, model_path=self.model_path)
                self._submitted += 1
            except (BrokenProcessPool, RuntimeError):
                fut = None
        with self._lock:
            jid, self._next = self._next, self._next + 1
            self._pending[jid] = [log, path, fut]
        if fut is not None:
            fut.add_done_callback(lambda f, jid=jid: self._done(jid, f))

    @property
    def pending(self) -> int:
        """Recordings submitted and not yet written (or failed)."""
        with self._lock:
            return len(self._pending)

    def close(self) -> WriteResult:
        """Wait for every write (those the worker could not do are done here)."""
        for pool in self._retired + ([self._pool] if self._pool is not None else []):
            pool.shutdown(wait=True)
        self._retired, self._pool = [], None
        with self._lock:
            left = list(self._pending.values())
            self._pending.clear()
        for log, path, fut in left:
            exc = fut.exception() if fut is not None else BrokenProcessPool("no worker")
            if exc is None:
                self._written.append(path)
                continue
            if isinstance(exc, BrokenProcessPool):
                try:
                    write_recording(log, path, model_path=self.model_path)
                    self._written.append(path)
                    continue
                except Exception as again:  # noqa: BLE001 — reported, the others are still written
                    exc = again
            self._failed.append(f"{path}: {exc}")
        written, failed = self._written, self._failed
        self._written, self._failed = [], []
        return WriteResult(written, failed)


def _busy(pool: ProcessPoolExecutor) -> bool:
    """True while a retired pool still has a live worker (it is dropped once that has exited)."""
    procs = getattr(pool, "_processes", None)
    return bool(procs) and any(p.is_alive() for p in procs.values())
