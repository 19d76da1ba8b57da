# The redundant case: two Franka Panda arms (2 × 7 DOF) carrying a box between their tool points.
# Main task: keep the grasp (relative pose as at the start) and move the box (absolute pose:
# 10 cm up, 5 cm toward the robots' front and 0.3 rad about the vertical), 6 + 6 = 12 of 14 DOF.
# A posture task toward home uses the 2 DOF left (priority 2: the null space / a lower QP level).
name: tiago_pro_box
description: Dual Panda carrying a box, relative pose + absolute pose + posture (redundant)
robot: tiago_pro
dt: 0.005
duration: 8.0
initial: home
tasks:
  - name: grasp
    primitive: relative_pose
    target: {position: [0.0, 0.0, 0.0], quaternion: [1.0, 0.0, 0.0, 0.0], relative: true}
    gain: 1.0
    tolerance: 1.0e-3
  - name: box_pose
    primitive: absolute_pose
    target: {position: [-0.05, 0.0, 0.10], rpy: [0.0, 0.0, 0.3], relative: true}
    gain: 1.0
    tolerance: 1.0e-3
  - name: posture
    primitive: posture
    target: {joints: home}
    gain: 0.5
    priority: 2          # an objective (no tolerance): not part of the convergence verdict
controllers:
  cf-pinv: {type: closed_form, inversion: pinv}
  cf-tsvd: {type: closed_form, inversion: tsvd, threshold: 1.0e-2}
  cf-dls:  {type: closed_form, inversion: dls, lambda: 1.0e-2}
  cf-sri:  {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
  qp-dls:  {type: qp, damping: dls, lambda: 1.0e-2, priority: strict}
  qp-sri:  {type: qp, damping: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4, priority: strict}
simulator: {type: mujoco, timestep: 0.001, disturbance: {payload: {mass: 0.5, size: [0.05, 0.12, 0.01]}}}
