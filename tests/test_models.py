"""Fidelity of the shipped models: NAO against its published numbers, Panda against its DH
table, and Pinocchio against MuJoCo on random configurations (one model for controller and
simulator, docs/design.md §6)."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from cdtsqp.robot.model import load_robot, shipped_robots

PI = np.pi
CONFIGS = 250

# --- published NAO H25 V5/V6 numbers (Aldebaran "H25 - Joints", "Masses" pages) ---------------
NAO_RANGES = {  # [rad]
    "LShoulderPitch": (-2.08567, 2.08567), "LShoulderRoll": (-0.314159, 1.32645),
    "LElbowYaw": (-2.08567, 2.08567), "LElbowRoll": (-1.54462, -0.0349066),
    "LWristYaw": (-1.82387, 1.82387),
    "RShoulderPitch": (-2.08567, 2.08567), "RShoulderRoll": (-1.32645, 0.314159),
    "RElbowYaw": (-2.08567, 2.08567), "RElbowRoll": (0.0349066, 1.54462),
    "RWristYaw": (-1.82387, 1.82387),
}
NAO_VELOCITY = {"ShoulderPitch": 8.26797, "ShoulderRoll": 7.19407, "ElbowYaw": 8.26797,
                "ElbowRoll": 7.19407, "WristYaw": 24.6229}  # [rad/s]
NAO_MASSES = {"torso": 1.04956, "Shoulder": 0.09304, "Bicep": 0.15777, "Elbow": 0.06483,
              "ForeArm": 0.07761, "_wrist": 0.18533}  # [kg]
# Hand points [m] in the torso frame (from the published link offsets), left arm; the right arm is the mirror.
NAO_POSES = {
    "zero": ([0, 0, 0, 0, 0], (0.2187, 0.1130, 0.0877)),
    "A": ([1.0, 0, -PI / 2, -1.0, 0], (0.1704, 0.1007, 0.0116)),
    "B": ([1.0, 0, -PI / 2, -1.0, -PI / 2], (0.1704, 0.1130, 0.0240)),
    "C": ([0.5, 0, -PI / 2, -0.5, 0], (0.2058, 0.1007, 0.0497)),
}
MIRROR_Q = np.array([1, -1, -1, -1, -1])  # L -> R: keep Pitch, negate Roll and Yaw
HAND = np.array([0.05775, 0.0, -0.01231])  # hand point in the WristYaw frame [m]

# --- published Panda numbers (Franka Control Interface documentation) ------------------------
PANDA_DH = [(0, 0.333, 0), (0, 0, -PI / 2), (0, 0.316, PI / 2), (0.0825, 0, PI / 2),
            (-0.0825, 0.384, -PI / 2), (0, 0, PI / 2), (0.088, 0, PI / 2)]  # (a_{i-1}, d_i, α_{i-1})
PANDA_LIMITS = [(-2.8973, 2.8973), (-1.7628, 1.7628), (-2.8973, 2.8973), (-3.0718, -0.0698),
                (-2.8973, 2.8973), (-0.0175, 3.7525), (-2.8973, 2.8973)]
PANDA_VELOCITY = [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100]


def rot(axis, a):
    return pin.AngleAxis(float(a), np.asarray(axis, float)).matrix()


def se3(R=np.eye(3), p=(0, 0, 0)):
    return pin.SE3(np.asarray(R, float), np.asarray(p, float))


def rx(a):
    return se3(rot([1, 0, 0], a))


def rz(a):
    return se3(rot([0, 0, 1], a))


def tr(x, y, z):
    return se3(p=(x, y, z))


@pytest.fixture(scope="module")
def nao():
    return load_robot("nao_h25")


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda_dual")


@pytest.fixture(scope="module", params=shipped_robots())
def robot(request):
    return load_robot(request.param)


def random_thetas(robot, k, seed=0):
    return np.random.default_rng(seed).uniform(robot.q_min, robot.q_max, size=(k, robot.n))


# ------------------------------------------------------------------------------------ NAO
def nao_chain_fk(q, side):
    """Hand-point placement from the published joint table (URDF-style chain, ros-naoqi nao_description)."""
    s = 1.0 if side == "L" else -1.0
    Y, Z, X = [0, 1, 0], [0, 0, 1], [1, 0, 0]
    T = tr(0, s * 0.098, 0.100) * se3(rot(Y, q[0]))
    T = T * se3(rot(Z, q[1]))
    T = T * tr(0.105, s * 0.015, 0) * se3(rot(X, q[2]))
    T = T * se3(rot(Z, q[3]))
    T = T * tr(0.05595, 0, 0) * se3(rot(X, q[4]))
    return T * tr(*HAND)


def nao_dh_fk(q, side):
    """Hand-point placement from Kofinas' modified-DH table (kouretes NAOKinematics), in metres."""
    s = 1.0 if side == "L" else -1.0
    rows = [(0, -PI / 2, 0, q[0]), (0, PI / 2, 0, q[1] + PI / 2), (s * 0.015, PI / 2, 0.105, q[2]),
            (0, -PI / 2, 0, q[3]), (0, PI / 2, 0.05595, q[4])]
    T = tr(0, s * 0.098, 0.100)
    for a, alpha, d, th in rows:
        T = T * rx(alpha) * tr(a, 0, 0) * rz(th) * tr(0, 0, d)
    return T * rx(-PI / 2) * rz(-PI / 2) * tr(*HAND)


