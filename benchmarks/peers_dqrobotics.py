"""The NAO tray problem in DQ Robotics, beside cdtsqp's tick on the same tasks (bench_peers.py).

Each NAO arm is a DQ Robotics ``DQ_SerialManipulatorMDH`` built from the NAO H25's published
modified-DH table (``_MDH`` below: RotX(α)·TransX(a)·RotZ(θ + offset)·TransZ(d) per joint, the
dimensions robots/nao_h25.xml is written from; base (0, ±0.098, 0.100) m in the torso); its
effector is solved once from cdtsqp's hand frame at home, and the poses are then checked against
cdtsqp's at random Θ (:func:`episodes` returns the largest difference: 7e-16 here). The tray's three tasks of
``tasks/nao_tray.yaml`` — absolute pose (8 rows), relative distance (1 row), relative orientation
(4 rows) — are stacked by hand from ``DQ_CooperativeDualTaskSpace`` and the static Jacobians of
``DQ_Kinematics``, as DQ Robotics' examples do (e = x − x_des, its Jacobians, K = 0.4 /s), and
one QP per tick, H = JᵀJ + λI (λ = 1e-4), f = K Jᵀe, the velocity box as 2n inequality rows,
DQ Robotics' quadprog solver.
"""

from __future__ import annotations

import time

import numpy as np

import cdtsqp
from cdtsqp import dq
from cdtsqp.data import TASKS_DIR

LAMBDA = 1e-4  # λ of H = JᵀJ + λI  [1]
PI2 = np.pi / 2
# modified DH per joint: θ offset, d [m], a [m], α [rad], type (0 = revolute); a of joint 3 is
# +ElbowOffsetY for the left arm, −ElbowOffsetY for the right
_MDH = {"left": [[0, PI2, 0, 0, 0], [0, 0, 0.105, 0, 0.05595], [0, 0, 0.015, 0, 0],
                 [-PI2, PI2, PI2, -PI2, PI2], [0, 0, 0, 0, 0]],
        "right": [[0, PI2, 0, 0, 0], [0, 0, 0.105, 0, 0.05595], [0, 0, -0.015, 0, 0],
                  [-PI2, PI2, PI2, -PI2, PI2], [0, 0, 0, 0, 0]]}
_BASE_Y = {"left": 0.098, "right": -0.098}  # [m]


def _to_dq(x: np.ndarray):
    from dqrobotics import DQ

    return DQ(np.asarray(x, dtype=float))


def _arm(side: str, robot: cdtsqp.Robot, arm: int, home: np.ndarray):
    """A DQ Robotics arm whose effector puts its end on cdtsqp's hand frame."""
    from dqrobotics import DQ, conj, vec8
    from dqrobotics.robot_modeling import DQ_SerialManipulatorMDH

    m = DQ_SerialManipulatorMDH(np.array(_MDH[side], dtype=float))
    m.set_reference_frame(_to_dq(dq.from_rt(np.array([1.0, 0, 0, 0]), np.array([0.0, _BASE_Y[side], 0.100]))))
    m.set_base_frame(m.get_reference_frame())
    cols = slice(0, robot.n1) if arm == 0 else slice(robot.n1, robot.n)
    ours = _to_dq(cdtsqp.arm_poses(robot, home)[arm])
    m.set_effector(conj(m.fkm(home[cols])) * ours)
    return m, cols


def _agreement(robot: cdtsqp.Robot, arms, samples: int = 50) -> float:
    """Largest |coefficient| difference (up to the DQ sign) between DQ Robotics' and cdtsqp's hands."""
    from dqrobotics import vec8

    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(samples):
        theta = rng.uniform(robot.q_min, robot.q_max)
        poses = cdtsqp.arm_poses(robot, theta)
        for i, (m, cols) in enumerate(arms):
            a, b = vec8(m.fkm(theta[cols])), poses[i]
            worst = max(worst, min(np.abs(a - b).max(), np.abs(a + b).max()))
    return float(worst)


