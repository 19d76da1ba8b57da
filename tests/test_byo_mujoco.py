"""MuJoCo from a URDF (cdtsqp/robot/mujoco_export.py): mesh conversion at robots add time, contact
exclusions, the warning naming bodies in contact at the initial pose, derived servo gains, and the
descriptor's mujoco section (errors naming file and field)."""

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import yaml
from urdfgen import OBJ, STL, dual_arm_urdf

from cdtsqp.errors import RobotError
from cdtsqp.robot.authoring import add_robot
from cdtsqp.robot.model import load_robot
from cdtsqp.robot.mujoco_export import adjacent, contact_exclusions, export_mujoco, joints_apart
from cdtsqp.sim import MujocoSimConfig, make_simulator
from cdtsqp.sim.actuation import SERVO_OMEGA, resolve_actuation


FEW = 128  # home samples (the rule, not its search, is tested)


def _meshed(tmp_path: Path, **kw) -> Path:
    (tmp_path / "pkg" / "meshes").mkdir(parents=True)
    (tmp_path / "pkg" / "meshes" / "box.obj").write_text(OBJ)
    (tmp_path / "pkg" / "urdf").mkdir()
    urdf = tmp_path / "pkg" / "urdf" / "duo.urdf"
    urdf.write_text(dual_arm_urdf(collision_mesh=("package://pkg/meshes/box.obj", "0.01 0.02 0.01"), **kw))
    return urdf


def test_collision_meshes_become_stl_files_mujoco_reads(tmp_path):
    urdf = _meshed(tmp_path)
    (tmp_path / "out").mkdir()
    mjcf = export_mujoco(urdf, tmp_path / "out", "duo")
    assert mjcf == tmp_path / "out" / "duo.mujoco.urdf"
    stls = sorted((tmp_path / "out" / "duo_meshes").glob("*.stl"))
    assert [f.name for f in stls] == ["0_box.stl"]  # one file for the six uses of the same mesh
    m = mujoco.MjModel.from_xml_path(str(mjcf))  # relative mesh paths: loads from anywhere
    assert m.nmesh == 1 and m.ngeom == 6  # one mesh asset, one geom per arm link
    assert {m.body(b).name for b in range(m.nbody)} >= {"a_ee", "b_ee", "a_link3"}  # fixed links kept
    # the scale (0.01, 0.02, 0.01) is applied once: the 1 x 2 x 3 box becomes 1 x 4 x 3 cm
    # (MuJoCo turns a mesh into its principal axes: compare the sorted extents)
    v = m.mesh_vert[m.mesh_vertadr[0]:m.mesh_vertadr[0] + m.mesh_vertnum[0]]
    np.testing.assert_allclose(np.sort(np.ptp(v, axis=0)), [0.01, 0.03, 0.04], atol=1e-6)
    assert "box.obj" not in mjcf.read_text() and not list((tmp_path / "out").glob(".*"))


def test_missing_collision_mesh_names_the_link(tmp_path):
    urdf = tmp_path / "duo.urdf"
    urdf.write_text(dual_arm_urdf(collision_mesh=("package://none/box.stl", "1 1 1")))
    with pytest.raises(RobotError, match="package://none/box.stl") as e:
        export_mujoco(urdf, tmp_path, "duo")
    assert e.value.field == "link 'a_link1' collision mesh" and e.value.source == str(urdf)


def test_ascii_stl_meshes_are_converted_and_mujoco_agrees_with_pinocchio(tmp_path):
    (tmp_path / "tet.stl").write_text(STL)
    urdf = tmp_path / "duo.urdf"
    urdf.write_text(dual_arm_urdf(kinds1=("revolute", "continuous", "prismatic"),
                                  collision_mesh=("tet.stl", "1 1 1")))
    added = add_robot("duo", str(urdf), "a_ee", "b_ee", out=tmp_path / "duo.yaml", samples=FEW)
    r = added.robot
    assert r.mujoco_path == (tmp_path / "duo.mujoco.urdf").resolve() and r.camera["azimuth"] == 180.0
    m = mujoco.MjModel.from_xml_path(str(r.mujoco_path))
    d = mujoco.MjData(m)
    adr = [m.jnt_qposadr[m.joint(j).id] for j in r.joint_names]
    for th in np.random.default_rng(1).uniform(np.maximum(r.q_min, -3), np.minimum(r.q_max, 3), (10, r.n)):
        d.qpos[adr] = th
        mujoco.mj_kinematics(m, d)
        for k, f in enumerate(r.ee_frames):
            np.testing.assert_allclose(d.xpos[m.body(f).id], r.ee_placements(th)[k].translation, atol=1e-6)


