"""Tasks on one hand or any model frame (cdtsqp/tasks/frame.py): N = −∂e/∂Θ by central
differences on both robots, the compiled level ≡ the Python path, frame tasks on a hand ≡ the
hand's tasks, specs refused naming the field, and "keep the grasp, move one hand along a path"."""

from __future__ import annotations

import numpy as np
import pytest

from cdtsqp import dq
from cdtsqp.cdts.space import cdts
from cdtsqp.control.config import ClosedFormConfig
from cdtsqp.control.step import ControlStep
from cdtsqp.errors import InputError
from cdtsqp.robot.frames import FrameKinematics
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import load_robot
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.tasks import FrameTask, HandTask, PrimitiveTask
from cdtsqp.tasks.frame import FramePrimitive, HandPrimitive
from cdtsqp.tasks.trajectory import Waypoints

KINDS = ("pose", "orientation", "translation")
FRAMES = {"nao_h25": "LElbowRoll", "panda_dual": "arm2_link4"}


@pytest.fixture(scope="module", params=["nao_h25", "panda_dual"])
def robot(request):
    return load_robot(request.param)


def near(h, kind, rng):
    """A target near the value ``h`` (so the short-way sign does not flip across differences)."""
    if kind == "translation":
        return h + np.r_[0.0, rng.normal(0, 0.02, 3)]
    r = dq.quat_axis_angle(rng.normal(size=3), 0.2)
    return dq.mul(h, dq.from_rt(r, rng.normal(0, 0.02, 3))) if kind == "pose" else dq.qmul(h, r)


def tasks_at(robot, theta, rng):
    c = cdts(arm_poses(robot, theta))
    out = []
    for k in KINDS:
        for arm in (1, 2):
            prim = HandPrimitive(arm, k)
            out.append(HandTask(prim.name, prim, near(prim.value(c), k, rng), gain=2.0))
        prim = FramePrimitive(FrameKinematics(robot, FRAMES[robot.name]), k)
        out.append(FrameTask(prim.name, prim, near(prim.at(theta)[0], k, rng), gain=2.0))
    return out


def test_task_matrices_are_minus_the_derivative_of_the_errors(robot):
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(4):
        theta = rng.uniform(robot.q_min, robot.q_max) * 0.8
        tasks = tasks_at(robot, theta, rng)
        c = cdts(arm_poses(robot, theta))
        N = [t.terms(c, theta).N for t in tasks]
        for j in range(robot.n):
            d = np.zeros(robot.n)
            d[j] = 1e-6
            cp, cm = cdts(arm_poses(robot, theta + d)), cdts(arm_poses(robot, theta - d))
            for t, Nt in zip(tasks, N):
                fd = -(t.terms(cp, theta + d).e - t.terms(cm, theta - d).e) / 2e-6
                worst = max(worst, np.abs(fd - Nt[:, j]).max())
        assert all(Nt.shape == (t.primitive.size, robot.n) for t, Nt in zip(tasks, N))
    assert worst < 1e-6


def test_frame_tasks_on_a_hand_equal_the_hand_tasks_and_the_kernel_equals_python(robot):
    rng = np.random.default_rng(1)
    for _ in range(5):
        theta = rng.uniform(robot.q_min, robot.q_max) * 0.8
        c = cdts(arm_poses(robot, theta))
        for k in KINDS:
            fk = FramePrimitive(FrameKinematics(robot, robot.ee_frames[0]), k).at(theta)
            hk = HandPrimitive(1, k).value_and_jacobian(c)
            np.testing.assert_allclose(fk[0], hk[0], atol=1e-12)
            np.testing.assert_allclose(fk[1], hk[1], atol=1e-12)
        hands = [t for t in tasks_at(robot, theta, rng) if isinstance(t, HandTask) and t.primitive.kind != "translation"]
        assert all(t.plan(robot.n) is not None for t in hands)  # poses and orientations are compiled
        step = ControlStep(robot, hands, ClosedFormConfig(inversion="dls"), 0.01)
        problem, err = step.problem(step.tracker.track(robot, theta), theta)
        terms = [t.terms(c, theta) for t in hands]
        np.testing.assert_allclose(problem.levels[0][0].e, np.concatenate([t.gain * t.e for t in terms]), atol=1e-12)
        np.testing.assert_allclose(err, [np.linalg.norm(t.e) for t in terms], atol=1e-12)


def spec(tmp_path, task: str) -> str:
    path = tmp_path / "s.yaml"
    path.write_text(f"""
robot: panda_dual
dt: 0.01
duration: 1.0
tasks:
  - name: grasp
    primitive: relative_pose
    target: {{position: [0, 0, 0], quaternion: [1, 0, 0, 0], relative: true}}
    gain: 5.0
{task}
controllers:
  cf: {{type: closed_form, inversion: dls}}
""")
    return path


@pytest.mark.parametrize("task, field, words", [
    ("  - {name: f, primitive: frame_pose, frame: nope, target: {position: [0, 0, 0], rpy: [0, 0, 0], relative: true},"
     " gain: 1.0}", "tasks[1].frame", "a frame of panda_dual"),
    ("  - {name: f, primitive: frame_pose, target: {position: [0, 0, 0], rpy: [0, 0, 0]}, gain: 1.0}", "tasks[1]",
     "frame"),
    ("  - {name: f, primitive: arm1_pose, frame: arm1_link3, target: {position: [0, 0, 0], rpy: [0, 0, 0]}, gain: 1.0}",
     "tasks[1]", "frame_pose/frame_orientation/frame_translation tasks only"),
    ("  - {name: f, primitive: arm1_translation, target: {rpy: [0, 0, 0]}, gain: 1.0}", "tasks[1]",
     "arm1_translation needs a target with position"),
])
def test_bad_frame_and_hand_tasks_name_the_field(tmp_path, task, field, words):
    with pytest.raises(InputError) as exc:
        load_scenario(spec(tmp_path, task))
    assert field in str(exc.value) and words in str(exc.value), str(exc.value)


def test_keep_the_grasp_and_move_one_hand_along_a_path(tmp_path):
    """Relative pose held (priority 1) + arm 1's position on 3 waypoints: with feed-forward both
    errors stay small; a frame task on an elbow as a secondary objective rides along."""
    path = spec(tmp_path, """  - name: left_path
    primitive: arm1_translation
    target:
      relative: true
      waypoints:
        - {t: 0.0, position: [0.0, 0.0, 0.0]}
        - {t: 0.4, position: [0.03, 0.0, 0.02]}
        - {t: 0.8, position: [0.03, 0.03, 0.02]}
    gain: 5.0
  - name: elbow
    primitive: frame_orientation
    frame: arm1_link4
    target: {quaternion: [1, 0, 0, 0], relative: true}
    gain: 1.0
    priority: 2""")
    s = load_scenario(path)
    step = s.control_step("cf")
    theta = s.theta0.copy()
    for _ in range(100):
        res = step(theta)
        assert res.err_norms[0] < 2e-3 and res.err_norms[1] < 2e-3, res.err_norms
        theta = theta + s.dt * res.command.qdot
    left = s.tasks[1]
    p = HandPrimitive(1, "translation").value(cdts(arm_poses(s.robot, theta)))
    np.testing.assert_allclose(p, left.trajectory.at(1.0)[0], atol=2e-3)
    assert isinstance(left.trajectory, Waypoints) and isinstance(s.tasks[2], FrameTask)
    assert not isinstance(s.tasks[0], HandTask) and isinstance(s.tasks[0], PrimitiveTask)