class DqRoboticsTray:
    """DQ Robotics' closed-loop episode of the tray task (see the module docstring)."""

    reference = True

    def __init__(self, scenario, arms) -> None:
        from dqrobotics.robot_modeling import DQ_CooperativeDualTaskSpace
        from dqrobotics.solvers import DQ_QuadprogSolver

        self.name = "DQ Robotics CDTS QP (quadprog)"
        self.arms = arms  # the CDTS object keeps raw pointers to the arms: they must outlive it
        self.cdts = DQ_CooperativeDualTaskSpace(arms[0][0], arms[1][0])
        self.solver = DQ_QuadprogSolver()
        t = {task.name: task.target for task in scenario.tasks}
        self.x_a_des, self.d2_des, self.r_r_des = t["tray_pose"], float(np.ravel(t["hands_apart"])[0]), t["mirrored"]
        self.theta, self.dt, self.K = scenario.theta0.copy(), scenario.dt, 0.4
        r = scenario.robot
        n = r.n
        self.A = np.vstack([np.eye(n), -np.eye(n)])
        self.b = np.concatenate([r.v_max, r.v_max])
        self.Aeq = self.beq = None  # no equality rows
        self.lam = LAMBDA * np.eye(n)

    def tick(self, k: int) -> float:
        from dqrobotics import P, rotation, translation, vec4, vec8
        from dqrobotics.robot_modeling import DQ_Kinematics

        t0 = time.perf_counter_ns()
        q = self.theta
        x_r, x_a = self.cdts.relative_pose(q), self.cdts.absolute_pose(q)
        J_r, J_a = self.cdts.relative_pose_jacobian(q), self.cdts.absolute_pose_jacobian(q)
        p_r = vec4(translation(x_r))
        J = np.vstack([J_a, DQ_Kinematics.distance_jacobian(J_r, x_r), DQ_Kinematics.rotation_jacobian(J_r)])
        e = np.concatenate([vec8(x_a) - self.x_a_des, [p_r @ p_r - self.d2_des], vec4(P(x_r)) - self.r_r_des])
        H = J.T @ J + self.lam
        u = self.solver.solve_quadratic_program(H, self.K * (J.T @ e), self.A, self.b, self.Aeq, self.beq)
        self.theta = q + self.dt * np.asarray(u)
        return (time.perf_counter_ns() - t0) * 1e-3


class CdtsqpTray:
    """cdtsqp's episode of the same spec under one of its controllers."""

    reference = False

    def __init__(self, label: str, scenario, controller: str) -> None:
        self.name = f"cdtsqp {label}"
        self.step = scenario.control_step(controller)
        self.theta, self.dt = scenario.theta0.copy(), scenario.dt

    def tick(self, k: int) -> float:
        t0 = time.perf_counter_ns()
        res = self.step(self.theta)
        self.theta = self.theta + self.dt * res.command.qdot
        return (time.perf_counter_ns() - t0) * 1e-3


def episodes() -> tuple[list, float]:
    """cdtsqp's QP-SRI (as shipped and solved every tick) and closed-form SRI, and DQ Robotics', on
    ``tasks/nao_tray.yaml``; and the largest hand-pose difference between the two models."""
    from cdtsqp.control.config import parse_config

    s = cdtsqp.load_scenario(TASKS_DIR / "nao_tray.yaml")
    arms = [_arm("left", s.robot, 0, s.robot.q_home), _arm("right", s.robot, 1, s.robot.q_home)]
    s.spec.controllers["qp-sri-solved"] = parse_config(
        s.spec.controllers["qp-sri"].model_dump(by_alias=True) | {"shortcut": False})
    eps = [CdtsqpTray("QP-SRI, as shipped", s, "qp-sri"), CdtsqpTray("QP-SRI, solved every tick", s, "qp-sri-solved"),
           CdtsqpTray("closed-form SRI", s, "cf-sri"), DqRoboticsTray(s, arms)]
    return eps, _agreement(s.robot, arms)
