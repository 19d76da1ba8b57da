"""The service's hot path: a tick checked in one pass instead of the message models.

:func:`fast_tick` takes a decoded request map that is exactly what :class:`~cdtsqp.service.protocol.Tick`
accepts unchanged (no field the model would convert or refuse) and returns its fields; for
anything else it returns None and the service validates the map in full, so every error reply
(code and text) is the full path's (docs/protocol.md, "Latency"). Plain pose-like targets
(:func:`fast_targets`) ride along; the session turns them into coefficients.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from pydantic import ValidationError

from cdtsqp.data.numbers import ANGLE_MAX
from cdtsqp.scenario.spec import Target
from cdtsqp.service.protocol import MAX_TARGET_VALUE, WORKSPACE_M


class FastTick(NamedTuple):
    """A tick that :func:`fast_tick` found well-formed: the fields :class:`Tick` would hold."""

    session: str
    seq: int
    t: float
    q: list[float]
    targets: dict[str, Target] | None = None
    ref: int | None = None


_TICK_KEYS = frozenset(("type", "session", "seq", "t", "q", "targets", "ref"))
_TARGET_KEYS = frozenset(("position", "quaternion", "rpy", "distance", "relative"))
_LIMIT = 2**63


def _floats(v: Any, n: int, bound: float) -> bool:
    """``v`` is a list of ``n`` floats, each finite and within ±bound."""
    if type(v) is not list or len(v) != n:
        return False
    for x in v:
        if type(x) is not float or not -bound <= x <= bound:  # NaN fails the comparison too
            return False
    return True


def fast_targets(raw: Any) -> dict[str, Target] | None:
    """The ``targets`` of a tick when every one is a plain constant pose-like target — keys among
    position [m], quaternion, rpy [rad], distance [m] (and ``relative: false``), floats of their
    exact types, finite, inside the bounds and the unit norm the :class:`Target` model checks —
    as Targets; else None (the full path: the NaN walk, the Tick model, its error replies)."""
    if type(raw) is not dict or not raw:
        return None
    out = {}
    for name, v in raw.items():
        if type(name) is not str or type(v) is not dict or not v.keys() <= _TARGET_KEYS \
                or v.get("relative", False) is not False:
            return None
        p, quat, rpy, d = v.get("position"), v.get("quaternion"), v.get("rpy"), v.get("distance")
        if (p is not None and not _floats(p, 3, WORKSPACE_M)) or (rpy is not None and not _floats(rpy, 3, ANGLE_MAX)) \
                or (d is not None and (type(d) is not float or not 0.0 < d <= WORKSPACE_M)):
            return None
        if quat is not None and not (_floats(quat, 4, MAX_TARGET_VALUE)
                                     and abs(sum(x * x for x in quat) ** 0.5 - 1.0) <= 1e-6):  # Target._unit
            return None
        try:  # pydantic's validation of a checked map is quicker than its model_construct (pure Python)
            out[name] = Target.model_validate(v)
        except ValidationError:  # not expected after the checks above: the full path words it
            return None
    return out


def fast_tick(raw: dict[str, Any]) -> FastTick | None:
    """The tick in ``raw`` when it is exactly what :class:`Tick` accepts unchanged — the fields it
    names and no others, strings, ints and floats of their exact types, every number finite,
    no targets or only plain ones (:func:`fast_targets`) — else None: the caller then validates
    it in full, so a tick that is not plainly well-formed gets the same reply (code and text)
    either way. One pass over the map and a sum over q instead of the model's validation, per
    tick (the service's hot path)."""
    if not raw.keys() <= _TICK_KEYS:
        return None
    sid, seq, t, q, ref = raw.get("session"), raw.get("seq"), raw.get("t"), raw.get("q"), raw.get("ref")
    if type(sid) is not str or not 0 < len(sid) <= 64 or type(seq) is not int or not 0 <= seq < _LIMIT \
            or type(t) is not float or type(q) is not list or (ref is not None and (
                type(ref) is not int or not 0 <= ref < _LIMIT)):
        return None
    for v in q:
        if type(v) is not float:
            return None
    if not math.isfinite(t + sum(q)):  # a NaN or inf anywhere (or a sum past 1e308: checked in full)
        return None
    targets = None
    if "targets" in raw:
        targets = fast_targets(raw["targets"])
        if targets is None:
            return None
    return FastTick(sid, seq, t, q, targets, ref)