def wrist_hand_point(robot, theta, side):
    """World placement of the hand point with the WristYaw body's orientation."""
    m, d = robot.model, robot.data
    pin.framesForwardKinematics(m, d, robot.full_q(theta))
    return d.oMf[m.getFrameId("l_wrist" if side == "L" else "r_wrist")] * tr(*HAND)


def test_nao_joint_ranges_and_velocities_are_the_published_ones(nao):
    assert nao.joint_names == tuple(NAO_RANGES)
    np.testing.assert_array_equal(nao.q_min, [lo for lo, _ in NAO_RANGES.values()])
    np.testing.assert_array_equal(nao.q_max, [hi for _, hi in NAO_RANGES.values()])
    np.testing.assert_array_equal(nao.v_max, [NAO_VELOCITY[j[1:]] for j in nao.joint_names])
    # the right arm's Roll ranges are the mirror of the left's, not a copy
    for j in ("ShoulderRoll", "ElbowRoll"):
        assert NAO_RANGES["R" + j] == tuple(-x for x in reversed(NAO_RANGES["L" + j]))


@pytest.mark.parametrize("pose", list(NAO_POSES))
def test_nao_hand_points_match_the_published_table(nao, pose):
    q_left, (x, y, z) = NAO_POSES[pose]
    theta = np.r_[q_left, MIRROR_Q * np.asarray(q_left, float)].astype(float)
    left, right = nao.ee_placements(theta)
    np.testing.assert_allclose(left.translation, [x, y, z], atol=1e-4)  # 4-digit table: 0.1 mm
    np.testing.assert_allclose(right.translation, [x, -y, z], atol=1e-4)
    for side, placed in (("L", left), ("R", right)):  # and our own FK, to the last digit
        q = theta[:5] if side == "L" else theta[5:]
        np.testing.assert_allclose(placed.translation, nao_chain_fk(q, side).translation, atol=1e-12)


def test_nao_model_equals_the_joint_table_and_the_dh_table_on_random_configurations(nao):
    for theta in random_thetas(nao, CONFIGS):
        for side, q in (("L", theta[:5]), ("R", theta[5:])):
            got = wrist_hand_point(nao, theta, side)
            for ref in (nao_chain_fk(q, side), nao_dh_fk(q, side)):
                np.testing.assert_allclose(got.translation, ref.translation, atol=1e-12)
                np.testing.assert_allclose(got.rotation, ref.rotation, atol=1e-12)


def test_nao_masses_are_the_published_ones_and_the_right_arm_mirrors_the_left(nao):
    mj = nao.mujoco_model()
    masses = {mj.body(b).name: mj.body_mass[b] for b in range(1, mj.nbody)}
    assert len(masses) == 11
    for name, m in masses.items():
        key = "torso" if name == "torso" else next(k for k in NAO_MASSES if name.endswith(k))
        assert m == pytest.approx(NAO_MASSES[key], abs=1e-12), name
    arm = sum(m for n, m in masses.items() if n != "torso")
    assert arm / 2 == pytest.approx(0.57858, abs=1e-9)  # whole-arm mass, published masses table
    model = nao.model
    M = np.diag([1.0, -1.0, 1.0])
    for jl, jr in zip(nao.arm_joints[0], nao.arm_joints[1]):
        il, ir = model.inertias[model.getJointId(jl)], model.inertias[model.getJointId(jr)]
        assert ir.mass == il.mass
        np.testing.assert_allclose(ir.lever, M @ il.lever, atol=1e-15)
        np.testing.assert_allclose(ir.inertia, M @ il.inertia @ M, atol=1e-15)


