"""The compiled tick against the Python path it replaces, on random robot configurations.

- ``CdtsTracker.track`` (DQ kinematics + CDTS in one call) ≡ ``update(arm_poses(...))``;
- ``LevelKernel`` (every task's e, N, ‖e‖ and the stacked level) ≡ ``Task.terms`` + ``LevelStack.fill``,
  for every primitive, posture and joint-limit centring, both signs of the short way round,
  weighted and not;
- ``ControlStep`` gives the same command through either path, and falls back to the Python one
  where the kernels do not apply.
"""

import numpy as np
import pytest

from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.cdts.space import CdtsTracker
from cdtsqp.control.assembly import LevelStack
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import load_robot
from cdtsqp.scenario.scenario import load_scenario
from cdtsqp.tasks.joint import JointLimitCentering, PostureTask
from cdtsqp.tasks.kernel import LevelKernel
from cdtsqp.tasks.manipulability import Manipulability
from cdtsqp.tasks.primitive import PrimitiveTask

TASKS = __import__("pathlib").Path(__file__).resolve().parents[1] / "tasks"
CASES = 100  # random configurations per robot


def close(a, b, tol=1e-13):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    assert np.max(np.abs(a - b), initial=0.0) <= tol * max(1.0, np.max(np.abs(b), initial=0.0))


@pytest.fixture(scope="module", params=["nao_h25", "panda_dual"])
def robot(request):
    return load_robot(request.param)


def random_tasks(robot, rng, weighted):
    """One task per primitive (targets from another configuration, so both signs of the invariant
    error occur), a posture and a joint-limit task (weight 0 when weighted), random gains and weights."""
    c = CdtsTracker().update(arm_poses(robot, rng.uniform(robot.q_min, robot.q_max)))
    tasks = [PrimitiveTask(name, P(), P().value(c), float(rng.uniform(0.2, 2.0)),
                           weight=float(rng.uniform(0.0, 3.0)) if weighted else 1.0)
             for name, P in sorted(PRIMITIVES.items())]
    tasks.append(PostureTask("posture", rng.uniform(robot.q_min, robot.q_max), 0.5, weight=2.0))
    tasks.append(JointLimitCentering("limits", robot.q_min, robot.q_max, 0.3, weight=0.0 if weighted else 0.25))
    return tasks


def test_track_equals_update_of_arm_poses(robot):
    rng = np.random.default_rng(1)
    fused, plain = CdtsTracker(), CdtsTracker()
    theta = rng.uniform(robot.q_min, robot.q_max)
    for _ in range(CASES):  # a random walk, so the x_r branch is tracked across ticks
        theta = np.clip(theta + 0.3 * rng.standard_normal(robot.n), robot.q_min, robot.q_max)
        a = fused.track(robot, theta)
        arms = arm_poses(robot, theta)
        b = plain.update(arms)
        for name in ("x1", "x2", "J1", "J2", "x_r", "J_r", "x_r_half", "J_r_half", "x_a", "J_a",
                     "relative_translation", "relative_translation_jacobian",
                     "absolute_translation", "absolute_translation_jacobian"):
            close(getattr(a, name), getattr(b, name))
        close(a.x1, arms.x1, 0.0)  # the same kernel computes the poses: bit for bit
        close(a.J2, arms.J2, 0.0)


@pytest.mark.parametrize("weighted", [False, True])
def test_level_kernel_equals_terms_and_stack(robot, weighted):
    rng = np.random.default_rng(2 + weighted)
    signs = set()
    for _ in range(CASES):
        tasks = random_tasks(robot, rng, weighted)
        kernel = LevelKernel.build(tasks, robot.n, weighted)
        assert kernel is not None
        theta = rng.uniform(robot.q_min, robot.q_max)
        c = CdtsTracker().track(robot, theta)
        out = kernel(c.tick, theta)
        ref = [t.terms(c, theta) for t in tasks]
        for got, want, task in zip(kernel.split(out), ref, tasks):
            assert (got.name, got.gain, got.weight, got.dof) == (want.name, want.gain, want.weight, want.dof)
            close(got.e, want.e)
            close(got.N, want.N)
            if isinstance(task, PrimitiveTask) and task.invariant_map is not None:
                signs.add(bool(task.invariant_map.dot(task.primitive.value(c))[0] >= 0))
        close(out.err, [np.linalg.norm(t.e) for t in ref])
        stack = LevelStack()
        N, Ke, dof = stack.fill(ref, weighted=weighted)
        merged = out.merged
        assert (merged.gain, merged.weight) == (1.0, 1.0)
        close(merged.N, N)
        close(merged.e, Ke)
        assert merged.dof == stack.raw_dof  # (zero-weight tasks add no rank)
        # the merged task is taken by LevelStack as it is
        view = LevelStack().fill([merged], weighted=weighted)
        assert view.N is merged.N and view.Ke is merged.e
    assert signs == {True, False}  # both branches of the short way round were exercised


