"""Task errors and matrices: ė = −N q̇ checked by central differences; short way round."""

import numpy as np
import pytest

from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.cdts.space import cdts
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import load_robot
from cdtsqp.tasks.joint import JointLimitCentering, PostureTask
from cdtsqp.tasks.manipulability import Manipulability, intrinsic_volume
from cdtsqp.tasks.primitive import PrimitiveTask

H = 1e-6


@pytest.fixture(scope="module")
def robot():
    return load_robot("nao_h25")


def targets_for(robot, rng):
    """A target per primitive, taken from another random configuration."""
    theta = rng.uniform(robot.q_min, robot.q_max)
    c = cdts(arm_poses(robot, theta))
    return {name: P().value(c) for name, P in PRIMITIVES.items()}


def error_of(task, robot, theta, x_r_ref):
    c = cdts(arm_poses(robot, theta), x_r_ref)
    return task.terms(c, theta).e


@pytest.mark.parametrize("name", sorted(PRIMITIVES))
def test_error_rate_is_minus_N_qdot(robot, name):
    rng = np.random.default_rng(7)
    for _ in range(40):
        task = PrimitiveTask(name, PRIMITIVES[name](), targets_for(robot, rng)[name], gain=1.0)
        theta = rng.uniform(robot.q_min, robot.q_max)
        c = cdts(arm_poses(robot, theta))
        terms = task.terms(c, theta)
        fd = np.array([(error_of(task, robot, theta + H * ej, c.x_r) - error_of(task, robot, theta - H * ej, c.x_r)) / (2 * H)
                       for ej in np.eye(robot.n)]).T
        np.testing.assert_allclose(-terms.N, fd, atol=1e-6)


@pytest.mark.parametrize("name", ["absolute_pose", "relative_pose", "absolute_orientation", "relative_orientation"])
def test_invariant_error_takes_the_short_way_round(robot, name):
    rng = np.random.default_rng(8)
    theta = rng.uniform(robot.q_min, robot.q_max)
    c = cdts(arm_poses(robot, theta))
    h = PRIMITIVES[name]().value(c)
    for target in (h, -h):  # the same attitude: zero error either way
        e = PrimitiveTask(name, PRIMITIVES[name](), target, gain=1.0).terms(c, theta).e
        np.testing.assert_allclose(e, 0.0, atol=1e-12)


def test_joint_tasks(robot):
    rng = np.random.default_rng(9)
    theta = rng.uniform(robot.q_min, robot.q_max)
    c = cdts(arm_poses(robot, theta))
    post = PostureTask("posture", robot.q_home, gain=1.0).terms(c, theta)
    np.testing.assert_allclose(post.e, robot.q_home - theta)
    jl = JointLimitCentering("jl", robot.q_min, robot.q_max, gain=1.0)
    t = jl.terms(c, theta)
    center = 0.5 * (robot.q_min + robot.q_max)
    np.testing.assert_allclose(t.e, [-0.5 * np.sum((theta - center) ** 2)])
    fd = [(jl.terms(c, theta + H * ej).e - jl.terms(c, theta - H * ej).e)[0] / (2 * H) for ej in np.eye(robot.n)]
    np.testing.assert_allclose(-t.N[0], fd, atol=1e-6)


def test_manipulability_gradient_and_intrinsic_volume(robot):
    rng = np.random.default_rng(10)
    tgt = targets_for(robot, rng)
    main = [PrimitiveTask(n, PRIMITIVES[n](), tgt[n], 1.0)
            for n in ("absolute_translation", "relative_orientation", "absolute_orientation", "relative_distance")]

    def reference(theta):
        c = cdts(arm_poses(robot, theta))
        N = np.vstack([m.terms(c, theta).N for m in main])
        return N, 10

    m = Manipulability("manip", reference, target=1.0, gain=1.0)
    theta = rng.uniform(robot.q_min, robot.q_max)
    N, _ = reference(theta)
    s = np.linalg.svd(N, compute_uv=False)
    assert s.size == 10 and intrinsic_volume(N, 10) == pytest.approx(np.prod(s))
    full = np.linalg.svd(np.vstack([N[:4], N[4:8]]), compute_uv=False)  # two 4-row orientation blocks: rank 6 of 8
    assert full[-1] < 1e-12 * full[0] and intrinsic_volume(np.vstack([N[:4], N[4:8]]), 6) > 0
    c = cdts(arm_poses(robot, theta))
    t = m.terms(c, theta)
    np.testing.assert_allclose(t.e, [1.0 - m.value(theta)])
    g = m.gradient(theta)
    fd = np.array([(m.value(theta + 1e-6 * ej) - m.value(theta - 1e-6 * ej)) / 2e-6 for ej in np.eye(robot.n)])
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-9 * np.abs(fd).max())  # Jacobi's formula = d s/dΘ
    assert np.linalg.norm(g) > 0