def test_nao_home_is_pose_a_and_inside_the_limits(nao):
    np.testing.assert_allclose(nao.q_home, [1.0, 0, -PI / 2, -1.0, 0, 1.0, 0, PI / 2, 1.0, 0], atol=1e-15)
    assert np.all(nao.q_home > nao.q_min) and np.all(nao.q_home < nao.q_max)


# ---------------------------------------------------------------------------------- Panda
def panda_dh_flange(q, base):
    T = base
    for (a, d, alpha), th in zip(PANDA_DH, q):
        T = T * rx(alpha) * tr(a, 0, 0) * rz(th) * tr(0, 0, d)
    return T * tr(0, 0, 0.107)


def test_panda_flange_equals_the_dh_product_on_random_configurations(panda):
    bases = (tr(0, -0.3, 0) * rz(PI / 2), tr(0, 0.3, 0) * rz(-PI / 2))
    m, d = panda.model, panda.data
    flanges = [m.getFrameId(f"arm{k}_flange") for k in (1, 2)]
    for theta in random_thetas(panda, CONFIGS, seed=1):
        pin.framesForwardKinematics(m, d, panda.full_q(theta))
        for k in range(2):
            ref = panda_dh_flange(theta[7 * k: 7 * k + 7], bases[k])
            np.testing.assert_allclose(d.oMf[flanges[k]].homogeneous, ref.homogeneous, atol=1e-9)
        # the tool site sits on the flange point
        for k in range(2):
            np.testing.assert_allclose(d.oMf[panda.ee_frame_ids[k]].translation,
                                       d.oMf[flanges[k]].translation, atol=1e-15)


def test_panda_limits_are_the_published_ones(panda):
    np.testing.assert_array_equal(panda.q_min, [lo for lo, _ in PANDA_LIMITS] * 2)
    np.testing.assert_array_equal(panda.q_max, [hi for _, hi in PANDA_LIMITS] * 2)
    np.testing.assert_array_equal(panda.v_max, PANDA_VELOCITY * 2)


def test_panda_home_faces_the_tools_about_0p3_m_apart_away_from_limits_and_singularities(panda):
    theta = panda.q_home
    assert np.min(np.minimum(theta - panda.q_min, panda.q_max - theta)) > 0.5  # [rad]
    m, d = panda.model, panda.data
    q = panda.full_q(theta)
    pin.computeJointJacobians(m, d, q)
    pin.updateFramePlacements(m, d)
    f1, f2 = (d.oMf[m.getFrameId(f"arm{k}_flange")] for k in (1, 2))
    gap = f2.translation - f1.translation
    assert 0.25 < np.linalg.norm(gap) < 0.35
    z1, z2 = f1.rotation[:, 2], f2.rotation[:, 2]
    assert z1 @ gap / np.linalg.norm(gap) > 0.99 and z2 @ gap / np.linalg.norm(gap) < -0.99  # facing
    mid = (f1.translation + f2.translation) / 2
    assert mid[0] > 0.3 and abs(mid[1]) < 1e-9 and 0.2 < mid[2] < 0.6  # in front, between, at table height
    for k, fid in enumerate(panda.ee_frame_ids):
        J = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:, panda.v_idx[7 * k: 7 * k + 7]]
        assert np.linalg.svd(J, compute_uv=False)[-1] > 0.1


# ------------------------------------------------------------------------- every robot
HAND_CRAFTED = ("nao_h25", "panda_dual")  # MJCF models written here; the others are URDFs set up by robots add


@pytest.fixture(scope="module", params=HAND_CRAFTED)
def mjcf_robot(request):
    return load_robot(request.param)


def test_tool_frames_have_the_same_orientation_at_home(mjcf_robot):
    robot = mjcf_robot
    x1, x2 = robot.ee_placements(robot.q_home)
    angle = np.linalg.norm(pin.log3(x2.rotation.T @ x1.rotation))
    assert angle < 1e-6
    assert np.linalg.norm(pin.log3(x1.rotation)) < 1e-6  # = the world (torso) orientation


