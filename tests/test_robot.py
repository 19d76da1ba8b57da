"""The robot loader: descriptor fields, Θ bookkeeping, base placement, and every error path."""

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import yaml

from cdtsqp.errors import InputError, RobotError
from cdtsqp.robot.model import ROBOTS_DIR, load_robot, shipped_robots

NAO_XML = ROBOTS_DIR / "nao_h25.xml"


def nao_descriptor() -> dict:
    raw = yaml.safe_load((ROBOTS_DIR / "nao_h25.yaml").read_text())
    raw["model"] = str(NAO_XML)
    return raw


def write(tmp_path: Path, raw, name="robot.yaml") -> Path:
    path = tmp_path / name
    path.write_text(raw if isinstance(raw, str) else yaml.safe_dump(raw, sort_keys=False))
    return path


def random_base(rng) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-1, 1, 3))


# ------------------------------------------------------------------------------ loading
def test_shipped_robots_load_by_name_and_by_path():
    assert {"nao_h25", "panda_dual"} <= set(shipped_robots())
    for name in ("nao_h25", "panda_dual"):
        r = load_robot(name)
        same = load_robot(ROBOTS_DIR / f"{name}.yaml")
        assert r.name == same.name == name and r.description
        assert r.model_path == ROBOTS_DIR / f"{name}.xml" and r.model_path.is_file()
        assert r.joint_names == r.arm_joints[0] + r.arm_joints[1]
        assert (r.n1, r.n2, r.n) == (len(r.arm_joints[0]), len(r.arm_joints[1]), r.model.nq)
        for a in (r.q_idx, r.v_idx, r.q_min, r.q_max, r.v_max, r.q_home):
            assert a.shape == (r.n,) and not a.flags.writeable
        for k, fid in enumerate(r.ee_frame_ids):
            assert r.model.frames[fid].name == r.ee_frames[k]
        assert np.all(r.q_min < r.q_max) and np.all(r.v_max > 0)
        assert r.base.isIdentity() and r.base_dq is None
        assert r.actuation is not None and r.actuation.kp.shape == (r.n,)
        assert np.all(r.actuation.forcerange[:, 0] < 0) and np.all(r.actuation.forcerange[:, 1] > 0)


def test_theta_maps_into_the_pinocchio_configuration():
    r = load_robot("panda_dual")
    theta = np.arange(r.n, dtype=float) / 10
    q = r.full_q(theta)
    np.testing.assert_array_equal(q[r.q_idx], theta)
    for i, jn in enumerate(r.joint_names):
        assert q[r.model.idx_qs[r.model.getJointId(jn)]] == theta[i]


def test_check_theta_accepts_n_finite_values_and_names_the_source_otherwise():
    r = load_robot("nao_h25")
    out = r.check_theta([0.1] * r.n)
    assert out.dtype == np.float64 and out.shape == (r.n,)
    for bad in ([0.0] * (r.n - 1), [[0.0] * r.n], [np.nan] + [0.0] * (r.n - 1), "abc", None):
        with pytest.raises(InputError) as e:
            r.check_theta(bad, source="--q")
        msg = str(e.value)
        assert msg.startswith("--q") and f"{r.n} finite joint angles" in msg and "LShoulderPitch" in msg


def test_with_base_moves_both_end_effectors_rigidly():
    rng = np.random.default_rng(0)
    for name in ("nao_h25", "panda_dual"):
        r = load_robot(name)
        for theta in rng.uniform(r.q_min, r.q_max, size=(10, r.n)):
            base = random_base(rng)
            moved = r.with_base(base)
            assert moved.data is not r.data and moved.base_dq is not None
            a1, a2 = r.ee_placements(theta)
            b1, b2 = moved.ee_placements(theta)
            np.testing.assert_allclose(b1.homogeneous, (base * a1).homogeneous, atol=1e-12)
            np.testing.assert_allclose(b2.homogeneous, (base * a2).homogeneous, atol=1e-12)
            np.testing.assert_allclose((b1.inverse() * b2).homogeneous, (a1.inverse() * a2).homogeneous, atol=1e-12)
        assert r.base.isIdentity()  # the original is untouched


def test_mujoco_model_is_placed_at_the_base_like_pinocchio():
    rng = np.random.default_rng(1)
    r = load_robot("nao_h25").with_base(random_base(rng))
    mj = r.mujoco_model()
    md = mujoco.MjData(mj)
    for theta in rng.uniform(r.q_min, r.q_max, size=(20, r.n)):
        md.qpos[:] = r.full_q(theta)
        mujoco.mj_kinematics(mj, md)
        for name, placed in zip(r.ee_frames, r.ee_placements(theta)):
            np.testing.assert_allclose(md.site(name).xpos, placed.translation, atol=1e-12)
            np.testing.assert_allclose(md.site(name).xmat.reshape(3, 3), placed.rotation, atol=1e-12)


