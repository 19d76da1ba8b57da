"""The service's hot path for ticks (``protocol.fast_tick``) against the full validation it skips.

``fast_tick`` may only accept a map that the full path (NaN check, then the ``Tick`` model)
accepts with the same field values; everything else must go to the full path, so its reply (code
and text) is unchanged. Checked on thousands of random maps, near-valid ones mostly.
"""

from __future__ import annotations

import math
import random

from pydantic import ValidationError

from cdtsqp.service.protocol import Tick, fast_tick, non_finite_field

_VALUES = [0.0, -1.5, 2.0, 3, True, False, None, "x", math.nan, math.inf, -math.inf, 1e308, 2**63, -1,
           [1.0], {"a": 1.0}, b"raw"]


def _random_tick(rng: random.Random) -> dict:
    raw = {"type": "tick", "session": "0123abcd", "seq": rng.randrange(0, 1000), "t": rng.uniform(-5, 5),
           "q": [rng.uniform(-2, 2) for _ in range(rng.choice((10, 14)))]}
    if rng.random() < 0.5:
        raw["ref"] = rng.randrange(0, 2**63)
    for _ in range(rng.choice((0, 0, 1, 2))):  # a few defects
        what = rng.randrange(7)
        if what == 0:
            raw[rng.choice(["session", "seq", "t", "q", "ref"])] = rng.choice(_VALUES)
        elif what == 1 and isinstance(raw.get("q"), list) and raw["q"]:
            raw["q"][rng.randrange(len(raw["q"]))] = rng.choice(_VALUES)
        elif what == 2:
            raw.pop(rng.choice(["session", "seq", "t", "q", "ref"]), None)
        elif what == 3:
            raw[rng.choice(["targets", "extra", "Q"])] = rng.choice([None, {}, {"tray": {"distance": 0.2}}, 1.0])
        elif what == 4:
            raw["session"] = rng.choice(["", "s" * 64, "s" * 65])
        elif what == 5:
            raw["seq"] = rng.choice([0, 2**63 - 1, 2**63, -1])
        else:
            raw["q"] = [1e308, 1e308] if rng.random() < 0.5 else []
    return raw


def test_fast_tick_accepts_only_what_the_model_accepts_unchanged():
    rng = random.Random(17)
    taken = refused_by_model = 0
    for _ in range(4000):
        raw = _random_tick(rng)
        fast = fast_tick(raw)
        try:
            full = Tick.model_validate(raw) if non_finite_field(raw) is None else None
        except ValidationError:
            full = None
        if fast is None:
            refused_by_model += full is None
            continue
        taken += 1
        assert full is not None, raw  # never accepted where the full path refuses
        assert (fast.session, fast.seq, fast.t, fast.q, fast.targets, fast.ref) == \
               (full.session, full.seq, full.t, full.q, full.targets, full.ref)
        assert all(type(v) is float for v in fast.q) and math.isfinite(fast.t)
    assert taken > 1000 and refused_by_model > 500  # both sides of the fuzz were exercised


def test_fast_tick_sends_every_defect_to_the_full_path():
    good = {"type": "tick", "session": "s1", "seq": 3, "t": 0.5, "q": [0.1, 0.2], "ref": 7}
    assert fast_tick(good) == (("s1", 3, 0.5, [0.1, 0.2], None, 7))
    assert fast_tick({**good, "ref": None}) is not None
    for bad in ({**good, "q": [0.1, 1]}, {**good, "q": [0.1, True]}, {**good, "t": 1}, {**good, "seq": True},
                {**good, "q": [math.nan, 0.2]}, {**good, "t": math.inf}, {**good, "targets": {}},
                {**good, "targets": None}, {**good, "ref": -1}, {**good, "ref": False}, {**good, "extra": 1},
                {k: v for k, v in good.items() if k != "q"}, {**good, "session": ""}, {**good, "q": (0.1, 0.2)},
                {**good, "q": [1e308, 1e308]}):
        assert fast_tick(bad) is None, bad



def _non_finite_reference(raw: dict):
    """non_finite_field as it was before its list shortcut: every item visited."""
    def walk(x, where, depth):
        if isinstance(x, float):
            return None if math.isfinite(x) else where
        if depth >= 6:
            return None
        items = ((f"{where}.{k}", v) for k, v in x.items()) if isinstance(x, dict) else \
            ((f"{where}[{i}]", v) for i, v in enumerate(x)) if isinstance(x, list) else ()
        for w, v in items:
            bad = walk(v, w, depth + 1)
            if bad is not None:
                return bad
        return None

    for key in ("t", "q", "targets"):
        if key in raw:
            bad = walk(raw[key], key, 0)
            if bad is not None:
                return bad
    return None


def test_non_finite_field_shortcut_names_the_same_field():
    rng = random.Random(23)
    leaves = [0.5, -2.0, 3, True, "a", None, math.nan, math.inf, -math.inf, 1e308, 10**400]

    def value(depth):
        r = rng.random()
        if depth < 4 and r < 0.3:
            return [value(depth + 1) for _ in range(rng.randrange(4))]
        if depth < 4 and r < 0.45:
            return {f"k{i}": value(depth + 1) for i in range(rng.randrange(3))}
        return rng.choice(leaves) if rng.random() < 0.4 else rng.uniform(-1, 1)

    named = 0
    for _ in range(3000):
        raw = {"t": value(3), "q": [value(2) for _ in range(rng.randrange(6))], "targets": value(0)}
        want = _non_finite_reference(raw)
        assert non_finite_field(raw) == want, raw
        named += want is not None
    assert named > 300