def test_contacts_at_the_initial_pose_are_named_unless_excluded(tmp_path):
    urdf = tmp_path / "duo.urdf"
    urdf.write_text(dual_arm_urdf(ee_box=0.5))  # 0.5 m cubes on hands 0.4 m apart at Θ = 0
    mjcf = export_mujoco(urdf, tmp_path, "duo")
    m = mujoco.MjModel.from_xml_path(str(mjcf))
    a, b = m.body("a_ee").id, m.body("b_ee").id
    assert joints_apart(m, a, b) == 6 and not adjacent(m, a, b)
    raw = {"name": "duo", "model": "duo.urdf", "home": [0.0] * 6,
           "arms": [{"name": "a", "joints": ["a1", "a2", "a3"], "end_effector": "a_ee"},
                    {"name": "b", "joints": ["b1", "b2", "b3"], "end_effector": "b_ee"}],
           "mujoco": {"model": "duo.mujoco.urdf"}}
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(raw))
    sim = make_simulator(load_robot(tmp_path / "d.yaml"), {"type": "mujoco"})
    sim.reset(np.zeros(6))
    assert sim.initial_contacts() == [("a_ee", "b_ee")]
    (w,) = sim.reset_warnings
    assert "a_ee–b_ee" in w and "at the initial pose" in w and "mujoco.exclude" in w
    sim.reset(np.array([1.2, 0, 0, -1.2, 0, 0]))  # hands turned apart
    assert sim.reset_warnings == []
    raw["mujoco"]["exclude"] = [["a_ee", "b_ee"]]
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(raw))
    sim = make_simulator(load_robot(tmp_path / "d.yaml"), {"type": "mujoco"})
    sim.reset(np.zeros(6))
    assert sim.reset_warnings == []
    raw["mujoco"]["exclude"] = [["a_ee", "c_ee"]]
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(raw))
    with pytest.raises(RobotError, match="two body names") as e:
        make_simulator(load_robot(tmp_path / "d.yaml"), {"type": "mujoco"})
    assert e.value.field == "mujoco.exclude[0]" and e.value.source == str((tmp_path / "d.yaml").resolve())


def test_always_touching_and_adjacent_pairs_are_excluded(tmp_path):
    urdf = tmp_path / "duo.urdf"
    (tmp_path / "tet.stl").write_text(STL)
    urdf.write_text(dual_arm_urdf(ee_box=3.0, collision_mesh=("tet.stl", "20 20 20")))  # huge hands always touch
    mjcf = export_mujoco(urdf, tmp_path, "duo")
    ex = contact_exclusions(mjcf, ("a1", "a2", "a3", "b1", "b2", "b3"), np.full(6, -2.0), np.full(6, 2.0))
    assert ("a_ee", "b_ee") in ex  # always touching, six joints apart
    m = mujoco.MjModel.from_xml_path(str(mjcf))
    for p in ex:
        assert joints_apart(m, m.body(p[0]).id, m.body(p[1]).id) <= 2 or p == ("a_ee", "b_ee") or \
            {"a_ee", "b_ee"} & set(p)


def test_servo_gains_from_the_mass_matrix_at_home(tmp_path):
    urdf = tmp_path / "duo.urdf"
    urdf.write_text(dual_arm_urdf())
    r = add_robot("duo", str(urdf), "a_ee", "b_ee", out=tmp_path / "duo.yaml", samples=FEW).robot
    act = resolve_actuation(r, None)
    M = pin.crba(r.model, r.model.createData(), r.full_q(r.q_home))
    Mii = np.diag(M)[r.v_idx]
    np.testing.assert_allclose(act.kp, SERVO_OMEGA**2 * Mii)
    np.testing.assert_allclose(act.kv, 2 * SERVO_OMEGA * Mii)
    assert act.type == "position" and np.all(act.kp > 0)
    given = resolve_actuation(r, {"kp": 5.0})  # a spec's kp wins
    assert np.all(given.kp == 5.0)