def test_urdf_robots_home_follows_the_robots_add_rule(robot):
    from cdtsqp.robot.authoring import MAX_RELATIVE_ANGLE

    if robot.name in HAND_CRAFTED:
        pytest.skip("hand-crafted home (test above)")
    x1, x2 = robot.ee_placements(robot.q_home)
    assert np.linalg.norm(pin.log3(x2.rotation.T @ x1.rotation)) <= MAX_RELATIVE_ANGLE
    span = robot.q_max - robot.q_min
    assert np.all(robot.q_home >= robot.q_min + 0.2 * span) and np.all(robot.q_home <= robot.q_max - 0.2 * span)
    assert robot.sim_model_path != robot.model_path and robot.sim_model_path.suffix == ".urdf"


def _ee_pose(mj, md, name):
    """World position and rotation of an end-effector: an MJCF site, or a body (URDF links)."""
    if mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_SITE, name) >= 0:
        s = mj.site(name).id
        return md.site_xpos[s], md.site_xmat[s].reshape(3, 3)
    b = mj.body(name).id
    return md.xpos[b], md.xmat[b].reshape(3, 3)


def test_pinocchio_and_mujoco_agree_on_both_end_effectors(robot):
    mj = robot.mujoco_model()
    md = mujoco.MjData(mj)
    names = [mj.joint(i).name for i in range(mj.njnt)]
    qadr, dadr = robot.mujoco_indices(mj)
    if robot.name in HAND_CRAFTED:  # one MJCF for both
        assert tuple(names) == tuple(robot.model.names)[1:]  # same joints, same order
        np.testing.assert_array_equal(qadr, robot.q_idx)
        np.testing.assert_array_equal(dadr, robot.v_idx)
    else:  # MuJoCo's copy of the URDF orders its bodies its own way; continuous joints have nq = 1 there
        assert sorted(names) == sorted(tuple(robot.model.names)[1:])
    worst_p = worst_R = 0.0
    for theta in random_thetas(robot, CONFIGS, seed=2):
        if robot.name in HAND_CRAFTED:
            md.qpos[:] = robot.full_q(theta)
        else:
            md.qpos[:] = 0.0
            md.qpos[qadr] = theta
        mujoco.mj_kinematics(mj, md)
        for name, placed in zip(robot.ee_frames, robot.ee_placements(theta)):
            p, R = _ee_pose(mj, md, name)
            worst_p = max(worst_p, np.abs(p - placed.translation).max())
            worst_R = max(worst_R, np.abs(R - placed.rotation).max())
    assert worst_p < 1e-9 and worst_R < 1e-9


def test_pinocchio_and_mujoco_agree_on_the_mass_matrix(robot):
    """Explicit inertials are read identically (neither derives mass from geoms)."""
    mj = robot.mujoco_model()
    md = mujoco.MjData(mj)
    M = np.zeros((mj.nv, mj.nv))
    qadr, dadr = robot.mujoco_indices(mj)
    for theta in random_thetas(robot, 20, seed=5):
        q = robot.full_q(theta)
        if robot.name in HAND_CRAFTED:
            md.qpos[:] = q
        else:  # compare over Θ (the other joints at 0 in both)
            md.qpos[:] = 0.0
            md.qpos[qadr] = theta
        mujoco.mj_forward(mj, md)
        mujoco.mj_fullM(mj, md, M)
        Mp = pin.crba(robot.model, robot.data, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        if robot.name in HAND_CRAFTED:
            np.testing.assert_allclose(Mp, M, atol=1e-9)
        else:
            np.testing.assert_allclose(Mp[np.ix_(robot.v_idx, robot.v_idx)], M[np.ix_(dadr, dadr)], atol=1e-9)
    assert sum(robot.model.inertias[j].mass for j in range(1, robot.model.njoints)) > 0.5


def test_home_pose_has_no_contacts(robot):
    """No contacts at home but those the descriptor switches off (mujoco.exclude)."""
    mj = robot.mujoco_model()
    md = mujoco.MjData(mj)
    qadr, _ = robot.mujoco_indices(mj)
    md.qpos[:] = 0.0 if robot.name not in HAND_CRAFTED else robot.full_q(robot.q_home)
    md.qpos[qadr] = robot.q_home
    mujoco.mj_forward(mj, md)
    off = {tuple(sorted(p)) for p in robot.contact_exclude}
    kept = [c for c in md.contact[: md.ncon]
            if tuple(sorted((mj.body(mj.geom_bodyid[c.geom1]).name, mj.body(mj.geom_bodyid[c.geom2]).name))) not in off]
    assert len(kept) == 0, [(mj.geom(c.geom1).name, mj.geom(c.geom2).name) for c in kept]
