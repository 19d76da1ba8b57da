"""The per-tick ``set_target`` fast path (docs/design.md §4.1) against the slow path it replaces.

``ControlStep.set_target(name, coefficients)`` checks only what changed (shape, finite, unit
norm, the primitive's form), copies the task with its new target and writes it into its level's
compiled kernel at once (``LevelKernel.retarget``, H⁻(h_des) C built in place). The slow path is
a task built from scratch with the same target and a fresh ControlStep. Both must give the same
terms, commands and errors, on every primitive, both signs of the invariant error, every kernel
and the Python path; bad targets are refused with the same messages and change nothing.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cdtsqp import dq
from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.cdts.space import CdtsTracker
from cdtsqp.control.config import QpConfig
from cdtsqp.control.step import ControlStep
from cdtsqp.errors import InputError
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import load_robot
from cdtsqp.tasks.joint import PostureTask
from cdtsqp.tasks.primitive import PrimitiveTask

TASKS = Path(__file__).resolve().parents[1] / "tasks"


@pytest.fixture(scope="module")
def nao():
    return load_robot("nao_h25")


def _targets(robot, rng):
    """Every primitive's value at a random configuration (so both signs of σ occur)."""
    c = CdtsTracker().update(arm_poses(robot, rng.uniform(robot.q_min, robot.q_max)))
    out = {name: P().value(c) for name, P in PRIMITIVES.items()}
    for name, P in PRIMITIVES.items():
        if P().kind == "translation":
            out[name][0] = 0.0  # the product's rounding leaves ~1e-18 in w; a target is [0, x, y, z]
    return out


def test_fast_copy_equals_a_task_built_from_scratch(nao):
    """with_coefficients ≡ the constructor: same terms (Python path), same plan, no shared buffer."""
    rng = np.random.default_rng(3)
    base = {name: PrimitiveTask(name, name, h, gain=1.5, weight=0.7, priority=1, tolerance=2e-3)
            for name, h in _targets(nao, rng).items()}
    for _ in range(20):
        theta = rng.uniform(nao.q_min, nao.q_max)
        c = CdtsTracker().update(arm_poses(nao, theta))
        for name, h in _targets(nao, rng).items():
            buf = h.copy()
            fast = base[name].with_coefficients(buf)
            slow = PrimitiveTask(name, name, h, gain=1.5, weight=0.7, priority=1, tolerance=2e-3)
            buf[:] = 0.5  # the caller reuses its buffer: the task keeps its own copy
            np.testing.assert_array_equal(fast.target, h)
            assert fast.common() == slow.common() and fast.trajectory is None
            a, b = fast.terms(c, theta), slow.terms(c, theta)
            np.testing.assert_allclose(a.e, b.e, rtol=0, atol=1e-15)
            np.testing.assert_allclose(a.N, b.N, rtol=0, atol=1e-15)
            if slow.invariant_map is not None:
                np.testing.assert_array_equal(np.abs(fast.invariant_map), np.abs(dq.hminus8(h) @ dq.C8
                                                                                  if h.size == 8 else dq.hminus4(h) @ dq.C4))


def _streamed_pair(robot, config, rng):
    """One step driven by set_target every tick and the tasks a fresh step would be built from."""
    c0 = CdtsTracker().update(arm_poses(robot, robot.q_home))
    tasks = [PrimitiveTask("tray", "absolute_pose", c0.x_a, gain=2.0, weight=1.0),
             PrimitiveTask("apart", "relative_distance", np.array([0.04]), gain=1.0, weight=0.5),
             PrimitiveTask("turn", "relative_orientation", dq.rotation(c0.x_r), gain=1.0, weight=0.3, priority=2),
             PostureTask("posture", robot.q_home.copy(), gain=0.5, weight=1e-2, priority=2)]
    return ControlStep(robot, list(tasks), config, 0.005), tasks


@pytest.mark.parametrize("config", [{"type": "closed_form", "inversion": "sri"},
                                    QpConfig(damping="sri"), QpConfig(damping="sri", shortcut=False)],
                         ids=["cf-sri-law8", "qp-sri", "qp-sri-solved"])
