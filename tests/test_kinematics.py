"""The fast per-tick path (kinematics, CDTS, task terms) against the plain formulas of docs/design.md.

The fast path builds its operators from lookup tables and multiplies quaternions as floats; here
every output is recomputed the slow, readable way (numpy operators, an explicit matrix inverse)
and must agree to 1e-12, on the shipped robots and on robots whose Θ is a slice or a scattered
subset of Pinocchio's q, or whose root is placed away from the world origin.
"""

import copy

import numpy as np
import pinocchio as pin
import pytest
import yaml

from cdtsqp import dq
from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.cdts.space import CdtsTracker, cdts
from cdtsqp.robot.kinematics import arm_poses, plan, pose_jacobian
from cdtsqp.robot.model import ROBOTS_DIR, load_robot
from cdtsqp.tasks.primitive import PrimitiveTask

TOL = 1e-12
CONFIGS = 100


def _nao_variant(tmp_path, name, drop):
    """NAO with some joints left out of Θ (they stay at q_neutral)."""
    raw = yaml.safe_load((ROBOTS_DIR / "nao_h25.yaml").read_text())
    raw["model"] = str(ROBOTS_DIR / "nao_h25.xml")
    for arm in raw["arms"]:
        arm["joints"] = [j for j in arm["joints"] if j not in drop]
    raw["home"] = {k: v for k, v in raw["home"].items() if k not in drop}
    raw["actuation"] = None
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return load_robot(path)


@pytest.fixture(scope="module", params=["nao_h25", "panda_dual", "nao_moved", "nao_slice", "nao_scattered"])
def robot(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("robots")
    if request.param == "nao_moved":
        base = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.5, 2.0), np.array([0.1, -0.4, 0.7]))
        return load_robot("nao_h25").with_base(base)
    if request.param == "nao_slice":  # Θ = q[1:10]
        r = _nao_variant(tmp, "nao_slice", {"LShoulderPitch"})
        assert list(r.q_idx) == list(range(1, 10))
        return r
    if request.param == "nao_scattered":  # Θ = q[[0..3, 5..8]]
        r = _nao_variant(tmp, "nao_scattered", {"LWristYaw", "RWristYaw"})
        assert list(r.q_idx) == [0, 1, 2, 3, 5, 6, 7, 8]
        return r
    return load_robot(request.param)


def reference_arm_poses(robot, theta):
    """Poses and Jacobians from the formulas of docs/design.md §2, with numpy operators."""
    q = robot.q_neutral.copy()
    q[robot.q_idx] = theta
    model, data = robot.model, robot.data
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    out = []
    for fid in robot.ee_frame_ids:
        xyzquat = pin.SE3ToXYZQUAT(data.oMf[fid])  # the fast path keeps Pinocchio's sign of r
        r, p = np.array([xyzquat[6], *xyzquat[3:6]]), xyzquat[:3]
        x = dq.from_rt(r, p)
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:, robot.v_idx]
        Jw, Jv = np.vstack([np.zeros(J6.shape[1]), J6[3:]]), np.vstack([np.zeros(J6.shape[1]), J6[:3]])
        J_P = 0.5 * dq.hminus4(r) @ Jw
        J_D = 0.5 * (dq.hminus4(r) @ Jv + dq.hplus4(np.concatenate([[0.0], p])) @ J_P)
        J = np.vstack([J_P, J_D])
        if robot.base_dq is not None:
            x, J = dq.mul(robot.base_dq, x), dq.hplus8(robot.base_dq) @ J
        out.append((x, J))
    (x1, J1), (x2, J2) = out
    return x1, x2, J1, J2


def reference_cdts(x1, x2, J1, J2):
    """x_r, J_r (eq. 5) and the exact x_a, J_a, with an explicit inverse for J_s."""
    x_r = dq.mul(dq.conj(x2), x1)
    J_r = dq.hplus8(dq.conj(x2)) @ J1 + dq.hminus8(x1) @ dq.C8 @ J2
    if x_r[0] < 0:
        x_r, J_r = -x_r, -J_r

    def translation_jacobian(x, J):
        return 2.0 * (dq.hminus4(dq.qconj(x[:4])) @ J[4:] + dq.hplus4(x[4:]) @ dq.C4 @ J[:4])

    s = dq.sqrt_rotation(x_r[:4])
    p_r, J_pr = dq.translation_quat(x_r), translation_jacobian(x_r, J_r)
    J_s = np.linalg.inv(dq.hplus4(s) + dq.hminus4(s)) @ J_r[:4]  # s ṡ + ṡ s = ṙ
    x_h = np.concatenate([s, 0.25 * dq.qmul(p_r, s)])
    J_h = np.vstack([J_s, 0.25 * (dq.hminus4(s) @ J_pr + dq.hplus4(p_r) @ J_s)])
    x_a = dq.mul(x2, x_h)
    J_a = dq.hplus8(x2) @ J_h + dq.hminus8(x_h) @ J2
    return {"x_r": x_r, "J_r": J_r, "x_r_half": x_h, "J_r_half": J_h, "x_a": x_a, "J_a": J_a,
            "relative_translation": p_r, "relative_translation_jacobian": J_pr,
            "absolute_translation": dq.translation_quat(x_a),
            "absolute_translation_jacobian": translation_jacobian(x_a, J_a)}


