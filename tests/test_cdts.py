"""CDTS kinematics against central finite differences on every shipped robot (docs/design.md §3)."""

import numpy as np
import pinocchio as pin
import pytest

from cdtsqp import dq
from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.cdts.space import CdtsTracker, cdts
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import load_robot, shipped_robots

CONFIGS = 200
H = 1e-6  # central-difference step [rad]


def random_configs(robot, k, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.q_min, robot.q_max, size=(k, robot.n))


def central_difference(f, theta):
    cols = []
    for j in range(theta.size):
        tp, tm = theta.copy(), theta.copy()
        tp[j] += H
        tm[j] -= H
        cols.append((f(tp) - f(tm)) / (2 * H))
    return np.array(cols).T


@pytest.fixture(scope="module", params=shipped_robots())
def robot(request):
    return load_robot(request.param)


def quantities(robot, theta, x_r_ref=None):
    """Every quantity with a Jacobian, as name -> (value, Jacobian)."""
    a = arm_poses(robot, theta)
    c = cdts(a, x_r_ref)
    out = {"x1": (a.x1, a.J1), "x2": (a.x2, a.J2)}
    for name, P in PRIMITIVES.items():
        p = P()
        out[name] = (p.value(c), p.jacobian(c))
    return out, c


def test_every_jacobian_matches_central_differences(robot):
    worst = {}
    for theta in random_configs(robot, CONFIGS):
        q0, c = quantities(robot, theta)
        for name, (_, J) in q0.items():
            fd = central_difference(lambda t: quantities(robot, t, c.x_r)[0][name][0], theta)
            worst[name] = max(worst.get(name, 0.0), float(np.abs(J - fd).max()))
    assert set(worst) == {"x1", "x2", *PRIMITIVES}
    bad = {k: v for k, v in worst.items() if v > 1e-6}
    assert not bad, f"Jacobians off central differences (max abs error): {bad}"


def paper_absolute_jacobian(c):
    """Eq. (6) as printed (and as DQ Robotics implements it): J_{x_r/2} with ṡ = ½ ṙ s*."""
    s = c.x_r_half[:4]
    p_r = c.relative_translation
    J_P = c.J_r[:4]
    J_s = 0.5 * dq.hminus4(dq.qconj(s)) @ J_P  # ṡ = ½ ṙ s*  (exact only if ṙ commutes with s)
    J_h = np.vstack([J_s, 0.25 * (dq.hminus4(s) @ c.relative_translation_jacobian + dq.hplus4(p_r) @ J_s)])
    return dq.hplus8(c.x2) @ J_h + dq.hminus8(c.x_r_half) @ c.J2


def test_paper_absolute_jacobian_is_only_approximate(robot):
    """The trap docs/design.md §3.1 names: ours matches differences, the printed one does not."""
    rel = []
    for theta in random_configs(robot, 30, seed=1):
        q0, c = quantities(robot, theta)
        fd = central_difference(lambda t: quantities(robot, t, c.x_r)[0]["absolute_pose"][0], theta)
        rel.append(np.linalg.norm(paper_absolute_jacobian(c) - fd) / np.linalg.norm(fd))
        assert np.linalg.norm(c.J_a - fd) / np.linalg.norm(fd) < 1e-6
    assert np.median(rel) > 1e-2


def test_half_relative_pose_halves_angle_and_translation(robot):
    for theta in random_configs(robot, 50, seed=2):
        c = cdts(arm_poses(robot, theta))
        h = c.x_r_half
        assert dq.is_unit(h)
        np.testing.assert_allclose(dq.qmul(h[:4], h[:4]), c.x_r[:4], atol=1e-12)  # P(x_r/2)² = P(x_r)
        np.testing.assert_allclose(2 * dq.translation(h), dq.translation(c.x_r), atol=1e-12)
        np.testing.assert_allclose(h, dq.pow(c.x_r, 0.5), atol=1e-12)  # = exp(½ log x_r)
        # x_r/2 · x_r/2 = x_r as a composition of rotations and of translations; the full DQ
        # product equals x_r only when p_r is along the rotation axis (see the issue note).
        # The absolute position is the midpoint of the hands:
        mid = 0.5 * (dq.translation(c.x1) + dq.translation(c.x2))
        np.testing.assert_allclose(dq.translation(c.x_a), mid, atol=1e-12)


def test_half_relative_pose_squares_to_x_r_when_translation_is_on_the_axis(robot):
    theta = robot.q_home
    c = cdts(arm_poses(robot, theta))
    r = c.x_r[:4]
    axis = r[1:] / max(np.linalg.norm(r[1:]), 1e-12)
    x = dq.from_rt(r, 0.2 * axis)
    h = dq.pow(x, 0.5)
    np.testing.assert_allclose(dq.mul(h, h), x, atol=1e-12)


def test_moving_the_base_keeps_x_r_and_moves_x_a_rigidly(robot):
    rng = np.random.default_rng(3)
    for theta in random_configs(robot, 20, seed=3):
        base = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-np.pi, np.pi, 3)), rng.uniform(-1, 1, 3))
        moved = robot.with_base(base)
        c0 = cdts(arm_poses(robot, theta))
        c1 = cdts(arm_poses(moved, theta), c0.x_r)
        np.testing.assert_allclose(c1.x_r, c0.x_r, atol=1e-12)
        xb = dq.from_se3(base) if robot.base_dq is None else dq.mul(dq.from_se3(base), dq.conj(robot.base_dq))
        expected = dq.mul(xb, c0.x_a)
        assert np.allclose(c1.x_a, expected, atol=1e-12) or np.allclose(c1.x_a, -expected, atol=1e-12)


def test_tracker_keeps_x_r_on_a_continuous_branch(robot):
    tracker = CdtsTracker()
    rng = np.random.default_rng(4)
    theta = robot.q_home.copy()
    prev = None
    # NAO's and the Panda's hands stay near the world orientation; a URDF robot's hand quaternion
    # from Pinocchio may change sign (the same pose), and so does x_a = x2 x_r^½: for those, x_a is
    # compared up to that sign, which still catches the half turn a flipped x_r would cause.
    own = robot.name in ("nao_h25", "panda_dual")
    for _ in range(300):  # a random walk; the raw x2* x1 would flip sign about half the time
        theta = np.clip(theta + rng.normal(0, 0.03, robot.n), robot.q_min, robot.q_max)
        c = tracker.update(arm_poses(robot, theta))
        if prev is not None:
            assert c.x_r @ prev >= 0.0
            jump = np.linalg.norm(c.x_a - prev_a) if own else min(np.linalg.norm(c.x_a - prev_a),
                                                                   np.linalg.norm(c.x_a + prev_a))
            assert jump < 0.2  # no half-turn jump of x_a
        prev, prev_a = c.x_r, c.x_a


def test_nominal_grasp_is_far_from_a_half_turn(robot):
    c = cdts(arm_poses(robot, robot.q_home))
    relative_angle = 2 * np.arccos(min(1.0, abs(c.x_r[0])))
    assert relative_angle < np.pi / 2
