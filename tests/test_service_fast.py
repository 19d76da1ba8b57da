"""The service's hot path for ticks (``fastpath.fast_tick``) against the full validation it skips.

``fast_tick`` may only accept a map that the full path (NaN check, then the ``Tick`` model)
accepts with the same field values; everything else must go to the full path, so its reply (code
and text) is unchanged. Checked on thousands of random maps, near-valid ones mostly.
"""

from __future__ import annotations

import math
import random

from pydantic import ValidationError

from cdtsqp.service.fastpath import fast_tick
from cdtsqp.service.protocol import Tick, non_finite_field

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


def _full_path(raw: dict) -> Tick | None:
    """What the full path makes of ``raw``: the Tick model after the NaN walk, or None (refused)."""
    try:
        return Tick.model_validate(raw) if non_finite_field(raw) is None else None
    except ValidationError:
        return None


def test_fast_tick_accepts_only_what_the_model_accepts_unchanged():
    rng = random.Random(17)
    taken = refused_by_model = 0
    for _ in range(4000):
        raw = _random_tick(rng)
        fast = fast_tick(raw)
        full = _full_path(raw)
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


# ------------------------------------------------------------------ ticks that carry targets

_TARGET_VALUES = [0.3, -0.2, 1.0, 0, 1, True, None, "x", math.nan, math.inf, 11.0, -10.0, 10.0, 7.0, 1e308, -7.0]


def _random_targets(rng: random.Random, fit: float = 0.0) -> dict:
    """A targets map: plain pose-like targets mostly, with a few defects (types, lengths, bounds, norm, keys);
    with probability ``fit`` a target has the fields its nao_tray task takes."""
    def vec(n: int, scale: float) -> list:
        return [rng.uniform(-scale, scale) for _ in range(n)]

    def quat() -> list:
        v = [rng.gauss(0, 1) for _ in range(4)]
        norm = math.sqrt(sum(x * x for x in v))
        return [x / norm * rng.choice([1.0, 1.0, 1.0, 1.0 + 5e-7, 1.0 + 2e-6]) for x in v]

    out: dict = {}
    for name in rng.sample(["tray_pose", "hands_apart", "mirrored", "nope"], rng.choice((1, 1, 2))):
        kind = {"tray_pose": 0, "hands_apart": 1, "mirrored": 2}.get(name, 3) if rng.random() < fit else rng.randrange(4)
        if kind == 0:
            t = {"position": vec(3, 0.3), rng.choice(["rpy", "quaternion"]): vec(3, 0.5) if rng.random() < 0.5 else quat()}
        elif kind == 1:
            t = {"distance": rng.uniform(0.05, 0.5)}
        elif kind == 2:
            t = {"quaternion": quat()}
        else:
            t = {"rpy": vec(3, 7.0)}
        for _ in range(rng.choice((0, 0, 0, 1, 2))):
            if not isinstance(t, dict):
                break
            what = rng.randrange(6)
            if what == 0 and t:
                key = rng.choice(list(t))
                t[key] = rng.choice(_TARGET_VALUES) if rng.random() < 0.5 else t[key][:-1] if isinstance(t[key], list) else [t[key]]
            elif what == 1:
                vals = next((v for v in t.values() if isinstance(v, list) and v), None)
                if vals is not None:
                    vals[rng.randrange(len(vals))] = rng.choice(_TARGET_VALUES)
            elif what == 2:
                t[rng.choice(["relative", "timing", "rate", "samples", "junk"])] = rng.choice(
                    [False, True, "linear", [0.0] * 8, "f.csv", 1.0, None])
            elif what == 3:
                t["position"] = [9.0, 9.0, 0.1]  # each coordinate inside ±10 m, the translation beyond it
            elif what == 4:
                t = rng.choice([[], "tray", None, 1.0])
            else:
                t["distance"] = rng.choice([0.0, -0.1, 10.0, 10.5, 3])
        out[name] = t
    return rng.choice([out] * 8 + [{}, None, [], {1: {}}])


def test_fast_tick_with_targets_accepts_only_what_the_model_accepts_unchanged():
    rng = random.Random(29)
    taken = refused = 0
    for _ in range(3000):
        raw = {"type": "tick", "session": "0123abcd", "seq": 1, "t": 0.5, "q": [0.1] * 10,
               "targets": _random_targets(rng)}
        fast = fast_tick(raw)
        full = _full_path(raw)
        if fast is None:
            refused += full is None
            continue
        taken += 1
        assert full is not None, raw
        assert fast.targets.keys() == full.targets.keys()
        for name, target in fast.targets.items():  # the same Target, field by field
            assert target.model_dump() == full.targets[name].model_dump(), raw
            assert target.given() == full.targets[name].given()
    assert taken > 800 and refused > 300


_TIMES = ("compute_us", "service_us", "solve_us")


