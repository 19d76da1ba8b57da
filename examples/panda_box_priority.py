"""The dual Panda carries a box: grasp and box pose on the main level, a posture strictly below.

The strict-priority QP solves the posture only in what the main level leaves free (the null
space), with the joint position and velocity limits as hard bounds; the kinematic simulator
integrates q̇ and stops joints at their limits.
"""

import numpy as np

import cdtsqp
from cdtsqp import dq

robot = cdtsqp.load_robot("panda_dual")  # 2 × 7 joints: the redundant case
theta = robot.q_home.copy()
start = cdtsqp.cdts(cdtsqp.arm_poses(robot, theta))

# The box 10 cm up, 5 cm back and turned 0.3 rad about z, in its own frame; the grasp kept.
offset = dq.from_rt(dq.quat_from_rpy(0.0, 0.0, 0.3), np.array([-0.05, 0.0, 0.10]))
tasks = [
    cdtsqp.PrimitiveTask("grasp", "relative_pose", start.x_r, gain=1.0),  # K [1/s]
    cdtsqp.PrimitiveTask("box", "absolute_pose", dq.mul(start.x_a, offset), gain=1.0),
    cdtsqp.PostureTask("posture", robot.q_home, gain=0.5, priority=2),  # secondary: the null space
]
dt = 0.005  # [s]
controller = cdtsqp.QpConfig(damping="sri", priority="strict")
step = cdtsqp.ControlStep(robot, tasks, controller, dt)
sim = cdtsqp.make_simulator(robot, {"type": "kinematic"})
theta = sim.reset(theta)
for _ in range(1600):  # 8 s
    res = step(theta)
    theta = sim.step(res.command.qdot, dt)

for task, err in zip(tasks, res.err_norms):
    print(f"{task.name:8s} priority {task.priority}  final ‖e‖ = {err:.2e} [{task.unit}]")
print("joints at their limits:", int(np.sum(sim.at_stop)))
