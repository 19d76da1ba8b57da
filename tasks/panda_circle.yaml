# Moving the box along a periodic path: the dual Panda keeps its grasp (relative pose as at the
# start) and moves the box (absolute pose) on a circle of radius 5 cm (10 cm across) in the
# horizontal plane, one turn every 2 s (0.5 Hz, 0.157 m/s), the orientation held. The circle
# starts where the box is. A posture task toward home uses the 2 DOF left (priority 2).
# qp-sri tracks with the feed-forward of the path's rate (docs/design.md §4.1); qp-sri-noff
# without it, so it lags by about ‖ḣ_des‖/K.
name: panda_circle
description: Dual Panda moving a box on a 10 cm circle at 0.5 Hz, with and without feed-forward
robot: panda_dual
dt: 0.005
duration: 4.0
initial: home
tasks:
  - name: grasp
    primitive: relative_pose
    target: {position: [0.0, 0.0, 0.0], quaternion: [1.0, 0.0, 0.0, 0.0], relative: true}
    gain: 10.0
    tolerance: 1.0e-3
  - name: box_circle
    primitive: absolute_pose
    target:
      relative: true
      circle: {radius: 0.05, period: 2.0, normal: [0.0, 0.0, 1.0]}
    gain: 10.0
    tolerance: 1.0e-3
  - name: posture
    primitive: posture
    target: {joints: home}
    gain: 0.5
    priority: 2
controllers:
  qp-sri:      {type: qp, damping: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4, priority: strict}
  qp-sri-noff: {type: qp, damping: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4, priority: strict,
                feedforward: false}
  cf-sri:      {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
simulator: {type: kinematic}
settle: 1.0          # [s] tracking metrics after the first second
