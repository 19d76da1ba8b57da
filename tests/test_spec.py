"""Specs: the shipped ones are valid; every kind of bad input is a SpecError naming file, line, field."""

import json
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from cdtsqp.cli.main import app
from typer.testing import CliRunner

from cdtsqp.errors import SpecError
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.scenario.spec import schema

TASKS = Path(__file__).resolve().parents[1] / "tasks"
SHIPPED = sorted(TASKS.glob("*.yaml")) + sorted(TASKS.glob("paper/*.yaml"))
runner = CliRunner()


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_specs_are_valid(path):
    s = load_scenario(path)
    assert s.ticks > 0 and s.tasks and s.spec.controllers


def test_the_paper_specs_name_all_six_controllers():
    for name in ("nao_tray", "nao_tray_priority", "nao_tray_physical", "panda_box"):
        s = load_scenario(TASKS / f"{name}.yaml")
        assert {"cf-pinv", "cf-tsvd", "cf-dls", "cf-sri", "qp-dls", "qp-sri"} <= set(s.spec.controllers)


def base_spec():
    return yaml.safe_load((TASKS / "nao_tray.yaml").read_text())


def write(tmp_path, data, name="spec.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def mutate(fn):
    data = base_spec()
    fn(data)
    return data


BAD = {
    "unknown primitive": (lambda d: d["tasks"][0].update(primitive="absolute_pos"), "tasks[0].primitive"),
    "target of the wrong shape": (lambda d: d["tasks"][0]["target"].update(position=[0.1, 0.2]), "tasks[0].target.position"),
    "target missing its orientation": (lambda d: d["tasks"][0]["target"].pop("rpy"), "tasks[0]"),
    "negative gain": (lambda d: d["tasks"][1].update(gain=-0.4), "tasks[1].gain"),
    "lambda not positive": (lambda d: d["controllers"]["cf-dls"].update({"lambda": 0.0}), "controllers.cf-dls.lambda"),
    "unknown solver": (lambda d: d["controllers"]["qp-sri"].update(solver="gurobo"), "controllers.qp-sri.solver"),
    "dt not positive": (lambda d: d.update(dt=0.0), "dt"),
    "unknown field": (lambda d: d.update(duraton=3.0), "duraton"),
    "no controller": (lambda d: d.update(controllers={}), "controllers"),
    "non-unit quaternion": (lambda d: d["tasks"][2]["target"].update(quaternion=[1, 1, 0, 0]), "tasks[2].target.quaternion"),
    "duplicate task names": (lambda d: d["tasks"][1].update(name="tray_pose"), ""),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_specs_name_file_line_and_field(tmp_path, case):
    fn, field = BAD[case]
    p = write(tmp_path, mutate(fn))
    with pytest.raises(SpecError) as exc:
        load_scenario(p)
    msg = str(exc.value)
    assert str(p) in msg and re.search(r"line \d+", msg), msg
    assert field in msg, msg
    result = runner.invoke(app, ["validate", str(p)])
    assert result.exit_code == 2
    assert "error:" in result.output and "Traceback" not in result.output


def test_line_numbers_point_at_the_field(tmp_path):
    p = write(tmp_path, mutate(lambda d: d["tasks"][1].update(gain=-1.0)))
    lines = p.read_text().splitlines()
    with pytest.raises(SpecError) as exc:
        load_scenario(p)
    line = int(re.search(r"line (\d+)", str(exc.value)).group(1))
    assert "gain" in lines[line - 1]


@pytest.mark.parametrize("mut, field", [
    (lambda d: d.update(initial={"LShoulderPich": 0.5}), "initial.LShoulderPich"),
    (lambda d: d.update(initial=[0.0] * 9), "initial"),
    (lambda d: d.update(robot="nao_h26"), "robot"),
    (lambda d: d["tasks"].append({"name": "p", "primitive": "posture", "gain": 1.0, "priority": 2,
                                  "target": {"joints": {"Elbow": 0.1}}}), "tasks[3].target.joints.Elbow"),
])
def test_joint_names_that_do_not_match_the_robot(tmp_path, mut, field):
    p = write(tmp_path, mutate(mut))
    with pytest.raises(SpecError) as exc:
        load_scenario(p)
    assert field in str(exc.value) and str(p) in str(exc.value)


def test_malformed_yaml_and_missing_file(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("robot: nao_h25\ntasks: [\n")
    with pytest.raises(SpecError, match=r"broken.yaml \(line \d+\)"):
        load_scenario(p)
    with pytest.raises(SpecError, match="existing YAML"):
        load_scenario(tmp_path / "nope.yaml")


def test_schema_command_prints_a_json_schema():
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    doc = json.loads(result.output)
    assert doc == schema() and "tasks" in doc["properties"] and "controllers" in doc["properties"]


def test_relative_targets_are_resolved_against_the_start(tmp_path):
    s = load_scenario(TASKS / "panda_box.yaml")
    grasp = next(t for t in s.tasks if t.name == "grasp")
    from cdtsqp.cdts.space import cdts
    from cdtsqp.robot.kinematics import arm_poses

    c = cdts(arm_poses(s.robot, s.theta0))
    np.testing.assert_allclose(grasp.target, c.x_r, atol=1e-12)  # "keep the grasp" = the start x_r