DESCRIPTOR_CASES = {
    "mujoco model missing": ({"model": "absent.xml"}, "mujoco.model", "existing model file for MuJoCo"),
    "unknown mujoco field": ({"meshes": "x"}, "mujoco.meshes", "known fields: model, exclude, camera"),
    "exclude not pairs": ({"exclude": [["a_ee"]]}, "mujoco.exclude[0][1]", "required"),
    "camera field": ({"camera": {"zoom": 2}}, "mujoco.camera.zoom", "known fields: azimuth"),
    "camera lookat": ({"camera": {"lookat": [0, 0]}}, "mujoco.camera.lookat[2]", "required"),
}


@pytest.mark.parametrize("case", list(DESCRIPTOR_CASES))
def test_mujoco_section_errors_name_file_and_field(tmp_path, case):
    block, field, words = DESCRIPTOR_CASES[case]
    (tmp_path / "duo.urdf").write_text(dual_arm_urdf())
    raw = {"name": "duo", "model": "duo.urdf", "home": [0.0] * 6,
           "arms": [{"name": "a", "joints": ["a1", "a2", "a3"], "end_effector": "a_ee"},
                    {"name": "b", "joints": ["b1", "b2", "b3"], "end_effector": "b_ee"}], "mujoco": block}
    path = tmp_path / "d.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(RobotError) as e:
        load_robot(path)
    assert e.value.field == field and str(path.resolve()) in str(e.value) and words in str(e.value)


SPEC = """name: duo_touch
robot: {robot}
dt: 0.005
duration: 0.02
initial: home
tasks:
  - name: grasp
    primitive: relative_pose
    target: {{position: [0.0, 0.0, 0.0], quaternion: [1.0, 0.0, 0.0, 0.0], relative: true}}
    gain: 1.0
    tolerance: 1.0e-3
controllers:
  qp-sri: {{type: qp, damping: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4, priority: strict}}
simulator: {{type: kinematic}}
"""


def test_validate_and_run_name_the_bodies_in_contact_at_the_start(tmp_path):
    from typer.testing import CliRunner

    from cdtsqp.cli.main import app
    from cdtsqp.run.runner import run
    from cdtsqp.scenario.scenario import load_scenario
    from cdtsqp.sim import parse_sim_config

    urdf = tmp_path / "duo.urdf"
    urdf.write_text(dual_arm_urdf(ee_box=0.5))
    export_mujoco(urdf, tmp_path, "duo")
    raw = {"name": "duo", "model": "duo.urdf", "home": [0.0] * 6,
           "arms": [{"name": "a", "joints": ["a1", "a2", "a3"], "end_effector": "a_ee"},
                    {"name": "b", "joints": ["b1", "b2", "b3"], "end_effector": "b_ee"}],
           "mujoco": {"model": "duo.mujoco.urdf"}}
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(raw))
    spec = tmp_path / "s.yaml"
    spec.write_text(SPEC.format(robot=tmp_path / "d.yaml"))
    runner = CliRunner()
    quiet = runner.invoke(app, ["validate", str(spec)])
    assert quiet.exit_code == 0 and "warning" not in quiet.output  # kinematic: no contacts to speak of
    r = runner.invoke(app, ["validate", str(spec), "--sim", "mujoco"])
    assert r.exit_code == 0 and "simulator mujoco" in r.output
    assert "warning: 1 body pair(s) in contact at the initial pose: a_ee–b_ee" in r.output
    s = load_scenario(spec)
    s.spec.simulator = parse_sim_config({"type": "mujoco"}, "test")
    res = run(s, "qp-sri")
    assert res.log.events[0].tick == 0 and res.log.events[0].level == "warn" and "a_ee–b_ee" in res.log.events[0].text
    assert any("a_ee–b_ee" in w for w in res.summary.warnings_text)
    raw["mujoco"]["exclude"] = [["a_ee", "nobody"]]
    (tmp_path / "d.yaml").write_text(yaml.safe_dump(raw))
    bad = runner.invoke(app, ["validate", str(spec), "--sim", "mujoco"])
    assert bad.exit_code == 2 and "mujoco.exclude[0]" in bad.output and "d.yaml" in bad.output