def _both_paths(monkeypatch, s, controller: str, targets_of, ticks: int, seed: int) -> tuple[int, int, int, int]:
    """Two services on scenario ``s``, one answering through fast_tick, one with fast_tick off (the
    full validation for every tick), get the same random ticks with targets (``targets_of(rng)``):
    the same reply, field by field (q̇ bit for bit; the same error code and text), and the same task
    targets after each. Returns (commands, errors, ticks taken fast, targets applied as coefficients)."""
    import numpy as np

    import cdtsqp.service.server as server
    from cdtsqp.service.protocol import encode
    from cdtsqp.service.server import Service, ServiceConfig

    cfg = ServiceConfig(bind="tcp://127.0.0.1:*", record=False, controller=controller)
    fast, full = Service(s, cfg), Service(s, cfg)
    hello = encode({"type": "hello", "version": 2, "robot": s.robot.name, "joint_names": list(s.robot.joint_names)})
    sid = {svc: svc._reply(hello)["session"] for svc in (fast, full)}
    rng, nrng = random.Random(seed), np.random.default_rng(seed)
    q = s.theta0.copy()
    commands = errors = took_fast = 0
    calls = []
    real = server.fast_tick
    monkeypatch.setattr(server, "fast_tick", lambda raw: calls.append(real(raw)) or calls[-1])
    session, plain = fast.sessions[sid[fast]], []
    real_plain = session._plain_targets
    monkeypatch.setattr(session, "_plain_targets", lambda t: plain.append(real_plain(t)) or plain[-1])
    try:
        for seq in range(ticks):
            targets = targets_of(rng)
            raw = {"type": "tick", "seq": seq, "t": seq * s.dt, "q": (q + nrng.normal(0, 0.01, q.size)).tolist(),
                   "targets": targets, "ref": seq}
            a = fast._reply(encode({**raw, "session": sid[fast]}))
            took_fast += calls[-1] is not None
            with monkeypatch.context() as m:
                m.setattr(server, "fast_tick", lambda raw: None)
                b = full._reply(encode({**raw, "session": sid[full]}))
            a.pop("session"), b.pop("session")
            if a["type"] == "command":
                commands += 1
                for k in _TIMES:
                    a["diagnostics"].pop(k), b["diagnostics"].pop(k)
                q = np.clip(q + np.array(a["qdot"]) * s.dt, s.robot.q_min, s.robot.q_max)
            else:
                errors += 1
                a["session"] = b["session"] = None
            assert a == b, (targets, a, b)
            ta, tb = fast.sessions[sid[fast]].scenario.tasks, full.sessions[sid[full]].scenario.tasks
            for x, y in zip(ta, tb):
                assert np.array_equal(np.atleast_1d(x.target), np.atleast_1d(y.target))
    finally:
        fast.close(), full.close()
    return commands, errors, took_fast, sum(p is not None for p in plain)


def test_ticks_with_targets_reply_as_the_full_path(monkeypatch):
    from pathlib import Path

    from cdtsqp.scenario.scenario import load_scenario

    s = load_scenario(Path(__file__).resolve().parents[1] / "tasks" / "nao_tray.yaml")
    commands, errors, took_fast, applied = _both_paths(monkeypatch, s, "qp-sri", lambda rng: _random_targets(rng, 0.9),
                                                       500, 31)
    assert commands > 130 and errors > 100 and took_fast > 130 and applied > 60, (commands, errors, took_fast, applied)


def test_hand_and_frame_targets_reply_as_the_full_path(monkeypatch, tmp_path):
    """The dual Panda's hand (arm1_pose), frame (frame_orientation on an elbow) and absolute
    translation tasks, streamed plain targets: the coefficients path keeps the task's primitive
    (its frame), the full path builds a new one; the replies must still be equal."""
    from cdtsqp.scenario.scenario import load_scenario

    path = tmp_path / "s.yaml"
    path.write_text("""
robot: panda_dual
dt: 0.01
duration: 1.0
tasks:
  - {name: hand, primitive: arm1_pose, target: {position: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0], relative: true}, gain: 2.0}
  - {name: middle, primitive: absolute_translation, target: {position: [0.0, 0.0, 0.0], relative: true}, gain: 2.0}
  - {name: elbow, primitive: frame_orientation, frame: arm1_link4, target: {quaternion: [1.0, 0.0, 0.0, 0.0],
     relative: true}, gain: 1.0, priority: 2}
controllers:
  qp: {type: qp, damping: dls, lambda: 1.0e-4}
""")
    s = load_scenario(path)

    def targets(rng: random.Random) -> dict:
        def quat() -> list:
            v = [rng.gauss(0, 1) for _ in range(4)]
            return [x / math.sqrt(sum(y * y for y in v)) for x in v]
        rotation = ("quaternion", quat()) if rng.random() < 0.5 else ("rpy", [rng.uniform(-3, 3) for _ in range(3)])
        out = {"hand": {"position": [rng.uniform(0.2, 0.6), rng.uniform(-0.3, 0.3), rng.uniform(0.2, 0.6)],
                        rotation[0]: rotation[1]},
               "middle": {"position": [rng.uniform(0.2, 0.6), 0.0, rng.uniform(0.2, 0.6)]},
               "elbow": {"quaternion": quat()}}
        return {k: v for k, v in out.items() if rng.random() < 0.7} or {"middle": out["middle"]}

    commands, errors, took_fast, applied = _both_paths(monkeypatch, s, "qp", targets, 60, 37)
    assert commands == took_fast == applied == 60 and errors == 0, (commands, errors, took_fast, applied)
