"""A sweep's output folder: its manifest, one small file per finished sample, the Parquet file.

``DIR/sweep.json`` says which sweep the folder holds (the job and its fingerprint); each finished
sample is ``DIR/samples/NNNNNN.json``, written atomically (docs/design.md §7), so an interrupted
sweep resumes from the folder without redoing a finished sample; ``DIR/results.parquet`` is
assembled from the sample files (one row per sample × controller).
"""

from __future__ import annotations

import json
import shutil
from dataclasses import asdict
from pathlib import Path
from typing import Any

from cdtsqp.errors import InputError
from cdtsqp.recording.paths import atomic_path, check_folder
from cdtsqp.sweep import rows
from cdtsqp.sweep.worker import SweepJob

MANIFEST, SAMPLES, PARQUET = "sweep.json", "samples", "results.parquet"


class SweepStore:
    """The folder ``out`` of the sweep ``job``: created, or resumed when it holds the same sweep.

    A folder holding another sweep (other spec, sweep block, seed, controllers or timeout), or
    anything but a sweep, is refused (InputError naming ``--out``) unless ``force``, which
    starts it over."""

    def __init__(self, out: Path, job: SweepJob, force: bool = False):
        self.out, self.job = Path(out), job
        self.samples = self.out / SAMPLES
        manifest = self.out / MANIFEST
        if self.out.exists() and not self.out.is_dir():
            raise InputError("--out", "", "a directory", f"{self.out}, which is a file")
        check_folder(self.out, "--out")
        if manifest.is_file():
            try:
                same = json.loads(manifest.read_text(encoding="utf-8")).get("fingerprint") == job.fingerprint()
            except (OSError, ValueError):
                same = False
            if not same and not force:
                raise InputError("--out", "", "a new folder, or the folder of this same sweep to resume it "
                                              "(or --force to start it over)",
                                 f"{self.out}, which holds another sweep (spec, sweep block, seed, controllers "
                                 "or timeout differ)")
            if not same:
                self._clear()
        elif self.out.is_dir() and any(self.out.iterdir()):
            if not force:
                raise InputError("--out", "", "a new or empty folder, or a sweep's folder to resume it "
                                              "(or --force)", f"{self.out}, which holds files but no {MANIFEST}")
            self._clear()
        self.samples.mkdir(parents=True, exist_ok=True)
        with atomic_path(manifest) as tmp:
            tmp.write_text(json.dumps({"fingerprint": job.fingerprint(), "job": asdict(job)}, indent=1),
                           encoding="utf-8")

    def _clear(self) -> None:
        for p in (self.samples, self.out / PARQUET, self.out / MANIFEST):
            if p.is_dir():
                shutil.rmtree(p)
            else:
                p.unlink(missing_ok=True)

    def path(self, index: int) -> Path:
        return self.samples / f"{index:06d}.json"

    def load(self, index: int) -> dict[str, Any] | None:
        """A finished sample's result, or None (missing, or unreadable: it is computed again)."""
        try:
            doc = json.loads(self.path(index).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        ok = isinstance(doc, dict) and doc.get("index") == index and isinstance(doc.get("rows"), list) and \
            [r.get("controller") for r in doc["rows"]] == list(self.job.controllers)
        return doc if ok else None

    def done(self, samples: int) -> set[int]:
        """Indices below ``samples`` that are finished."""
        return {i for i in range(samples) if self.path(i).is_file() and self.load(i) is not None}

    def save(self, result: dict[str, Any]) -> None:
        with atomic_path(self.path(result["index"])) as tmp:
            tmp.write_text(json.dumps(result, allow_nan=False), encoding="utf-8")

    def rows(self, samples: int) -> list[dict[str, Any]]:
        """Every row of samples 0 … samples-1, in sample then controller order."""
        out = []
        for i in range(samples):
            doc = self.load(i)
            if doc is None:
                raise InputError(str(self.out), SAMPLES, f"a finished sample {i} ({self.path(i).name})")
            out += doc["rows"]
        return out

    def write_parquet(self, samples: int) -> Path:
        """``results.parquet`` from the sample files (atomically); returns its path."""
        table = to_table(self.rows(samples))
        import pyarrow.parquet as pq

        target = self.out / PARQUET
        with atomic_path(target) as tmp:
            pq.write_table(table, tmp)
        return target


def columns(records: list[dict[str, Any]]) -> list[str]:
    """The lead columns, then the varied parameters, then the rest in order of first appearance."""
    seen: dict[str, None] = {}
    for r in records:
        seen.update(dict.fromkeys(r))
    names = list(seen)
    lead = [c for c in rows.LEAD if c in seen]
    params = [c for c in names if c.startswith(rows.PARAM_PREFIX)]
    return lead + params + [c for c in names if c not in lead and c not in params]


def to_table(records: list[dict[str, Any]]):
    """A pyarrow Table of the rows (a column missing from a row is null there)."""
    import pyarrow as pa

    return pa.table({c: pa.array([r.get(c) for r in records]) for c in columns(records)})
