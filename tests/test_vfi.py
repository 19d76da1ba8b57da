"""Velocity dampers (cdtsqp/limits/damper.py, collision.py, cdts_bounds.py): exact distances and
Jacobians against central differences on random configurations of both shipped robots, the
closed-form distances against brute force, the rows' semantics, and the QP honouring them
(relaxing them when they conflict with the box)."""

from __future__ import annotations

import numpy as np
import pytest

from cdtsqp.cdts.space import cdts
from cdtsqp.control.factory import make_controller
from cdtsqp.control.relax import RELAXED
from cdtsqp.errors import InputError
from cdtsqp.limits.bodies import robot_capsules
from cdtsqp.limits.cdts_bounds import AbsoluteOrientationCone, AbsolutePositionBound, RelativeDistanceBound
from cdtsqp.limits.collision import CapsulePairs, CapsuleScene
from cdtsqp.limits.damper import Damper
from cdtsqp.limits.distance import box_sdf, capsule_box, capsule_capsule, segment_segment
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import load_robot
from cdtsqp.tasks.terms import TaskTerms
from cdtsqp.control.base import ControlProblem

ALL = Damper(0.0, 1.0, 1e9)  # every entry active


def constraints(robot):
    caps, _ = robot_capsules(robot)
    a1, a2 = [c for c in caps if c.arm == 0], [c for c in caps if c.arm == 1]
    body = [c for c in caps if c.arm < 0]
    tilted = (np.array([0.1, -0.2, 1.0]), 0.05, "table")
    box = (np.array([0.3, 0.05, 0.1]), np.eye(3), np.array([0.1, 0.2, 0.05]), "crate")
    return [CapsulePairs(robot, "arms", [(a, b) for a in a1 for b in a2] + [(a, b) for a in a1 + a2 for b in body], ALL),
            CapsuleScene(robot, "scene", a1 + a2, ALL, planes=[tilted], boxes=[box]),
            RelativeDistanceBound("grip", 0.1, 0.5, 1.0, 1e9),
            AbsolutePositionBound("above", 1.0, 1e9, planes=[(np.array([0, 0, 1.0]), -0.1)],
                                  box=(np.zeros(3), np.ones(3))),
            AbsoluteOrientationCone("level", 3.0, 1.0, 2.9, axis=(0, 0.6, 0.8), direction=(0.1, 0, 1))]


@pytest.mark.parametrize("robot_name", ["panda_dual", "nao_h25"])
def test_every_jacobian_matches_central_differences(robot_name):
    robot = load_robot(robot_name)
    rng = np.random.default_rng(7)
    cons = constraints(robot)
    worst = {k.name: 0.0 for k in cons}
    h = 1e-6
    for _ in range(25):
        th = rng.uniform(robot.q_min, robot.q_max)
        c = cdts(arm_poses(robot, th))
        for k in cons:
            rows = k.rows(c, th)
            m0 = k.margins.copy()
            assert rows.C.shape == (m0.size, robot.n) and np.all(np.isfinite(rows.C))
            fd = np.empty((m0.size, robot.n))
            for i in range(robot.n):
                tp, tm = th.copy(), th.copy()
                tp[i] += h
                tm[i] -= h
                k.rows(cdts(arm_poses(robot, tp), c.x_r), tp)
                mp = k.margins.copy()
                k.rows(cdts(arm_poses(robot, tm), c.x_r), tm)
                fd[:, i] = (mp - k.margins) / (2 * h)
            # a pair whose closest points jump (parallel axes) is not differentiable, nor is the
            # distance of an axis that lies inside a box (there the row is a subgradient, box_sdf)
            smooth = np.abs(fd).max(axis=1) < 1e3
            if isinstance(k, CapsuleScene):
                smooth &= m0 > -np.repeat(k.body.radius, 3)
            err = np.abs(rows.C[smooth] - fd[smooth]).max(initial=0.0) / max(1.0, np.abs(fd).max(initial=0.0))
            worst[k.name] = max(worst[k.name], err)
    print(robot_name, worst)
    assert all(v < 2e-6 for v in worst.values()), worst


