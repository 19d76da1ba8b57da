"""Bring your own robot: URDF sources (package://, PACKAGE:ROBOT), chain discovery, joint kinds
(continuous joints with FD-tested Jacobians, prismatic ones) and `robots add` (docs/design.md §6, §8.3)."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from cdtsqp.errors import InputError, RobotError
from cdtsqp.robot import sources
from cdtsqp.robot.authoring import add_robot, descriptor_yaml, propose
from cdtsqp.robot.chains import discover_arms
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import _parse_model, load_robot
from urdfgen import dual_arm_urdf, write_package

FEW = 128  # home samples (the rule, not its search, is tested)
MIXED = dict(kinds1=("revolute", "continuous", "prismatic", "revolute"),
             kinds2=("continuous", "revolute", "revolute", "continuous"))


def _robot(tmp_path: Path, **kw):
    (tmp_path / "duo.urdf").write_text(dual_arm_urdf(**kw))
    return add_robot("duo", str(tmp_path / "duo.urdf"), "a_ee", "b_ee", out=tmp_path / "duo.yaml", samples=FEW).robot


# ------------------------------------------------------------------------------ sources
def test_package_uris_resolve_against_the_files_own_tree(tmp_path):
    urdf = write_package(tmp_path / "ws" / "src")
    assert sources.package_uris(urdf) == [("duo_description", "meshes/tet.stl")]
    f = sources.resolve_uri("package://duo_description/meshes/tet.stl", urdf)
    assert f == (tmp_path / "ws" / "src" / "duo_description" / "meshes" / "tet.stl").resolve()
    assert sources.package_dirs(urdf) == [str((tmp_path / "ws" / "src").resolve())]
    assert sources.resolve_uri("package://duo_description/meshes/none.stl", urdf) is None
    assert sources.resolve_uri("package://other_pkg/meshes/tet.stl", urdf) is None
    assert sources.resolve_uri("../meshes/tet.stl", urdf) == f  # relative to the model file


def test_package_uris_resolve_through_ros_package_path(tmp_path, monkeypatch):
    write_package(tmp_path / "share")
    model = tmp_path / "elsewhere" / "duo.urdf"
    model.parent.mkdir()
    model.write_text(dual_arm_urdf(mesh="package://duo_description/meshes/tet.stl"))
    assert sources.resolve_uri("package://duo_description/meshes/tet.stl", model) is None
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "share"))
    assert sources.resolve_uri("package://duo_description/meshes/tet.stl", model).is_file()


def test_package_robot_names(tmp_path, monkeypatch):
    assert sources.is_package_ref("example-robot-data:baxter") and not sources.is_package_ref("robots/x.urdf")
    with pytest.raises(RobotError, match="PACKAGE one of example-robot-data") as e:
        sources.resolve_model("no-such-pkg:robot", tmp_path, "d.yaml")
    assert e.value.field == "model"
    fake = tmp_path / "site" / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
    (fake / "duo_description" / "urdf").mkdir(parents=True)
    (fake / "duo_description" / "urdf" / "duo.urdf").write_text(dual_arm_urdf())
    monkeypatch.setattr(sources, "_robots_dir", lambda pkg: fake)
    assert sources.resolve_model("example-robot-data:duo", tmp_path, "d.yaml") == \
        (fake / "duo_description" / "urdf" / "duo.urdf").resolve()
    with pytest.raises(RobotError, match=r"a robot of example-robot-data \(duo\)"):
        sources.resolve_model("example-robot-data:baxtr", tmp_path, "d.yaml")
    monkeypatch.setattr(sources, "_robots_dir", lambda pkg: None)
    with pytest.raises(RobotError, match=r"cdtsqp\[robots\]"):
        sources.resolve_model("example-robot-data:duo", tmp_path, "d.yaml", "--model")


# ------------------------------------------------------------------------------ chains
def test_chains_from_the_common_root_to_each_end_effector(tmp_path):
    (tmp_path / "duo.urdf").write_text(dual_arm_urdf(**MIXED))
    m = _parse_model(tmp_path / "duo.urdf", "src")
    assert discover_arms(m, ("a_ee", "b_ee"), "src") == (["a1", "a2", "a3", "a4"], ["b1", "b2", "b3", "b4"])
    assert discover_arms(m, ("a_link2", "b_ee"), "src")[0] == ["a1", "a2"]


def test_a_shared_torso_joint_is_refused_unless_assigned(tmp_path):
    (tmp_path / "duo.urdf").write_text(dual_arm_urdf(torso="prismatic"))
    m = _parse_model(tmp_path / "duo.urdf", "src")
    with pytest.raises(RobotError) as e:
        discover_arms(m, ("a_ee", "b_ee"), "duo.urdf")
    assert e.value.source == "duo.urdf" and e.value.field == "--arm1"
    assert "torso_joint move(s) both" in str(e.value) and "--arm2" in str(e.value)
    # explicitly: the torso in arm 1, or in neither arm
    assert discover_arms(m, ("a_ee", "b_ee"), "s", (["torso_joint", "a1", "a2", "a3"], ["b1", "b2", "b3"]))[0][0] \
        == "torso_joint"
    assert discover_arms(m, ("a_ee", "b_ee"), "s", (["a1", "a2", "a3"], ["b1", "b2", "b3"])) == \
        (["a1", "a2", "a3"], ["b1", "b2", "b3"])
    with pytest.raises(RobotError, match="one arm only"):
        discover_arms(m, ("a_ee", "b_ee"), "s", (["torso_joint", "a1"], ["torso_joint", "b1"]))
    with pytest.raises(RobotError, match="joints that move 'b_ee'") as e:
        discover_arms(m, ("a_ee", "b_ee"), "s", (["a1"], ["a2"]))
    assert e.value.field == "--arm2"
    with pytest.raises(RobotError, match="a frame of the model") as e:
        discover_arms(m, ("a_ee", "b_hand"), "s")
    assert e.value.field == "--ee2"


# ------------------------------------------------------------------------------ joint kinds
def test_continuous_and_prismatic_joints_with_fd_checked_jacobians(tmp_path):
    r = _robot(tmp_path, **MIXED)
    assert list(r.continuous) == [False, True, False, False, True, False, False, True]
    assert r.model.nq == r.n + 3  # three continuous joints hold (cos θ, sin θ)
    rng = np.random.default_rng(3)
    h = 1e-6
    for theta in rng.uniform(r.q_min, r.q_max, size=(25, r.n)):
        q = r.full_q(theta)
        for i in np.flatnonzero(r.continuous):
            j = r.q_idx[i]
            np.testing.assert_allclose(q[j:j + 2], [np.cos(theta[i]), np.sin(theta[i])], atol=1e-15)
        p = arm_poses(r, theta)
        J = np.zeros((2, 8, r.n))
        for k in range(r.n):
            d = np.zeros(r.n)
            d[k] = h
            hi, lo = arm_poses(r, theta + d), arm_poses(r, theta - d)
            J[0, :, k] = (hi.x1 - lo.x1) / (2 * h)
            J[1, :, k] = (hi.x2 - lo.x2) / (2 * h)
        np.testing.assert_allclose(p.J1, J[0], atol=1e-7)
        np.testing.assert_allclose(p.J2, J[1], atol=1e-7)
        assert np.any(p.J1[:, r.continuous[:r.n]] != 0)  # the continuous columns are not empty


def test_continuous_joint_angles_go_round(tmp_path):
    r = _robot(tmp_path, kinds1=("continuous",) * 3)
    th = np.array([0.3, -0.2, 0.1, 0.0, 0.1, -0.1])
    a = arm_poses(r, th)
    th2 = th.copy()
    th2[:3] += 2 * np.pi  # one turn of each continuous joint: the same pose
    np.testing.assert_allclose(arm_poses(r, th2).x1, a.x1, atol=1e-12)
    assert r.q_min[0] == -2 * np.pi and r.q_max[0] == 2 * np.pi


def test_other_joint_kinds_are_refused_naming_the_joint(tmp_path):
    text = dual_arm_urdf().replace('<joint name="b2" type="revolute">', '<joint name="b2" type="floating">')
    (tmp_path / "duo.urdf").write_text(text)
    m = _parse_model(tmp_path / "duo.urdf", "src")
    with pytest.raises(RobotError, match="a revolute, continuous or prismatic joint") as e:
        discover_arms(m, ("a_ee", "b_ee"), "duo.urdf")
    assert e.value.field == "--arm2[1]" and "'b2', a JointModelFreeFlyer" in str(e.value)
    raw = {"name": "duo", "model": "duo.urdf", "home": [0.0] * 6,
           "arms": [{"name": "a", "joints": ["a1", "a2", "a3"], "end_effector": "a_ee"},
                    {"name": "b", "joints": ["b1", "b2", "b3"], "end_effector": "b_ee"}]}
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(raw))
    with pytest.raises(RobotError, match="a revolute, continuous or prismatic joint") as e:
        load_robot(tmp_path / "d.yaml")
    assert e.value.field == "arms[1].joints[1]" and str((tmp_path / "d.yaml").resolve()) in str(e.value)


# ------------------------------------------------------------------------------ robots add
def test_robots_add_writes_a_descriptor_that_loads(tmp_path):
    (tmp_path / "models").mkdir()
    urdf = tmp_path / "models" / "duo.urdf"
    urdf.write_text(dual_arm_urdf(**MIXED, no_velocity=("a2", "b2")))
    with pytest.raises(RobotError, match="--velocity") as e:
        propose("duo", str(urdf), "a_ee", "b_ee")
    assert e.value.field == "joint 'a2'" and e.value.source == str(urdf.resolve())
    asked = []
    added = add_robot("duo", str(urdf), "a_ee", "b_ee", out=tmp_path / "duo.yaml", samples=FEW,
                      ask=lambda j: asked.append(j) or 1.5)
    assert asked == ["a2", "b2"]
    r, p = added.robot, added.proposal
    text = (tmp_path / "duo.yaml").read_text()
    assert "model: models/duo.urdf" in text and "# Home" in text and "sigma_min" in text
    assert r.joint_names == ("a1", "a2", "a3", "a4", "b1", "b2", "b3", "b4")
    assert r.v_max[1] == r.v_max[5] == 1.5 and r.v_max[0] == 2.0
    # home: inside the central 60 % of each range, and σ_min as reported
    span = r.q_max - r.q_min
    span[r.continuous] = 2 * np.pi
    lo = np.where(r.continuous, -np.pi, r.q_min)
    assert np.all(r.q_home >= lo + 0.2 * span - 1e-9) and np.all(r.q_home <= lo + 0.8 * span + 1e-9)
    assert min(p.sigma_min) > 0.01
    assert yaml.safe_load(descriptor_yaml(p))["home"] == [round(float(v), 4) for v in p.home]
    with pytest.raises(InputError, match="--force"):
        add_robot("duo", str(urdf), "a_ee", "b_ee", out=tmp_path / "duo.yaml", samples=FEW, velocity=1.0)
    again = add_robot("duo", str(urdf), "a_ee", "b_ee", out=tmp_path / "duo.yaml", samples=FEW, velocity=1.0, force=True)
    assert again.robot.v_max[1] == 1.0 and not list(tmp_path.glob(".*.part"))


# ------------------------------------------------------------------------------ CLI
def test_cli_robots_add_show_and_the_descriptor_schema(tmp_path):
    import json

    from typer.testing import CliRunner

    from cdtsqp.cli.main import app

    runner = CliRunner()
    urdf = tmp_path / "duo.urdf"
    urdf.write_text(dual_arm_urdf(**MIXED))
    out = tmp_path / "duo.yaml"
    r = runner.invoke(app, ["robots", "add", "duo", "--model", str(urdf), "--ee1", "a_ee", "--ee2", "b_ee",
                            "--out", str(out), "--samples", "64", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.output)
    assert doc["arms"] == [["a1", "a2", "a3", "a4"], ["b1", "b2", "b3", "b4"]] and len(doc["sigma_min"]) == 2
    assert out.is_file() and (tmp_path / "duo.mujoco.urdf").is_file()
    show = runner.invoke(app, ["robots", "show", str(out), "--json"])
    assert show.exit_code == 0
    arms = json.loads(show.output)["arms"]
    assert [j["kind"] for j in arms[0]["joints"]] == ["revolute", "continuous", "prismatic", "revolute"]
    assert arms[1]["sigma_min_home"] == pytest.approx(doc["sigma_min"][1], rel=1e-3)  # home written to 1e-4
    text = runner.invoke(app, ["robots", "show", str(out)])
    assert text.exit_code == 0 and "continuous" in text.output and "a_ee" in text.output
    again = runner.invoke(app, ["robots", "add", "duo", "--model", str(urdf), "--ee1", "a_ee", "--ee2", "b_hand",
                                "--out", str(tmp_path / "other.yaml"), "--samples", "64"])
    assert again.exit_code == 2 and "--ee2" in again.output and "b_ee" in again.output
    assert runner.invoke(app, ["robots"]).exit_code == 0  # the list is still there
    schema = json.loads(runner.invoke(app, ["schema", "--descriptor"]).output)
    assert {"model", "arms", "mujoco"} <= set(schema["properties"])
