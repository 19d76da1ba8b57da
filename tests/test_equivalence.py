"""The design's equivalences on real robot configurations (docs/design.md §5.4), 200 each:
QP-DLS ≡ closed-form DLS, QP-SRI ≡ closed-form SRI (no bound active), for every solver; and the
strict two-level QP without damping ≡ the null-space law (8) with the paper's least-squares input."""

import numpy as np
import pytest

from cdtsqp.cdts.primitives import PRIMITIVES
from cdtsqp.cdts.space import cdts
from cdtsqp.control.base import ControlProblem
from cdtsqp.control.factory import make_controller
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import load_robot
from cdtsqp.tasks.primitive import PrimitiveTask
from cdtsqp.tasks.terms import TaskTerms, stack

CONFIGS = 200
EXACT, ITERATIVE = ("daqp", "quadprog"), ("proxqp", "osqp", "clarabel", "piqp")
WIDE = 1e6  # [rad/s]: bounds that are never active


def robot_problems(robot_name, level1, level2=(), seed=0, count=CONFIGS):
    """ControlProblems at random configurations; targets from other random configurations."""
    robot = load_robot(robot_name)
    rng = np.random.default_rng(seed)
    n = robot.n
    for _ in range(count):
        goal = cdts(arm_poses(robot, rng.uniform(robot.q_min, robot.q_max)))
        theta = rng.uniform(robot.q_min, robot.q_max)
        c = cdts(arm_poses(robot, theta))
        levels = []
        for names in (level1, level2):
            if names:
                levels.append([PrimitiveTask(p, PRIMITIVES[p](), PRIMITIVES[p]().value(goal), gain=0.4 + rng.uniform())
                               .terms(c, theta) for p in names])
        if len(levels) == 2 and len(levels[1]) > 1:  # one secondary task (a group): law (8), not (9)
            st = stack(levels[1], weighted=True)
            levels[1] = [TaskTerms("secondary", st.Ke, st.N, 1.0, 1.0, st.dof)]
        yield ControlProblem(levels, -WIDE * np.ones(n), WIDE * np.ones(n), 1.0)


TRAY = ("absolute_pose", "relative_distance", "relative_orientation")  # 13 rows, dof 10 = n (NAO)
BOX = ("relative_pose", "absolute_pose")  # 16 rows, dof 12 of 14 (Panda)


def rel_err(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12)


@pytest.mark.parametrize("robot, tasks", [("nao_h25", TRAY), ("panda_dual", BOX)])
@pytest.mark.parametrize("damping", ["dls", "sri"])
def test_qp_damping_equals_closed_form(robot, tasks, damping):
    params = {"lambda": 1e-2, "lambda_max": 5e-2, "mu": 5e-2, "beta": 1e-4}  # SRI active near singularities
    cf = make_controller("cf", {"type": "closed_form", "inversion": damping, **params})
    qps = {s: make_controller(s, {"type": "qp", "damping": damping, "solver": s, "shortcut": False, **params}) for s in EXACT + ITERATIVE}
    worst = dict.fromkeys(qps, 0.0)
    damped = 0
    for prob in robot_problems(robot, tasks, seed=1):
        ref = cf.compute(prob)
        damped += ref.damping > 0
        for name, qp in qps.items():
            out = qp.compute(prob)
            assert not out.fallback, f"{name}: {out.status}"
            worst[name] = max(worst[name], rel_err(out.qdot, ref.qdot))
    assert damped > 0  # some configurations do sit inside the singular region
    for name, err in worst.items():
        assert err <= (1e-7 if name in EXACT else 1e-5), f"{name}: relative error {err:.2e}"


@pytest.mark.parametrize("robot, level1, level2", [
    ("nao_h25", ("absolute_translation", "relative_distance"), ("absolute_orientation", "relative_orientation")),
    ("panda_dual", ("relative_pose",), ("absolute_translation",)),
])
def test_strict_priority_qp_equals_null_space_law(robot, level1, level2):
    cf = make_controller("cf", {"type": "closed_form", "inversion": "pinv"})
    qps = {s: make_controller(s, {"type": "qp", "damping": "none", "priority": "strict", "solver": s, "shortcut": False})
           for s in EXACT}
    worst = dict.fromkeys(qps, 0.0)
    checked = 0
    for prob in robot_problems(robot, level1, level2, seed=2):
        N1 = np.vstack([t.N for t in prob.levels[0]])
        s = np.linalg.svd(N1, compute_uv=False)
        dof = min(sum(t.dof for t in prob.levels[0]), N1.shape[1])
        if s[dof - 1] < 1e-3:  # level 1 must have full (intrinsic) row rank
            continue
        P = np.eye(N1.shape[1]) - np.linalg.pinv(N1, rcond=1e-8) @ N1
        N2 = np.vstack([t.N for t in prob.levels[1]])
        s2 = np.linalg.svd(N2 @ P, compute_uv=False)
        if s2[min(sum(t.dof for t in prob.levels[1]), N1.shape[1] - dof) - 1] < 1e-3:
            continue  # and level 2 no algorithmic singularity: (N2 P)⁺ is then ill-defined
        checked += 1
        ref = cf.compute(prob).qdot  # law (8) with z = (N2 P)⁺ (K2 e2 − N2 N1⁺ K1 e1)
        for name, qp in qps.items():
            worst[name] = max(worst[name], rel_err(qp.compute(prob).qdot, ref))
    assert checked >= 100
    for name, err in worst.items():
        assert err <= 1e-6, f"{name}: relative error {err:.2e}"


@pytest.mark.parametrize("damping", ["dls", "sri"])
def test_strict_priority_qp_with_damping_equals_the_damped_null_space_law(damping):
    """Both levels damped alike: the strict QP's lower level (SVD of A₂ Z) is the closed form's
    singularity-robust (N₂ P)⁺ of the same method."""
    params = {"lambda": 1e-2, "lambda_max": 5e-2, "mu": 5e-2, "beta": 1e-4}
    cf = make_controller("cf", {"type": "closed_form", "inversion": damping, **params})
    qp = make_controller("qp", {"type": "qp", "damping": damping, "priority": "strict", "solver": "quadprog", "shortcut": False, **params})
    worst = 0.0
    for prob in robot_problems("nao_h25", ("absolute_translation", "relative_distance"),
                               ("absolute_orientation", "relative_orientation"), seed=3):
        out = qp.compute(prob)
        assert not out.fallback, out.status
        worst = max(worst, rel_err(out.qdot, cf.compute(prob).qdot))
    assert worst <= 1e-6, f"relative error {worst:.2e}"