def test_closed_form_distances_match_brute_force():
    rng = np.random.default_rng(3)
    s = np.linspace(0, 1, 401)
    for _ in range(60):
        p1, q1, p2, q2 = rng.standard_normal((4, 3))
        if rng.uniform() < 0.2:
            q2 = p2 + 0.3 * (q1 - p1)  # parallel axes
        a = p1 + s[:, None] * (q1 - p1)
        b = p2 + s[:, None] * (q2 - p2)
        brute = np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1)).min()
        d, n, c1, c2 = capsule_capsule(p1, q1, 0.1, p2, q2, 0.2)
        assert d + 0.3 <= brute + 1e-12 and d + 0.3 > brute - 1e-4
        assert abs(np.linalg.norm(n) - 1) < 1e-12
        st = segment_segment(p1, q1, p2, q2)
        assert 0 <= st[0] <= 1 and 0 <= st[1] <= 1
        # the box: a capsule's signed distance against a dense sampling of its axis
        centre, half = rng.standard_normal(3) * 0.3, rng.uniform(0.1, 0.5, 3)
        R = np.linalg.qr(rng.standard_normal((3, 3)))[0]
        dense = min(box_sdf(x, centre, R, half)[0] for x in a)
        db, nb, cb = capsule_box(p1, q1, 0.05, centre, R, half)
        assert db + 0.05 <= dense + 1e-12 and db + 0.05 > dense - np.linalg.norm(q1 - p1) / 400


def test_rows_are_the_velocity_damper_of_the_active_entries():
    robot = load_robot("nao_h25")
    k = RelativeDistanceBound("grip", 0.15, 0.25, 3.0, 0.02)
    th = robot.q_home.copy()
    c = cdts(arm_poses(robot, th))
    rows = k.rows(c, th)
    d = np.linalg.norm(c.relative_translation[1:])  # 0.201 m: 0.051 above min, 0.049 below max
    assert np.allclose(k.margins, [d - 0.15, 0.25 - d])
    assert rows.C.shape[0] == 0  # both margins above the influence distance: no row
    k = RelativeDistanceBound("grip", 0.19, 0.25, 3.0, 0.02)
    rows = k.rows(c, th)
    assert rows.C.shape[0] == 1 and np.isclose(rows.lower[0], -3.0 * (d - 0.19)) and rows.upper[0] == np.inf
    with pytest.raises(InputError, match="influence"):
        AbsoluteOrientationCone("c", 0.2, 1.0, 0.3)
    with pytest.raises(InputError, match="eta"):
        RelativeDistanceBound("g", 0.1, None, 0.0, 0.1)


def _problem(robot, th, rows, gain=50.0):
    """One main task that drives the hands together (relative distance → 0)."""
    c = cdts(arm_poses(robot, th))
    p, J = c.relative_translation[1:], c.relative_translation_jacobian[1:]
    term = TaskTerms("squeeze", -p, J, gain, 1.0, 3)  # e = 0 − p_r, ė = −J_pr q̇: N = J_pr
    lb, ub = -robot.v_max.copy(), robot.v_max.copy()
    return ControlProblem([[term]], lb, ub, 1.0, (rows,)), c


def test_qp_keeps_the_bound_and_relaxes_a_conflict_with_the_box():
    robot = load_robot("nao_h25")
    th = robot.q_home.copy()
    qp = make_controller("qp", {"type": "qp", "damping": "dls", "lambda": 1e-3})
    cf = make_controller("cf", {"type": "closed_form", "inversion": "dls", "lambda": 1e-3})
    k = RelativeDistanceBound("grip", 0.19, None, 5.0, 0.05)
    c = cdts(arm_poses(robot, th))
    problem, c = _problem(robot, th, k.rows(c, th))
    J = problem.constraints[0].C[0]
    out = qp.compute(problem)
    assert not out.fallback and out.status == "ok"
    assert J @ out.qdot >= problem.constraints[0].lower[0] - 1e-9  # the damper holds
    free = cf.compute(problem)
    assert J @ free.qdot < problem.constraints[0].lower[0] - 1e-3  # the closed form ignores it
    # a start far inside the bound asks for more than the box allows: relaxed, never a crash
    k = RelativeDistanceBound("grip", 0.6, None, 1e3, 0.5)
    problem, _ = _problem(robot, th, k.rows(c, th))
    problem = problem._replace(lb=-0.01 * robot.v_max, ub=0.01 * robot.v_max)
    out = qp.compute(problem)
    assert out.status == RELAXED and not out.fallback and np.all(np.isfinite(out.qdot))
    assert np.all(out.qdot <= problem.ub + 1e-9) and np.all(out.qdot >= problem.lb - 1e-9)
    J = problem.constraints[0].C[0]
    assert J @ out.qdot > 0  # it still moves out of the violation as far as the box allows
    strict = make_controller("qp", {"type": "qp", "damping": "dls", "lambda": 1e-3, "priority": "strict"})
    out = strict.compute(problem)
    assert out.status == RELAXED and not out.fallback and J @ out.qdot > 0