def test_descriptor_base_limits_home_list_and_global_actuation(tmp_path):
    raw = nao_descriptor()
    raw["base"] = {"position": [0.1, 0.2, 0.3], "rpy": [0.0, 0.0, np.pi / 2]}
    raw["limits"]["position"] = {"LElbowYaw": [-1.0, 1.0]}
    raw["home"] = [float(v) for v in load_robot("nao_h25").q_home]
    raw["home"][2] = -0.5
    raw["actuation"] = {"type": "velocity", "kv": 2.0, "forcerange": [-1.0, 1.5]}
    r = load_robot(write(tmp_path, raw))
    np.testing.assert_allclose(r.base.translation, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(r.base.rotation, pin.rpy.rpyToMatrix(0, 0, np.pi / 2))
    assert (r.q_min[2], r.q_max[2]) == (-1.0, 1.0) and r.q_home[2] == -0.5
    np.testing.assert_array_equal(r.actuation.kv, [2.0] * r.n)
    np.testing.assert_array_equal(r.actuation.kp, [0.0] * r.n)
    np.testing.assert_array_equal(r.actuation.forcerange, [[-1.0, 1.5]] * r.n)
    assert r.actuation.type == "velocity"


def test_joints_outside_the_arms_stay_at_neutral(tmp_path):
    raw = nao_descriptor()
    for arm in raw["arms"]:
        arm["joints"] = arm["joints"][:4]  # leave the wrists out of Θ
    raw["home"] = {k: v for k, v in raw["home"].items() if "Wrist" not in k}
    raw["actuation"] = None
    r = load_robot(write(tmp_path, raw))
    assert r.n == 8 and r.model.nq == 10
    np.testing.assert_array_equal(r.q_idx, [0, 1, 2, 3, 5, 6, 7, 8])
    q = r.full_q(np.ones(8))
    assert q[4] == q[9] == 0.0 and r.q_neutral.shape == (10,)


URDF = """<?xml version="1.0"?>
<robot name="two_planar">
  <link name="root"/>
  {arms}
</robot>
"""
URDF_ARM = """
  <joint name="{s}1" type="revolute"><parent link="{parent}"/><child link="{s}_l1"/>
    <origin xyz="0 {y} 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="{v}" effort="5"/></joint>
  <link name="{s}_l1"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="{s}2" type="revolute"><parent link="{s}_l1"/><child link="{s}_l2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" velocity="{v}" effort="5"/></joint>
  <link name="{s}_l2"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="{s}_tip" type="fixed"><parent link="{s}_l2"/><child link="{s}_ee"/><origin xyz="0.2 0 0"/></joint>
  <link name="{s}_ee"/>
"""


def test_urdf_models_load_with_their_own_velocity_limits(tmp_path):
    # arm b hangs on a waist joint that is not part of Θ
    waist = """
  <joint name="waist" type="revolute"><parent link="root"/><child link="torso"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="5"/></joint>
  <link name="torso"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>"""
    arms = waist + URDF_ARM.format(s="a", parent="torso", y=0.2, v=3.0) + URDF_ARM.format(s="b", parent="torso", y=-0.2, v=4.0)
    (tmp_path / "two.urdf").write_text(URDF.format(arms=arms))
    raw = {"name": "two", "model": "two.urdf", "home": [0.1, 0.2, 0.3, 0.4],
           "arms": [{"name": "a", "joints": ["a1", "a2"], "end_effector": "a_ee"},
                    {"name": "b", "joints": ["b1", "b2"], "end_effector": "b_ee"}],
           "limits": {"velocity": {"b2": 0.5}}}
    r = load_robot(write(tmp_path, raw))
    np.testing.assert_array_equal(r.v_max, [3.0, 3.0, 4.0, 0.5])
    np.testing.assert_array_equal(r.q_min, [-2] * 4)
    assert r.model.nq == 5 and list(r.q_idx) == [1, 2, 3, 4]
    x1, _ = r.ee_placements(np.zeros(4))
    np.testing.assert_allclose(x1.translation, [0.5, 0.2, 0.0], atol=1e-12)


# ------------------------------------------------------------------------------ errors
MULTI_ROOT_MJCF = """<mujoco><compiler angle="radian"/><worldbody>
  <body name="a"><joint name="a1" axis="0 0 1" range="-1 1"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
    <site name="a_ee" pos="0.1 0 0"/></body>
  <body name="b"><joint name="b1" axis="0 0 1" range="-1 1"/><inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>
    <site name="b_ee" pos="0.1 0 0"/></body>
</worldbody></mujoco>"""


def _drop(raw, key):
    raw.pop(key)
    return raw


def _set(path, value):
    def edit(raw):
        node = raw
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
        return raw
    return edit


def _model_file(text, name):
    def edit(raw, tmp_path):
        (tmp_path / name).write_text(text)
        raw["model"] = name
        return raw
    return edit


CASES = {
    "missing field": (lambda r: _drop(r, "arms"), "arms", "required"),
    "malformed field": (_set(["arms", 1, "joints"], "RShoulderPitch"), "arms[1].joints", "list"),
    "three arms": (lambda r: {**r, "arms": r["arms"] + [r["arms"][0]]}, "arms", "exactly two arms"),
    "unknown top-level field": (_set(["colour"], "red"), "colour", "known fields"),
    "unknown joint": (_set(["arms", 1, "joints", 3], "RElbowRol"), "arms[1].joints[3]", "RElbowRoll"),
    "joint in both arms": (_set(["arms", 1, "joints", 0], "LShoulderPitch"), "arms[1].joints[0]", "one arm only"),
    "unknown frame": (_set(["arms", 0, "end_effector"], "l_hnd"), "arms[0].end_effector", "l_hand"),
    "frame of the other arm": (_set(["arms", 0, "end_effector"], "r_hand"), "arms[0].end_effector", "moved by"),
    "model missing": (_set(["model"], "no_such.xml"), "model", "existing model file"),
    "model of unknown type": (_set(["model"], "robot.sdf"), "model", "MJCF (.xml) or URDF"),
    "home too short": (_set(["home"], [0.0] * 9), "home", "10 values"),
    "home missing a joint": (lambda r: {**r, "home": {k: v for k, v in r["home"].items() if k != "RWristYaw"}},
                             "home", "RWristYaw"),
    "home outside limits": (_set(["home", "LElbowRoll"], 0.5), "home.LElbowRoll", "inside the limits"),
    "home not a number": (_set(["home", "LElbowRoll"], "bent"), "home.LElbowRoll", "number"),
    "velocity limit missing": (lambda r: {**r, "limits": {"velocity": {k: v for k, v in r["limits"]["velocity"].items()
                                                                         if k != "LWristYaw"}}},
                               "limits.velocity.LWristYaw", "velocity limit"),
    "negative velocity limit": (_set(["limits", "velocity", "LWristYaw"], -1.0), "limits.velocity.LWristYaw", "greater than 0"),
    "velocity limit of an unknown joint": (_set(["limits", "velocity", "HeadYaw"], 1.0), "limits.velocity.HeadYaw",
                                           "a joint of nao_h25.xml (LShoulderPitch"),
    "position override reversed": (_set(["limits", "position"], {"LElbowYaw": [1.0, -1.0]}), "limits.position.LElbowYaw", "lo < hi"),
    "actuation without kp": (_set(["actuation"], {"type": "position", "kv": 1.0}), "actuation", "kp"),
    "actuation missing a joint": (_set(["actuation"], {"type": "position", "kp": {"LShoulderPitch": 1.0}}),
                                  "actuation.kp", "every arm joint"),
    "short base position": (_set(["base"], {"position": [0, 0]}), "base.position[2]", "required"),
    "unknown base field": (_set(["base"], {"xyz": [0, 0, 0]}), "base.xyz", "known fields: position, rpy"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_bad_descriptors_raise_robot_errors_naming_file_and_field(tmp_path, case):
    edit, field, words = CASES[case]
    path = write(tmp_path, edit(nao_descriptor()))
    with pytest.raises(RobotError) as e:
        load_robot(path)
    err, msg = e.value, str(e.value)
    assert err.source == str(path.resolve()) and str(path.resolve()) in msg
    assert err.field == field and f"'{field}'" in msg
    assert words in msg


MODEL_CASES = {
    "MJCF that does not parse": ("<mujoco><worldbody><body></mujoco>", "broken.xml", "parses"),
    "URDF that does not parse": ("<robot name='x'><joint name='j' type='revolute'/></robot>", "broken.urdf", "parses"),
    "MJCF with two top-level bodies": (MULTI_ROOT_MJCF, "two_roots.xml", "ONE top-level body"),
}


@pytest.mark.parametrize("case", list(MODEL_CASES))
def test_bad_model_files_raise_robot_errors_naming_the_model(tmp_path, case):
    text, name, words = MODEL_CASES[case]
    (tmp_path / name).write_text(text)
    raw = nao_descriptor()
    raw["model"] = name
    path = write(tmp_path, raw)
    with pytest.raises(RobotError) as e:
        load_robot(path)
    msg = str(e.value)
    assert e.value.field == "model" and str(path.resolve()) in msg and name in msg and words in msg


def test_unreadable_descriptors_and_unknown_names(tmp_path):
    with pytest.raises(RobotError, match="shipped robot .*nao_h25"):
        load_robot("nao_h26")
    with pytest.raises(RobotError, match="existing descriptor"):
        load_robot(tmp_path / "absent.yaml")
    with pytest.raises(RobotError, match="valid YAML"):
        load_robot(write(tmp_path, "name: [unclosed\n"))
    with pytest.raises(RobotError, match="YAML mapping"):
        load_robot(write(tmp_path, "- just\n- a list\n"))
