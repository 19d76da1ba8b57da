"""Hostile and careless input (issue 12, "validation" and "summary"): every bad spec, descriptor or
--q-file is answered by exit code 2 and one paragraph naming the file and the field, without a
traceback and without writing anything; a closed-form run that breaks the limits says so.

The limits are stated in cdtsqp/data/yaml_io.py (file size, encoding, aliases, depth, duplicate
keys) and cdtsqp/data/numbers.py (finite, strict and bounded numbers).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp.data import numbers, yaml_io
from cdtsqp.errors import SpecError
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.scenario.spec import load_spec, schema

ROOT = Path(__file__).resolve().parents[1]
TASKS, ROBOTS = ROOT / "tasks", ROOT / "robots"
runner = CliRunner()
NAN, INF = float("nan"), float("inf")


def tray() -> dict:
    """nao_tray.yaml, short (10 ticks), two controllers, recordings into ./out."""
    d = yaml.safe_load((TASKS / "nao_tray.yaml").read_text())
    d.update(duration=0.05, output="out",
             controllers={"cf-sri": d["controllers"]["cf-sri"], "qp-sri": d["controllers"]["qp-sri"]})
    return d


def listing(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def refused(tmp_path: Path, monkeypatch, spec: Path, *words: str) -> None:
    """validate and run --no-log (and a plain run) answer exit 2, one paragraph naming the spec file
    and ``words``, no traceback, and write nothing."""
    monkeypatch.chdir(tmp_path)
    before = listing(tmp_path)
    for args in (["validate", str(spec)], ["run", str(spec), "--no-log"], ["run", str(spec)]):
        r = runner.invoke(app, args)
        out = r.output
        assert r.exit_code == 2, (args, out)
        assert "Traceback" not in out, out
        assert r.exception is None or isinstance(r.exception, SystemExit), r.exception
        text = out.strip()
        assert text.startswith("error:") and "\n\n" not in text, out  # one paragraph
        assert spec.name in " ".join(text.split()), out  # (Rich may wrap long lines)
        for w in words:
            assert w in " ".join(text.split()), (w, out)
    assert listing(tmp_path) == before, "nothing written"


def write_spec(tmp_path: Path, data: dict, name: str = "spec.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False, allow_unicode=True))
    return p


# ------------------------------------------------------------------ the YAML reader


def billion_laughs(levels: int = 9) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 9) + "]")
    return "\n".join(lines) + "\nrobot: nao_h25\n"


HOSTILE_FILES = {
    "billion laughs": (lambda: billion_laughs().encode(), ["aliases expanded"]),
    "many aliases": (lambda: ("x: &x 1\nl: [" + ", ".join(["*x"] * 500) + "]\n").encode(), ["aliases"]),
    "recursive alias": (lambda: b"robot: nao_h25\nloop: &l [1, *l]\n", ["recursive"]),
    "20 000-deep flow nesting": (lambda: ("tasks: " + "[" * 20000 + "]" * 20000 + "\n").encode(), ["nesting"]),
    "deep block nesting": (lambda: "".join(" " * i + f"k{i}:\n" for i in range(80)).encode() + b" " * 80 + b"v\n",
                           ["nesting"]),
    "2 MB file": (lambda: b"# padding\n" * 200_000 + b"robot: nao_h25\n", ["1048576 bytes"]),
    "Latin-1 file": (lambda: "name: tr\xe9s\nrobot: nao_h25\n".encode("latin-1"), ["UTF-8", "line 1", "0xe9"]),
    "Latin-1 on a later line": (lambda: "robot: nao_h25\n\n# caf\xe9\n".encode("latin-1"), ["UTF-8", "line 3"]),
    "binary file": (lambda: bytes(range(256)) * 8, ["binary"]),
    "UTF-16 file": (lambda: "robot: nao_h25\n".encode("utf-16"), ["UTF-8"]),
    "huge integer": (lambda: b"robot: nao_h25\ndt: " + b"9" * 50_000 + b"\n", ["valid YAML values"]),
    "unhashable key": (lambda: b"robot: nao_h25\n? [a, b]\n: 1\n", ["valid YAML"]),
}


@pytest.mark.parametrize("case", list(HOSTILE_FILES))
def test_hostile_yaml_files_are_refused_fast_and_cleanly(tmp_path, monkeypatch, case):
    make, words = HOSTILE_FILES[case]
    spec = tmp_path / "hostile.yaml"
    spec.write_bytes(make())
    refused(tmp_path, monkeypatch, spec, *words)


DUPLICATES = {
    "top-level key": ("dt: 0.005          # [s]\n", "dt", "dt: 0.005"),
    "key of a task": ("    gain: 0.4\n", "gain", None),
    "key of a controller": ("  cf-sri: {type: closed_form, inversion: sri, mu: 1.0e-2, mu: 2.0e-2}\n", "mu", None),
}


@pytest.mark.parametrize("case", list(DUPLICATES))
def test_duplicate_keys_are_refused_naming_key_and_lines(tmp_path, monkeypatch, case):
    line, key, where = DUPLICATES[case]
    text = (TASKS / "nao_tray.yaml").read_text()
    if case == "key of a controller":
        text = text.replace("  cf-sri:  {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}\n",
                            line)
    else:
        text = text.replace(line, line + line, 1)
    spec = tmp_path / "dup.yaml"
    spec.write_text(text)
    with pytest.raises(SpecError) as exc:
        load_spec(spec)
    assert f"duplicate key '{key}'" in str(exc.value) and "first" in str(exc.value)
    assert exc.value.field.split(".")[-1] == key
    if where:  # the second occurrence's line and the first's
        first = next(i for i, x in enumerate(text.splitlines(), 1) if x.startswith(where))
        assert f"(line {first + 1})" in str(exc.value) and f"on line {first}" in str(exc.value)
    refused(tmp_path, monkeypatch, spec, f"duplicate key '{key}'")


def test_a_hostile_descriptor_is_refused_through_the_spec(tmp_path, monkeypatch):
    desc = (ROBOTS / "nao_h25.yaml").read_text().replace("model: nao_h25.xml", f"model: {ROBOTS / 'nao_h25.xml'}")
    cases = {
        "latin1.yaml": (("# caf\xe9\n" + desc).encode("latin-1"), "UTF-8"),
        "dup.yaml": (desc.replace("  LWristYaw: 0.0\n", "  LWristYaw: 0.0\n  LWristYaw: 0.1\n", 1).encode(),
                     "duplicate key 'LWristYaw'"),
        "laughs.yaml": ((billion_laughs() + desc.replace("name: nao_h25", "name: x")).encode(), "aliases"),
        "nan.yaml": (desc.replace("  LWristYaw: 0.0\n", "  LWristYaw: .nan\n", 1).encode(), "home.LWristYaw"),
        "bool.yaml": (desc.replace("  LWristYaw: 0.0\n", "  LWristYaw: true\n", 1).encode(), "home.LWristYaw"),
    }
    for name, (content, words) in cases.items():
        (tmp_path / name).write_bytes(content)
        d = tray()
        d["robot"] = name
        refused(tmp_path, monkeypatch, write_spec(tmp_path, d, f"uses-{name}"), name, "robot", words)


@pytest.mark.parametrize("content, words", [
    (bytes(range(256)), "binary"),
    ("0.1, 0.2 # caf\xe9\n".encode("latin-1"), "UTF-8"),
    (b"0," * 600_000, "1048576 bytes"),
])
def test_a_bad_q_file_is_refused_with_its_name(tmp_path, content, words):
    qf = tmp_path / "q.csv"
    qf.write_bytes(content)
    r = runner.invoke(app, ["kinematics", "nao_h25", "--q-file", str(qf), "--json"])
    assert r.exit_code == 2 and "Traceback" not in r.output, r.output
    assert "q.csv" in r.output and words in " ".join(r.output.split()), r.output


def test_yaml_limits_are_stated_and_ordinary_aliases_still_load(tmp_path):
    assert yaml_io.MAX_BYTES == 1 << 20 and yaml_io.MAX_DEPTH >= 16 and yaml_io.MAX_ALIASES >= 10
    # yaml.safe_dump writes an anchor and aliases for a shared object: a few are fine
    d = tray()
    shared = {"type": "closed_form", "inversion": "sri"}
    d["controllers"] = {"a": shared, "b": shared}
    p = tmp_path / "shared.yaml"
    p.write_text(yaml.safe_dump(d))
    assert "*id" in p.read_text()
    assert set(load_spec(p).controllers) == {"a", "b"}
    # a UTF-8 byte-order mark is accepted, and line numbers still point at the field
    d = tray()
    d["dt"] = 0.0
    p.write_bytes(b"\xef\xbb\xbf" + yaml.safe_dump(d, sort_keys=False).encode())
    with pytest.raises(SpecError, match=r"line \d+, field 'dt'"):
        load_spec(p)


# ------------------------------------------------------------------ numbers that match the physics


def _target(task: int, **kw):
    def edit(d):
        d["tasks"][task]["target"] = kw
    return edit


def _add_task(task: dict):
    def edit(d):
        d["tasks"].append(task)
    return edit


def _ctrl(name: str, **kw):
    def edit(d):
        d["controllers"][name] = {**d["controllers"][name], **kw}
    return edit


def _mujoco(**kw):
    def edit(d):
        d["simulator"] = {"type": "mujoco", **kw}
    return edit


BAD_NUMBERS = {
    # NaN / inf in every target kind
    "NaN position": (_target(0, position=[NAN, 0.0, 0.07], rpy=[0, -0.2, 0]), "tasks[0].target", "position[0]"),
    "inf position": (_target(0, position=[0.2, INF, 0.07], rpy=[0, -0.2, 0]), "tasks[0].target", "position[1]"),
    "-inf position": (_target(0, position=[0.2, 0.0, -INF], rpy=[0, -0.2, 0]), "tasks[0].target", "position[2]"),
    "NaN rpy": (_target(0, position=[0.2, 0.0, 0.07], rpy=[0, NAN, 0]), "tasks[0].target", "rpy[1]"),
    "inf rpy": (_target(0, position=[0.2, 0.0, 0.07], rpy=[INF, 0, 0]), "tasks[0].target", "rpy[0]"),
    "NaN quaternion": (_target(2, quaternion=[NAN, 0.0, 0.0, 0.0]), "tasks[2].target", "quaternion[0]"),
    "NaN quaternion component": (_target(2, quaternion=[1.0, 0.0, NAN, 0.0]), "tasks[2].target", "quaternion[2]"),
    "inf quaternion": (_target(2, quaternion=[INF, 0.0, 0.0, 0.0]), "tasks[2].target", "quaternion"),
    "NaN distance": (_target(1, distance=NAN), "tasks[1].target.distance", "finite"),
    "inf distance": (_target(1, distance=INF), "tasks[1].target.distance", "finite"),
    "NaN posture joint": (_add_task({"name": "post", "primitive": "posture", "target": {"joints": {"LElbowRoll": NAN}},
                                     "gain": 1.0, "priority": 2}), "tasks[3].target", "joints.LElbowRoll"),
    "inf manipulability": (_add_task({"name": "manip", "primitive": "manipulability", "target": {"value": INF},
                                      "gain": 1.0, "priority": 2}), "tasks[3].target.value", "finite"),
    # beyond the stated bounds
    "position 1e308": (_target(0, position=[1e308, 0.0, 0.07], rpy=[0, -0.2, 0]), "tasks[0].target.position[0]", "10 m"),
    "position 11 m": (_target(0, position=[0.2, -11.0, 0.07], rpy=[0, -0.2, 0]), "tasks[0].target.position[1]", "10 m"),
    "rpy 100 rad": (_target(0, position=[0.2, 0.0, 0.07], rpy=[0, 0, 100.0]), "tasks[0].target.rpy[2]", "rad"),
    "distance 1e9": (_target(1, distance=1e9), "tasks[1].target.distance", "10"),
    # strict types: no bool and no string for a number
    "dt: true": (lambda d: d.update(dt=True), "dt", "valid number"),
    "dt: false": (lambda d: d.update(dt=False), "dt", "valid number"),
    "dt as a string": (lambda d: d.update(dt="0.005"), "dt", "valid number"),
    "gain: true": (lambda d: d["tasks"][0].update(gain=True), "tasks[0].gain", "valid number"),
    "priority: true": (lambda d: d["tasks"][0].update(priority=True), "tasks[0].priority", "not a bool"),
    "position with a bool": (_target(0, position=[True, 0.0, 0.07], rpy=[0, -0.2, 0]), "tasks[0].target.position[0]",
                             "valid number"),
    "initial with a bool": (lambda d: d["initial"].update(LElbowRoll=True), "initial", "valid number"),
    "seed as a float": (_mujoco(seed=1.5), "simulator.seed", "integer"),
    # dt, duration and the tick count
    "dt 1e-12": (lambda d: d.update(dt=1e-12), "dt", "0.00001"),
    "dt 2 s": (lambda d: d.update(dt=2.0, duration=4.0), "dt", "less than or equal to 1"),
    "dt NaN": (lambda d: d.update(dt=NAN), "dt", "finite"),
    "duration inf": (lambda d: d.update(duration=INF), "duration", "finite"),
    "too many ticks": (lambda d: d.update(dt=1e-5, duration=1000.0), "duration", "10000000 ticks"),
    # controllers: .inf and NaN refused
    "λ inf": (_ctrl("cf-sri", inversion="dls", **{"lambda": INF}), "controllers.cf-sri.lambda", "finite"),
    "β inf": (_ctrl("cf-sri", beta=INF), "controllers.cf-sri.beta", "finite"),
    "μ inf": (_ctrl("cf-sri", mu=INF), "controllers.cf-sri.mu", "finite"),
    "λ_max inf": (_ctrl("cf-sri", lambda_max=INF), "controllers.cf-sri.lambda_max", "finite"),
    "tsvd threshold inf": (_ctrl("cf-sri", inversion="tsvd", threshold=INF), "controllers.cf-sri.threshold", "finite"),
    "QP β NaN": (_ctrl("qp-sri", beta=NAN), "controllers.qp-sri.beta", "finite"),
    "QP λ bool": (_ctrl("qp-sri", **{"lambda": True}), "controllers.qp-sri.lambda", "valid number"),
    # simulator: noise, push and timestep
    "noise inf": (_mujoco(noise={"std": INF}), "simulator.noise.std", "finite"),
    "noise 5 rad": (_mujoco(noise={"std": 5.0}), "simulator.noise.std", "less than or equal to 1"),
    "push force inf": (_mujoco(disturbance={"push": {"body": "l_wrist", "force": [INF, 0, 0], "duration": 1.0}}),
                       "simulator.disturbance.push.force[0]", "finite"),
    "push duration inf": (_mujoco(disturbance={"push": {"body": "l_wrist", "force": [1.0, 0, 0], "duration": INF}}),
                          "simulator.disturbance.push.duration", "finite"),
    "push force 1e9 N": (_mujoco(disturbance={"push": {"body": "l_wrist", "force": [0, 1e9, 0], "duration": 1.0}}),
                         "simulator.disturbance.push.force[1]", "10000"),
    "timestep inf": (_mujoco(timestep=INF), "simulator.timestep", "finite"),
    "timestep 1e-12": (_mujoco(timestep=1e-12), "simulator.timestep", "greater than or equal"),
    "χ NaN": (lambda d: d.update(chi=NAN), "chi", "finite"),
    # the initial pose
    "initial NaN": (lambda d: d["initial"].update(LElbowRoll=NAN), "initial", "finite"),
}


@pytest.mark.parametrize("case", list(BAD_NUMBERS))
def test_bad_numbers_are_refused_naming_file_and_field(tmp_path, monkeypatch, case):
    edit, field, words = BAD_NUMBERS[case]
    d = tray()
    edit(d)
    spec = write_spec(tmp_path, d, "bad-number.yaml")
    refused(tmp_path, monkeypatch, spec, f"field '{field}", words)


INITIAL_OUT = {
    "by name, above": (lambda d: d["initial"].update(LElbowRoll=3.0), "initial.LElbowRoll", "LElbowRoll = 3 rad"),
    "by name, below": (lambda d: d["initial"].update(RShoulderPitch=-3.0), "initial.RShoulderPitch",
                       "RShoulderPitch = -3 rad"),
    "several joints": (lambda d: d["initial"].update(LElbowRoll=1.0, RElbowRoll=-1.0), "initial.LElbowRoll",
                       "1 more joint"),
    "as a list": (lambda d: d.update(initial=[0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 3.5, 0.0]), "initial[8]",
                  "RElbowRoll = 3.5 rad"),
}


@pytest.mark.parametrize("case", list(INITIAL_OUT))
def test_an_initial_pose_outside_the_limits_is_refused_naming_the_joint(tmp_path, monkeypatch, case):
    edit, field, words = INITIAL_OUT[case]
    d = tray()
    edit(d)
    spec = write_spec(tmp_path, d, "outside.yaml")
    refused(tmp_path, monkeypatch, spec, f"field '{field}'", words, "allow_initial_outside_limits", "rad of")


def test_an_initial_pose_outside_the_limits_is_accepted_with_the_opt_in(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    d = tray()
    d["initial"].update(LElbowRoll=0.3)  # 0.33 rad past its upper limit -0.035
    d["allow_initial_outside_limits"] = True
    spec = write_spec(tmp_path, d, "opt-in.yaml")
    s = load_scenario(spec)
    assert s.theta0[s.robot.joint_names.index("LElbowRoll")] == 0.3
    assert runner.invoke(app, ["validate", str(spec)]).exit_code == 0
    r = runner.invoke(app, ["run", str(spec), "--no-log", "-c", "qp-sri", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["runs"][0]["summary"]["ticks"] == 10
    assert not (tmp_path / "out").exists()
    d["allow_initial_outside_limits"] = "yes please"
    refused(tmp_path, monkeypatch, write_spec(tmp_path, d, "opt-in-bad.yaml"), "allow_initial_outside_limits")


def test_integers_still_count_as_numbers(tmp_path):
    d = tray()
    d.update(dt=1, duration=2)  # ints for floats: fine
    d["tasks"][1]["gain"] = 1
    d["initial"]["LShoulderPitch"] = 1
    s = load_spec(write_spec(tmp_path, d))
    assert s.dt == 1.0 and isinstance(s.dt, float) and s.tasks[1].gain == 1.0


def test_the_schema_states_the_bounds():
    text = json.dumps(schema())
    assert "allow_initial_outside_limits" in text
    props = schema()["properties"]
    assert props["dt"]["minimum"] == numbers.DT_MIN and props["dt"]["maximum"] == numbers.DT_MAX
    target = schema()["$defs"]["Target"]["properties"]
    assert "10 m" in target["position"]["description"]
    items = target["position"]["anyOf"][0]["items"]
    assert items["maximum"] == numbers.WORKSPACE_M and items["minimum"] == -numbers.WORKSPACE_M
    r = runner.invoke(app, ["schema"])
    assert r.exit_code == 0 and json.loads(r.output) == schema()


def test_a_runtime_target_leaves_non_finite_values_to_its_caller():
    """The service answers NaN/inf with NON_FINITE (32): Target itself range-checks finite values only."""
    from cdtsqp.tasks import Target

    t = Target(position=[NAN, 0.0, 0.0])
    assert t.non_finite() == "position[0] = nan"
    assert Target(quaternion=[NAN, 0, 0, 0]).non_finite().startswith("quaternion[0]")
    assert Target(position=[0.1, 0.2, 0.3]).non_finite() is None
    with pytest.raises(ValueError, match="10 m"):
        Target(position=[1e300, 0.0, 0.0])
    with pytest.raises(ValueError):
        Target(position=[True, 0.0, 0.0])
    assert math.isnan(Target(rpy=[0, NAN, 0]).rpy[1])


# ------------------------------------------------------------------ closed-form runs that misbehave say so


def test_a_closed_form_run_breaking_the_limits_warns_with_the_numbers_kept(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    d = tray()
    for t in d["tasks"]:
        t["gain"] = 50.0  # far beyond what the joints can follow
    d["tasks"][0]["target"]["position"] = [0.3, 0.0, 0.3]
    d["duration"] = 0.25
    d["controllers"] = {"cf-pinv": {"type": "closed_form", "inversion": "pinv"}, "qp-sri": {"type": "qp"}}
    spec = write_spec(tmp_path, d, "burst.yaml")
    r = runner.invoke(app, ["run", str(spec), "--no-log", "--json"])
    assert r.exit_code == 0, r.output
    runs = {x["controller"]: x["summary"] for x in json.loads(r.stdout)["runs"]}
    cf, qp = runs["cf-pinv"], runs["qp-sri"]
    assert cf["velocity_violations_total"] > 0 and cf["position_violations_total"] > 0  # kept as measured
    burst = next(w for w in cf["warnings_text"] if w.startswith("velocity burst"))
    assert f"{cf['qdot_max']:.3g} rad/s" in burst and cf["qdot_max_joint"] in burst
    assert any(w.startswith("joint-limit violations") and str(cf["position_violations_total"]) in w
               for w in cf["warnings_text"])
    assert qp["warnings_text"] == [] and qp["velocity_violations_total"] == 0  # the QP keeps the limits
    r = runner.invoke(app, ["run", str(spec), "--no-log", "-c", "cf-pinv"])
    assert r.exit_code == 0 and "warning: velocity burst" in " ".join(r.output.split())
    assert "limit warnings" in r.output


def test_summary_warnings_on_a_synthetic_log():
    import numpy as np
    from runlog_factory import make_log

    from cdtsqp.run.summary import summarize

    log = make_log(T=200)
    s = summarize(log)
    # the factory pushes joint 0 onto its stop with an outward command: a position warning only
    assert s.velocity_violations_total == 0 and not any("velocity" in w for w in s.warnings_text)
    assert (s.position_violations_total > 0) == any("joint-limit" in w for w in s.warnings_text)
    log.qdot[17, 2] = 1e9
    s = summarize(log)
    burst = next(w for w in s.warnings_text if w.startswith("velocity burst"))
    assert "j2 at tick 17" in burst and "5e+08×" in burst and np.isclose(s.qdot_max, 1e9)
    assert s.to_dict()["warnings_text"] == list(s.warnings_text)


@pytest.mark.parametrize("q", ["1e300,0,0,0,0,0,0,0,0,0", "0,0,0,0,0,0,0,0,0,-40"])
def test_q_far_beyond_the_joint_limits_is_refused(q, tmp_path):
    """--q and --q-file values must lie within one turn of each joint's limits (exit 2, joint named)."""
    from typer.testing import CliRunner

    from cdtsqp.cli.main import app

    qfile = tmp_path / "q.csv"
    qfile.write_text(q + "\n")
    for args in (["kinematics", "nao_h25", "--q", q], ["kinematics", "nao_h25", "--q-file", str(qfile)]):
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 2, r.output
        assert "within one turn" in r.output and "Traceback" not in r.output
        assert ("LShoulderPitch" if q.startswith("1e300") else "RWristYaw") in r.output
