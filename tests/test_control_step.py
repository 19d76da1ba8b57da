"""ControlStep built from code: ≡ the spec's step, set_target ≡ a fresh step, per-level fallback."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cdtsqp
from cdtsqp import dq
from cdtsqp.control.step import ControlStep
from cdtsqp.errors import InputError
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.tasks import Manipulability, PostureTask, PrimitiveTask

TASKS = Path(__file__).resolve().parents[1] / "tasks"


def close(a, b, tol=1e-12):
    np.testing.assert_allclose(a, b, rtol=0, atol=tol)


@pytest.mark.parametrize("spec,controller", [("nao_tray", "cf-sri"), ("nao_tray", "qp-sri"),
                                             ("nao_tray_priority", "cf-dls"), ("panda_box", "qp-sri")])
def test_step_from_code_equals_the_specs_step(spec, controller):
    s = load_scenario(TASKS / f"{spec}.yaml")
    ref = s.control_step(controller)
    chi = s.chi if not isinstance(s.spec.chi, float) else s.spec.chi
    mine = ControlStep(s.robot, list(s.tasks), s.spec.controllers[controller], s.dt, chi=chi, groups=s.groups)
    theta = s.theta0.copy()
    for _ in range(30):
        a, b = ref(theta), mine(theta)
        close(a.command.qdot, b.command.qdot, 0.0)
        close(a.err_norms, b.err_norms, 0.0)
        theta = theta + s.dt * a.command.qdot


def _random_target(task, rng, robot):
    """New target coefficients of the same form as ``task.target``."""
    if isinstance(task, PostureTask):
        return rng.uniform(robot.q_min, robot.q_max)
    kind = task.primitive.kind
    if kind == "pose":
        r = dq.quat_axis_angle(rng.normal(size=3), rng.uniform(0, 0.5))
        return dq.mul(task.target, dq.from_rt(r, rng.normal(0, 0.02, 3)))
    if kind == "orientation":
        return dq.qmul(task.target, dq.quat_axis_angle(rng.normal(size=3), rng.uniform(0, 0.5)))
    if kind == "translation":
        return task.target + np.r_[0.0, rng.normal(0, 0.02, 3)]
    return task.target * rng.uniform(0.8, 1.2)


@pytest.mark.parametrize("spec,controller", [("nao_tray", "cf-sri"), ("nao_tray", "qp-dls"),
                                             ("panda_box", "cf-sri"), ("panda_box", "qp-sri")])
def test_set_target_equals_a_fresh_step(spec, controller):
    s = load_scenario(TASKS / f"{spec}.yaml")
    step = s.control_step(controller)
    rng = np.random.default_rng(11)
    theta = s.theta0.copy()
    step(theta)  # builds the kernels
    kernels = list(step._kernels[1])
    for _ in range(25):
        task = s.tasks[rng.integers(len(s.tasks))]
        if task.target is None:
            continue
        new = step.set_target(task.name, _random_target(task, rng, s.robot))
        assert step.task(task.name) is new and new is not task
        fresh = ControlStep(s.robot, list(step.tasks), step.config, s.dt,
                            chi=s.chi if not isinstance(s.spec.chi, float) else s.spec.chi, groups=s.groups)
        fresh.tracker.reset(step.tracker.reference)
        theta = np.clip(theta + 0.05 * rng.standard_normal(s.robot.n), s.robot.q_min, s.robot.q_max)
        step.controller.reset()  # compare one tick from the same (cold) controller state
        a, b = step(theta), fresh(theta)
        close(a.err_norms, b.err_norms)
        close(a.command.qdot, b.command.qdot, 1e-10 if controller.startswith("cf") else 1e-7)
    # the targets went into the kernels' inputs: no kernel was rebuilt
    assert all(k is k0 for k, k0 in zip(step._kernels[1], kernels))


def test_set_target_in_the_specs_format_and_relative_targets():
    s = load_scenario(TASKS / "nao_tray.yaml")
    step = s.control_step("cf-sri")
    with pytest.raises(InputError, match="a tick before"):
        step.set_target("tray_pose", {"position": [0.0, 0.0, 0.01], "rpy": [0, 0, 0], "relative": True})
    res = step(s.theta0)
    new = step.set_target("tray_pose", {"position": [0.0, 0.0, 0.01], "rpy": [0, 0, 0], "relative": True})
    close(new.target, dq.mul(res.cdts.x_a, dq.from_rt(np.array([1.0, 0, 0, 0]), np.array([0, 0, 0.01]))))
    d = step.set_target("hands_apart", {"distance": 0.25})
    close(d.target, [0.0625])
    with pytest.raises(InputError, match="hands_apart"):
        step.set_target("hands_apart", {"position": [0, 0, 0]})


@pytest.mark.parametrize("bad,match", [([1.0, 0, 0], "finite values"), ([np.nan] * 8, "NaN"),
                                       ([2.0, 0, 0, 0, 0, 0, 0, 0], "unit pose")])
def test_set_target_refuses_bad_coefficients_and_keeps_the_old_task(bad, match):
    s = load_scenario(TASKS / "nao_tray.yaml")
    step = s.control_step("qp-sri")
    before = step.task("tray_pose")
    with pytest.raises(InputError, match=match):
        step.set_target("tray_pose", bad)
    assert step.task("tray_pose") is before
    with pytest.raises(InputError, match="a task of this step"):
        step.set_target("nope", [1.0])


def test_bad_arguments_name_the_field():
    robot = cdtsqp.load_robot("nao_h25")
    task = PrimitiveTask("d", "relative_distance", [0.09], gain=1.0)
    with pytest.raises(InputError, match="dt"):
        ControlStep(robot, [task], {"type": "qp"}, dt=0.0)
    with pytest.raises(InputError, match="unique"):
        ControlStep(robot, [task, task], {"type": "qp"}, dt=0.01)
    with pytest.raises(InputError, match="priority 1"):
        ControlStep(robot, [PrimitiveTask("d", "relative_distance", [0.09], gain=1.0, priority=2)], {"type": "qp"}, 0.01)
    with pytest.raises(InputError, match="primitive"):
        PrimitiveTask("x", "absolute_posture", [1.0], gain=1.0)


@pytest.mark.parametrize("controller", ["cf-sri", "qp-sri"])
def test_a_step_takes_a_list_and_refuses_a_bad_theta_or_time_by_name(controller):
    s = load_scenario(TASKS / "nao_tray_priority.yaml")
    step, ref = s.control_step(controller), s.control_step(controller)
    close(step(list(s.theta0)).command.qdot, ref(s.theta0).command.qdot, 0.0)  # a list is Θ as well
    bad_theta = [s.theta0[:5], np.full(10, np.nan), np.r_[s.theta0[:9], np.inf], "abc", s.theta0.reshape(2, 5)]
    for bad in bad_theta:
        with pytest.raises(InputError, match=r"ControlStep, field 'theta': expected 10 (finite )?joint positions"):
            step(bad)
    for t in (float("nan"), float("inf"), "1.0"):
        with pytest.raises(InputError, match=r"field 't': expected a finite time"):
            step(s.theta0, t=t)
    before = step.time
    step(s.theta0, t=np.float64(2.5))  # numpy scalars are times too
    assert step.time == pytest.approx(2.5 + s.dt) and before != step.time


def test_a_level_without_a_plan_alone_goes_through_python():
    """Main level compiled, a manipulability secondary level in Python; same command as all-Python."""
    s = load_scenario(TASKS / "nao_tray.yaml")
    main = [t for t in s.tasks]
    manip = Manipulability("manip", s.main_matrix, 1.0, gain=0.1, priority=2)
    for cfg in ({"type": "closed_form", "inversion": "dls"}, {"type": "qp", "priority": "strict"}):
        fast = ControlStep(s.robot, main + [manip], cfg, s.dt)
        slow = ControlStep(s.robot, main + [manip], cfg, s.dt)
        slow._level_kernels = lambda tasks: None  # the Python path only
        theta = s.theta0 + 0.05
        a, b = fast(theta), slow(theta)
        kernels = fast._kernels[1]
        assert kernels[0] is not None and kernels[1] is None
        assert len(a.levels[0]) == 1 and len(b.levels[0]) == 3  # the main level merged by its kernel
        close(a.err_norms, b.err_norms)
        close(a.command.qdot, b.command.qdot, 1e-9)


def test_constraints_given_to_the_step_reach_the_qp_and_the_closed_form_ignores_them():
    """A row that caps the sum of the first arm's joint speeds: the QP keeps it, the closed form does not."""
    s = load_scenario(TASKS / "nao_tray.yaml")
    n = s.robot.n
    C = np.zeros((1, n))
    C[0, :5] = 1.0
    free_qp = ControlStep(s.robot, list(s.tasks), {"type": "qp"}, s.dt)
    free = free_qp(s.theta0).command.qdot
    cap = 0.5 * abs(float(C[0] @ free))  # cuts through the unconstrained optimum
    rows = cdtsqp.FixedRows("arm1_speed", C, [-cap], [cap], unit="rad/s")
    qp = ControlStep(s.robot, list(s.tasks), {"type": "qp"}, s.dt, constraints=[rows])
    cf = ControlStep(s.robot, list(s.tasks), {"type": "closed_form", "inversion": "sri"}, s.dt, constraints=[rows])
    a, b = qp(s.theta0), cf(s.theta0)
    assert abs(float(C[0] @ a.command.qdot)) <= cap * (1 + 1e-6) + 1e-9
    assert abs(float(C[0] @ free)) > 1.9 * cap  # the row was active
    assert abs(float(C[0] @ b.command.qdot)) > cap  # the closed form cannot enforce it
