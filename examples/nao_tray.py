"""The NAO carries a tray, built entirely in code: a robot, two CDTS tasks, QP-SRI, a loop."""

import cdtsqp
from cdtsqp import dq

robot = cdtsqp.load_robot("nao_h25")  # a shipped robot, by name
theta = robot.q_home.copy()  # Θ [rad], arm 1 (left) then arm 2 (right)
start = cdtsqp.cdts(cdtsqp.arm_poses(robot, theta))  # x1, x2, x_r, x_a at the start

# Targets: the tray (x_a) 3 cm higher and pitched by -0.1 rad, the hands 0.2 m apart.
pitch = dq.quat_from_rpy(0.0, -0.1, 0.0)
tray = dq.from_rt(dq.qmul(pitch, dq.rotation(start.x_a)), dq.translation(start.x_a) + [0.0, 0.0, 0.03])
tasks = [
    cdtsqp.PrimitiveTask("tray", "absolute_pose", tray, gain=2.0),  # K [1/s]
    cdtsqp.PrimitiveTask("hands_apart", "relative_distance", [0.2**2], gain=2.0),  # d² [m²]
]
dt = 0.005  # [s]
step = cdtsqp.ControlStep(robot, tasks, cdtsqp.QpConfig(damping="sri"), dt)

for _ in range(1000):  # 5 s
    res = step(theta)
    theta = theta + dt * res.command.qdot  # kinematic integration (explicit Euler)

for task, err in zip(tasks, res.err_norms):
    print(f"{task.name:12s} final ‖e‖ = {err:.2e} [{task.unit}]")
