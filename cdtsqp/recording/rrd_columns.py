"""Rerun chunks built from numpy columns in one Arrow record batch, and cached static chunks.

Why: writing a run entity by entity (``send_columns`` / ``log``) costs 0.1–0.3 ms of Python per
call, ~40–90 calls per run. Here every per-tick entity becomes a column of one
``pyarrow.RecordBatch`` (the component descriptors in the field metadata, copied from chunks
built by Rerun's own API, so types and names are Rerun's), which ``Chunk.from_record_batch``
splits into one chunk per entity in a single native call. Static content that does not change
between runs (robot geometry, series styles, axes) is turned into chunks once per process and
re-sent as is.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from functools import lru_cache

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import Chunk

#: (archetype class name, component field) of the temporal components written through columns.
_TEMPLATES = {
    ("Scalars", "scalars"): lambda: rr.Scalars.columns(scalars=np.zeros((1, 1))),
    ("Transform3D", "translation"): lambda: rr.Transform3D.columns(translation=np.zeros((1, 3))),
    ("Transform3D", "quaternion"): lambda: rr.Transform3D.columns(quaternion=[[0.0, 0.0, 0.0, 1.0]]),
    ("Arrows3D", "origins"): lambda: rr.Arrows3D.columns(origins=np.zeros((1, 3))),
    ("Arrows3D", "vectors"): lambda: rr.Arrows3D.columns(vectors=np.zeros((1, 3))),
    ("Points3D", "positions"): lambda: rr.Points3D.columns(positions=np.zeros((1, 3))),
}


@lru_cache(maxsize=None)
def _field(archetype: str, component: str) -> pa.Field:
    """Type and Rerun metadata of one component column, as Rerun's own API writes it."""
    chunk = Chunk.from_columns("/template", [rr.TimeColumn("t", sequence=[0])],
                               _TEMPLATES[(archetype, component)]())
    schema = chunk.to_record_batch().schema
    return schema.field(f"{archetype}:{component}")


@lru_cache(maxsize=4096)
def _entity_field(entity: str, archetype: str, component: str) -> pa.Field:
    """The component field of one entity's column (its path in the field metadata)."""
    f = _field(archetype, component)
    md = dict(f.metadata)
    md[b"rerun:entity_path"] = entity.encode()
    return pa.field(f"{entity}:{f.name}", f.type, metadata=md)


def _index_field(name: str, dtype: pa.DataType) -> pa.Field:
    return pa.field(name, dtype, nullable=False,
                    metadata={b"rerun:kind": b"index", b"rerun:index_name": name.encode()})


class Columns:
    """Per-tick columns of many entities on two timelines, turned into chunks at once.

    ``ticks`` (T,) int64 sequence numbers; ``seconds`` (T,) [s] on the duration timeline.
    """

    def __init__(self, tick_name: str, ticks: np.ndarray, time_name: str, seconds: np.ndarray):
        self.T = len(ticks)
        ns = np.round(np.asarray(seconds, dtype=np.float64) * 1e9).astype(np.int64)  # [ns]
        self._fields = [_index_field(tick_name, pa.int64()), _index_field(time_name, pa.duration("ns"))]
        self._arrays: list[pa.Array] = [pa.array(np.asarray(ticks, dtype=np.int64)),
                                        pa.array(ns).cast(pa.duration("ns"))]
        self._index = [tick_name, time_name]
        self._one = np.arange(self.T + 1, dtype=np.int32)  # offsets of one instance per row

    def _add(self, entity: str, archetype: str, component: str, arr: pa.Array) -> None:
        self._fields.append(_entity_field(entity, archetype, component))
        self._arrays.append(arr)

    def scalars(self, entity: str, values: np.ndarray) -> None:
        """``Scalars`` (T,) or (T, w) float64: w series of one entity, stored exactly."""
        v = np.ascontiguousarray(values, dtype=np.float64).reshape(self.T, -1)
        w = v.shape[1]
        typ = _field("Scalars", "scalars").type
        offsets = pa.array(np.arange(self.T + 1, dtype=np.int32) * np.int32(w))
        self._add(entity, "Scalars", "scalars",
                  pa.ListArray.from_arrays(offsets, pa.array(v.reshape(-1)), type=typ))

    def vectors(self, entity: str, archetype: str, component: str, values: np.ndarray) -> None:
        """One fixed-size float32 vector per row (a translation, quaternion xyzw, origin...)."""
        typ = _field(archetype, component).type
        v = np.ascontiguousarray(values, dtype=np.float32).reshape(self.T, -1)
        inner = pa.FixedSizeListArray.from_arrays(pa.array(v.reshape(-1)), type=typ.value_type)
        self._add(entity, archetype, component,
                  pa.ListArray.from_arrays(pa.array(self._one), inner, type=typ))

    def chunks(self) -> list[Chunk]:
        """One chunk per entity (no chunks when there are no rows or no columns)."""
        if self.T == 0 or len(self._fields) == 2:
            return []
        batch = pa.RecordBatch.from_arrays(self._arrays, schema=pa.schema(self._fields))
        return Chunk.from_record_batch(batch, index=self._index)


def static_chunk(entity: str, *archetypes) -> Chunk:
    """A static chunk of one or more archetypes on ``entity`` (what ``log(..., static=True)`` sends)."""
    cols = []
    for archetype in archetypes:
        for batch in archetype.as_component_batches():
            n = len(batch.as_arrow_array())
            cols.append(batch.partition([n]))
    return Chunk.from_columns(entity, [], cols)


_CACHE: dict[Hashable, object] = {}


_CACHE_MAX = 1024


def cached(key: Hashable, build: Callable[[], object]) -> object:
    """``build()`` once per process per ``key`` (static chunks shared by every recording)."""
    hit = _CACHE.get(key)
    if hit is None:
        if len(_CACHE) >= _CACHE_MAX:  # a long-lived process with many specs: start over
            _CACHE.clear()
        hit = _CACHE[key] = build()
    return hit


def transforms(cols: Columns | None, paths: list[str], pos: np.ndarray, quat_xyzw: np.ndarray) -> list:
    """A Transform3D column per moving object (``pos`` (T, k, 3) [m], ``quat_xyzw`` (T, k, 4)) added
    to ``cols``; a static chunk for each object that never moves (or every object when ``cols`` is None)."""
    statics = []
    for k, path in enumerate(paths):
        p, r = pos[:, k], quat_xyzw[:, k]
        if cols is None or (np.all(p == p[0]) and np.all(r == r[0])):
            statics.append(static_chunk(path, rr.Transform3D(translation=p[0], quaternion=r[0])))
        else:
            cols.vectors(path, "Transform3D", "translation", p)
            cols.vectors(path, "Transform3D", "quaternion", r)
    return statics
