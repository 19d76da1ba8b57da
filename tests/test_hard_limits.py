"""Hard limits in kinematic simulation: over 500 random starts and targets, the QP path never leaves
the joint position limits nor exceeds the velocity limits, also when it starts outside them (it
comes back); the closed-form law on the same problems does hit its stops (counted and printed)."""

from pathlib import Path

import numpy as np

from cdtsqp import dq
from cdtsqp.cdts.space import cdts
from cdtsqp.robot.kinematics import arm_poses
from cdtsqp.robot.model import load_robot
from cdtsqp.run.runner import run
from cdtsqp.scenario.scenario import build_scenario
from cdtsqp.scenario.spec import Spec

CASES = 500
TICKS = 30
TOL = 1e-9  # [rad], [rad/s]
TASKS = Path(__file__).resolve().parents[1] / "tasks"


def random_problem(robot, rng, outside: bool):
    """A tray task toward the CDTS of a random configuration, from another random one."""
    goal = rng.uniform(robot.q_min, robot.q_max)
    c = cdts(arm_poses(robot, goal))
    start = rng.uniform(robot.q_min, robot.q_max)
    if outside:  # push a few joints past their range by up to 0.3 rad
        j = rng.choice(robot.n, size=3, replace=False)
        side = rng.integers(0, 2, size=3).astype(bool)
        start[j] = np.where(side, robot.q_max[j], robot.q_min[j]) + np.where(side, 1, -1) * rng.uniform(0.01, 0.3, 3)
    p_a = dq.translation(c.x_a)
    return {
        "name": "limits", "robot": "nao_h25", "dt": 0.005, "duration": TICKS * 0.005,
        "initial": start.tolist(),
        "tasks": [
            {"name": "pose", "primitive": "absolute_pose", "gain": 4.0,
             "target": {"position": p_a.tolist(), "quaternion": (c.x_a[:4] / np.linalg.norm(c.x_a[:4])).tolist()}},
            {"name": "apart", "primitive": "relative_distance", "gain": 4.0,
             "target": {"distance": float(np.linalg.norm(dq.translation(c.x_r)))}},
            {"name": "mirrored", "primitive": "relative_orientation", "gain": 4.0,
             "target": {"quaternion": (c.x_r[:4] / np.linalg.norm(c.x_r[:4])).tolist()}},
        ],
        "controllers": {"qp": {"type": "qp", "damping": "sri"}, "cf": {"type": "closed_form", "inversion": "sri"}},
    }


def test_qp_never_leaves_joint_limits_and_comes_back_from_outside():
    robot = load_robot("nao_h25")
    rng = np.random.default_rng(2024)
    cf_leaving, cf_too_fast, returned = 0, 0, 0
    for case in range(CASES):
        outside = case % 5 == 0
        s = build_scenario(Spec.model_validate(random_problem(robot, rng, outside)), Path(f"<case {case}>"))
        qp = run(s, "qp").log
        assert qp.ticks == TICKS
        q, qdot = qp.q, qp.qdot
        assert np.all(np.abs(qdot) <= robot.v_max + TOL), f"case {case}: velocity limit exceeded"
        q_next = q + qdot * s.dt
        start = s.theta0
        # a joint that starts outside may only move toward its range, and once inside stays inside
        lo = np.minimum.accumulate(np.minimum(q, robot.q_min), axis=0)
        hi = np.maximum.accumulate(np.maximum(q, robot.q_max), axis=0)
        assert np.all(q_next >= np.minimum(lo, robot.q_min) - TOL) and np.all(q_next <= np.maximum(hi, robot.q_max) + TOL)
        inside = (q >= robot.q_min - TOL) & (q <= robot.q_max + TOL)
        inside_from = np.where(inside.any(axis=0), np.argmax(inside, axis=0), TICKS)
        for j in range(robot.n):
            k = inside_from[j]
            assert np.all(q[k:, j] >= robot.q_min[j] - TOL) and np.all(q[k:, j] <= robot.q_max[j] + TOL), \
                f"case {case}: joint {robot.joint_names[j]} left its range"
            assert np.all(q_next[k:, j] >= robot.q_min[j] - TOL) and np.all(q_next[k:, j] <= robot.q_max[j] + TOL)
        if outside:
            was_out = (start < robot.q_min) | (start > robot.q_max)
            dist0 = np.maximum(robot.q_min - start, start - robot.q_max)[was_out]
            dist1 = np.maximum(robot.q_min - q_next[-1], q_next[-1] - robot.q_max)[was_out]
            assert np.all(dist1 < dist0), f"case {case}: an outside joint did not come back"
            returned += int(np.all(dist1 <= TOL))
        cf = run(s, "cf").log
        cf_next = cf.q + cf.qdot * s.dt
        cf_leaving += int(np.any((cf_next < robot.q_min - TOL) | (cf_next > robot.q_max + TOL)) and not outside)
        cf_too_fast += int(np.any(np.abs(cf.qdot) > robot.v_max + TOL))
    print(f"\n{CASES} random problems ({CASES // 5} started outside the limits, {returned} of them fully back "
          f"within {TICKS} ticks): the QP never left the limits; closed-form SRI would have pushed past a "
          f"joint limit in {cf_leaving} of {CASES - CASES // 5} runs and exceeded a velocity limit in {cf_too_fast}.")
    assert cf_leaving > 0  # the problems do press on the limits: the test is not vacuous