def test_kernel_declines_what_it_does_not_evaluate(robot):
    rng = np.random.default_rng(4)
    tasks = random_tasks(robot, rng, True)
    manip = Manipulability("m", lambda th: (np.eye(3), 3), 1.0, 1.0)
    assert LevelKernel.build(tasks + [manip], robot.n, True) is None
    negative = PrimitiveTask("neg", tasks[0].primitive, tasks[0].target, 1.0, weight=-1.0)
    assert LevelKernel.build([negative], robot.n, True) is None
    assert LevelKernel.build([], robot.n, False) is None
    # a NaN in Θ: no result, the caller takes the Python path (which reports it)
    kernel = LevelKernel.build(tasks, robot.n, False)
    theta = rng.uniform(robot.q_min, robot.q_max)
    c = CdtsTracker().track(robot, theta)
    theta[0] = np.nan
    assert kernel(c.tick, theta) is None


@pytest.mark.parametrize("spec,controller", [("nao_tray", "cf-sri"), ("nao_tray", "qp-sri"),
                                             ("nao_tray_priority", "cf-sri"), ("nao_tray_priority", "qp-sri"),
                                             ("nao_tray_physical", "cf-dls"), ("panda_box", "qp-dls"),
                                             ("panda_box", "cf-sri")])
def test_control_step_same_command_either_path(spec, controller):
    s = load_scenario(TASKS / f"{spec}.yaml")
    fast, slow = s.control_step(controller), s.control_step(controller)
    slow._level_kernels = lambda tasks: None  # the Python path only
    rng = np.random.default_rng(5)
    r = s.robot
    compiled = 0
    for _ in range(40):
        theta = np.clip(s.theta0 + 0.2 * rng.standard_normal(r.n), r.q_min, r.q_max)
        fast.reset(), slow.reset()
        a, b = fast(theta), slow(theta)
        compiled += len(a.levels[0]) == 1 and len(b.levels[0]) == len([t for t in s.tasks if t.priority == 1]) > 1
        close(a.err_norms, b.err_norms)
        # rounding-level differences in N, amplified by the conditioning and (QP) the solver's accuracy
        close(a.command.qdot, b.command.qdot, 1e-10 if controller.startswith("cf") else 1e-7)
        assert a.command.status == b.command.status
        for la, lb in zip(a.levels[1:], b.levels[1:]):  # (the main level is merged on the compiled path)
            for ta, tb in zip(la, lb):
                close(ta.e, tb.e)
                close(ta.N, tb.N)
    assert compiled == 40


def test_control_step_rebuilds_kernels_for_new_tasks():
    s = load_scenario(TASKS / "nao_tray.yaml")
    step = s.control_step("cf-sri")
    theta = s.theta0
    before = step(theta).err_norms
    t = s.tasks[1]  # hands apart: a new distance target
    s.tasks[1] = PrimitiveTask(t.name, t.primitive, t.target + 0.01, t.gain, t.weight, t.priority, t.tolerance)
    after = step(theta).err_norms
    assert after[1] != before[1]
    ref = [task.terms(step.tracker.track(s.robot, theta), theta) for task in s.tasks]
    close(after, [np.linalg.norm(x.e) for x in ref])


def test_half_turn_tick_has_no_arrays_and_the_python_path_reports_it():
    """x_r on the branch P(x_r) = −1: x_r/2 is not unique, so the tick keeps no arrays, the
    kernels are skipped and the Python path raises for the tasks that need x_a."""
    from cdtsqp.robot.kinematics import ArmPoses

    s = load_scenario(TASKS / "nao_tray.yaml")
    step = s.control_step("cf-sri")
    arms = arm_poses(s.robot, s.theta0)
    same = ArmPoses(arms.x1, arms.x1, arms.J1, arms.J2)  # x2* x1 = 1
    tracker = CdtsTracker()
    tracker.reset(-np.eye(8)[0])  # the branch x_r = −1
    c = tracker.update(same)
    assert c.tick is None and c.x_r[0] == pytest.approx(-1.0)
    with pytest.raises(ValueError, match="not unique"):
        c.x_a
    with pytest.raises(ValueError, match="not unique"):
        step.problem(c, s.theta0)