def test_streamed_targets_equal_a_fresh_step_every_tick(nao, config):
    """A target streamed every tick for 40 ticks ≡ a fresh step on tasks built with it; no kernel rebuilt."""
    rng = np.random.default_rng(5)
    step, tasks = _streamed_pair(nao, config, rng)
    theta = nao.q_home.copy()
    step(theta)
    kernels = list(step._kernels[1])
    for k in range(40):
        pitch = dq.quat_axis_angle(np.array([0.0, 1.0, 0.0]), 0.2 * np.sin(0.3 * k))
        tray = dq.mul(tasks[0].target, dq.from_rt(pitch, np.array([0.0, 0.01 * np.cos(0.2 * k), 0.02])))
        if k % 7 == 3:
            tray = -tray  # the same pose, other sign: the short way round flips σ
        apart = np.array([(0.2 + 0.02 * np.sin(0.5 * k)) ** 2])
        posture = np.clip(nao.q_home + 0.05 * rng.standard_normal(nao.n), nao.q_min, nao.q_max)
        step.set_target("tray", tray)
        step.set_target("apart", apart)
        step.set_target("posture", posture)
        fresh_tasks = [PrimitiveTask("tray", "absolute_pose", tray, gain=2.0, weight=1.0),
                       PrimitiveTask("apart", "relative_distance", apart, gain=1.0, weight=0.5),
                       tasks[2], PostureTask("posture", posture, gain=0.5, weight=1e-2, priority=2)]
        fresh = ControlStep(nao, fresh_tasks, step.config, 0.005)
        fresh.tracker.reset(step.tracker.reference)
        theta = np.clip(theta + 0.05 * rng.standard_normal(nao.n), nao.q_min, nao.q_max)
        step.controller.reset()  # one tick from the same (cold) controller state
        a, b = step(theta), fresh(theta)
        np.testing.assert_allclose(a.err_norms, b.err_norms, rtol=0, atol=1e-13)
        np.testing.assert_allclose(a.command.qdot, b.command.qdot, rtol=0, atol=1e-10)
    assert all(x is y for x, y in zip(step._kernels[1], kernels))  # written in place, never rebuilt


@pytest.mark.parametrize("task,bad,match", [
    ("tray", [1.0, 0, 0], "8 finite values"), ("tray", [np.nan] * 8, "NaN or inf"),
    ("tray", [1.0, 0, 0, 0, np.inf, 0, 0, 0], "NaN or inf"), ("tray", [2.0, 0, 0, 0, 0, 0, 0, 0], r"unit pose \(‖P‖ = 1 ± 1e-6\), got ‖P‖ = 2"),
    ("turn", [0.0, 0.0, 0.0, 0.5], "unit orientation"), ("apart", [-0.1], "squared distance > 0"),
    ("apart", [1e200], None), ("posture", [0.0] * 3, "Θ_des"), ("posture", [np.nan] * 10, "NaN or inf")])
def test_bad_targets_are_refused_with_the_same_message_and_change_nothing(nao, task, bad, match):
    rng = np.random.default_rng(7)
    step, tasks = _streamed_pair(nao, QpConfig(damping="sri"), rng)
    ref, _ = _streamed_pair(nao, QpConfig(damping="sri"), rng)
    theta = nao.q_home.copy()
    step(theta), ref(theta)
    before = step.task(task)
    if match is None:  # a finite value, however large, is the task's to take (v·v overflows: checked in full)
        step.set_target(task, bad)
        return
    with pytest.raises(InputError, match=f"targets.{task}.*{match}"):
        step.set_target(task, bad)
    with pytest.raises(InputError, match=match):  # the task's own check says the same
        before.with_coefficients(np.asarray(bad, dtype=float))
    assert step.task(task) is before
    theta = theta + 0.01
    np.testing.assert_array_equal(step(theta).command.qdot, ref(theta).command.qdot)


def test_a_rate_with_streamed_coefficients_still_feeds_forward(nao):
    """set_target(..., rate=) on the fast path ≡ the feed-forward of a Held target (docs/design.md §4.1)."""
    rng = np.random.default_rng(9)
    step, tasks = _streamed_pair(nao, {"type": "closed_form", "inversion": "sri"}, rng)
    theta = nao.q_home.copy()
    step(theta)
    still = step(theta).command.qdot
    step.set_target("apart", tasks[1].target, rate=[0.01])
    moving = step(theta)
    assert step.task("apart").trajectory is not None
    assert np.linalg.norm(moving.command.qdot - still) > 1e-6  # f = ḣ_des changes the command
    with pytest.raises(InputError, match="rate"):
        step.set_target("apart", tasks[1].target, rate=[0.01, 0.0])
