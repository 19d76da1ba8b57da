# The paper's task-priority experiment (§IV, Fig. 3): the main task is the tray's absolute
# position and the hands' distance (3 + 1 DOF); the absolute and relative orientations are ONE
# secondary task (group "orientation", gain 0.8) that competes in the null space with joint-limit
# avoidance (gain 0.2), blended by χ per eq. (9): χ weighs joint-limit avoidance and rises
# smoothly from 0 to 1 as a joint comes within 10 % → 2 % of its range from a limit.
# Same start and targets as nao_tray.yaml.
name: nao_tray_priority
description: NAO tray, priority law (9) with orientation and joint-limit secondary tasks (paper Fig. 3)
robot: nao_h25
dt: 0.005
duration: 10.0
initial: {LShoulderPitch: 0.8, LShoulderRoll: 0.1, LElbowRoll: -0.9, RShoulderPitch: 0.8, RShoulderRoll: -0.1, RElbowRoll: 0.9}
tasks:
  - name: tray_position
    primitive: absolute_translation
    target: {position: [0.191928, 0.0, 0.067520]}
    gain: 0.4
    tolerance: 2.0e-3    # [m]
  - name: hands_apart
    primitive: relative_distance
    target: {distance: 0.3}
    gain: 0.4
    tolerance: 1.0e-3    # [m²]
  - name: joint_limits
    primitive: joint_limits
    gain: 0.2
    priority: 2
  - name: tray_level
    primitive: absolute_orientation
    target: {rpy: [0.0, -0.2, 0.0]}
    gain: 0.8
    priority: 2
    group: orientation
    tolerance: 5.0e-3
  - name: mirrored
    primitive: relative_orientation
    target: {quaternion: [0.963360308, 0.192402495, 0.0, 0.186864112]}
    gain: 0.8
    priority: 2
    group: orientation
    tolerance: 5.0e-3
chi: {type: joint_limit_proximity, near: 0.02, far: 0.1}
controllers:
  cf-pinv: {type: closed_form, inversion: pinv}
  cf-tsvd: {type: closed_form, inversion: tsvd, threshold: 1.0e-2}
  cf-dls:  {type: closed_form, inversion: dls, lambda: 1.0e-4}
  cf-sri:  {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
  qp-dls:  {type: qp, damping: dls, lambda: 1.0e-4, priority: strict}
  qp-sri:  {type: qp, damping: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4, priority: strict}
simulator: {type: kinematic}