def test_arm_poses_and_cdts_match_the_plain_formulas(robot):
    rng = np.random.default_rng(11)
    for theta in rng.uniform(robot.q_min, robot.q_max, size=(CONFIGS, robot.n)):
        ref = reference_arm_poses(robot, theta)
        a = arm_poses(robot, theta)
        for got, want in zip(a, ref):
            np.testing.assert_allclose(got, want, rtol=0, atol=TOL)
        c = cdts(a)
        for name, want in reference_cdts(*ref).items():
            np.testing.assert_allclose(getattr(c, name), want, rtol=0, atol=TOL, err_msg=name)


def test_pose_jacobian_is_the_fast_jacobian(robot):
    theta = robot.q_home
    a = arm_poses(robot, theta)
    if robot.base_dq is None:
        J6 = pin.getFrameJacobian(robot.model, robot.data, robot.ee_frame_ids[0], pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(pose_jacobian(a.x1, J6[:, robot.v_idx]), a.J1, rtol=0, atol=TOL)


def test_task_terms_match_the_plain_formulas(robot):
    rng = np.random.default_rng(12)
    target_c = cdts(arm_poses(robot, rng.uniform(robot.q_min, robot.q_max)))
    for _ in range(20):
        theta = rng.uniform(robot.q_min, robot.q_max)
        c = cdts(arm_poses(robot, theta))
        for name, P in PRIMITIVES.items():
            p = P()
            flip = p.kind in ("pose", "orientation") and rng.random() < 0.5  # −h_des: the same attitude
            target = -p.value(target_c) if flip else p.value(target_c)
            t = PrimitiveTask(name, p, target, gain=1.0).terms(c, theta)
            h, J = p.value(c), p.jacobian(c)
            if p.kind in ("pose", "orientation"):
                he = dq.mul(dq.conj(h), target) if p.kind == "pose" else dq.qmul(dq.qconj(h), target)
                sign = 1.0 if he[0] >= 0 else -1.0
                e = -sign * he
                e[0] += 1.0
                C, Hm = (dq.C8, dq.hminus8) if p.kind == "pose" else (dq.C4, dq.hminus4)
                N = sign * Hm(target) @ C @ J
            elif p.kind == "distance":
                pr = c.relative_translation
                e, N = target - [pr @ pr], 2.0 * pr[None, :] @ c.relative_translation_jacobian
            else:
                e, N = target - h, J
            np.testing.assert_allclose(t.e, e, rtol=0, atol=TOL, err_msg=name)
            np.testing.assert_allclose(t.N, N, rtol=0, atol=TOL, err_msg=name)


def test_each_tick_returns_fresh_arrays():
    """Nothing a tick returns is a buffer the next tick overwrites."""
    robot = load_robot("nao_h25")
    tracker = CdtsTracker()
    rng = np.random.default_rng(13)
    c0 = tracker.update(arm_poses(robot, robot.q_home))
    keep = {k: np.array(getattr(c0, k)) for k in ("x1", "x2", "J1", "J2", "x_r", "J_r", "x_a", "J_a")}
    for _ in range(5):
        c = tracker.update(arm_poses(robot, rng.uniform(robot.q_min, robot.q_max)))
        c.J_a, c.absolute_translation_jacobian
    for k, v in keep.items():
        np.testing.assert_array_equal(getattr(c0, k), v, err_msg=k)


def test_plan_is_per_robot_and_survives_copies():
    robot = load_robot("nao_h25")
    theta = robot.q_home
    a = arm_poses(robot, theta)
    moved = robot.with_base(pin.SE3(np.eye(3), np.array([0.0, 0.0, 1.0])))
    assert plan(moved) is not plan(robot) and plan(robot) is plan(robot)
    np.testing.assert_allclose(dq.translation(arm_poses(moved, theta).x1), dq.translation(a.x1) + [0, 0, 1], atol=TOL)
    for clone in (copy.copy(robot), copy.deepcopy(robot)):
        b = arm_poses(clone, robot.q_max)
        assert plan(clone).data is clone.data
        np.testing.assert_array_equal(b.J1, arm_poses(robot, robot.q_max).J1)


def test_operator_tables_reproduce_their_definitions():
    rng = np.random.default_rng(14)
    for _ in range(50):
        x = rng.normal(size=8)
        np.testing.assert_array_equal(dq.hplus8(x)[4:, :4], dq.hplus4(x[4:]))
        np.testing.assert_array_equal(dq.hminus8(x)[:4, 4:], np.zeros((4, 4)))
        w, a, b, c = x[:4]
        np.testing.assert_array_equal(dq.hplus4(x[:4]), [[w, -a, -b, -c], [a, w, -c, b], [b, c, w, -a], [c, -b, a, w]])
        np.testing.assert_array_equal(dq.hminus4(x[:4]), [[w, -a, -b, -c], [a, w, c, -b], [b, -c, w, a], [c, b, -a, w]])
    with pytest.raises(ValueError):
        dq.linear_table(lambda v: np.array([[v[0] + v[1]]]), 2)  # an entry mixing two coefficients
    np.testing.assert_array_equal(dq.hplus8(np.full(8, np.inf))[:4, 4:], 0.0)  # structural zeros stay 0
