"""One row of a sweep's results: a sample × controller, flat (column name -> number, bool or text).

The summary's fields flow into columns as they are (``Summary.to_dict()`` flattened: nested
mappings become ``field.key``, the per-task list ``tasks.<task>.<field>``, lists of text one
``; ``-joined cell), so a field added to the summary becomes a column without a change here.
"""

from __future__ import annotations

import math
from typing import Any

LEAD = ("sample", "controller", "ok", "failure", "failure_text", "success", "wall_s")
FAILURES = ("invalid", "exception", "nan", "stopped", "timeout", "worker")  # the kinds of failed runs
PARAM_PREFIX = "p."


def _scalar(v: Any) -> Any:
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):  # numpy scalars
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None  # no NaN in a row (Parquet and JSON keep None)
    return v


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested summary dict as flat columns (see the module docstring)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif isinstance(v, (list, tuple)) and v and all(isinstance(x, dict) and "name" in x for x in v):
            for x in v:
                out.update(flatten({a: b for a, b in x.items() if a != "name"}, f"{key}.{x['name']}."))
        elif isinstance(v, (list, tuple)):
            out[key] = "; ".join(str(_scalar(x)) for x in v)
        else:
            out[key] = _scalar(v)
    return out


def is_timing(column: str) -> bool:
    """Wall-clock columns: measured, so they differ between two runs of the same sample."""
    return column == "wall_s" or "_us" in column


def row(index: int, controller: str, params: dict[str, Any], wall_s: float, *, summary: dict | None = None,
        extra: dict | None = None, failure: str | None = None, text: str | None = None) -> dict[str, Any]:
    """A result row; ``failure`` (one of FAILURES) for a run that did not complete."""
    success = bool(summary and summary.get("converged")) and failure is None  # converged, and ran to the end
    out: dict[str, Any] = {"sample": index, "controller": controller, "ok": failure is None, "failure": failure,
                           "failure_text": text, "success": success, "wall_s": float(wall_s)}
    out.update({PARAM_PREFIX + k: v for k, v in params.items()})
    if summary is not None:
        flat = flatten(summary)
        out.update({k: v for k, v in flat.items() if k not in out})
    if extra:
        out.update({k: _scalar(v) for k, v in extra.items() if k not in out})
    return out
