# The NAO lowers the tray onto a table (issue 15). The table top is the plane z = -0.02 m (torso
# frame = world). The tray target (absolute pose, 3 cm above the table top) is reachable, but
# there the hands' capsules (r = 3.25 cm) would reach 2.25 cm below the hand point, through the
# table top. Two constraints hold: every capsule of both arms stays 5 mm above the table
# (arm_scene: the end spheres of each capsule against the plane), and the tray point (the
# midpoint of the hands, absolute_position) stays 3.5 cm above it. The QP stops with the tray
# resting above the table (the tray task does not converge: the constraint wins, as it should);
# the closed form reaches the target through the table, and its summary counts the violations.
name: nao_tray_table
description: NAO lowers the tray onto a table plane; arm-table and tray-height constraints
robot: nao_h25
dt: 0.005
duration: 4.0
initial: {LShoulderPitch: 0.7, RShoulderPitch: 0.7}   # the tray 3 cm higher than at home
tasks:
  - name: tray_pose
    primitive: absolute_pose
    target: {position: [0.17, 0.0, 0.01], rpy: [0.0, 0.0, 0.0]}
    gain: 2.0
    tolerance: 5.0e-3
  - name: hands_apart
    primitive: relative_distance
    target: {distance: 0.2}
    gain: 2.0
    tolerance: 1.0e-3
  - name: mirrored
    primitive: relative_orientation
    target: {quaternion: [1.0, 0.0, 0.0, 0.0]}
    gain: 2.0
    tolerance: 5.0e-3
constraints:
  - name: arms_above_table
    kind: arm_scene
    planes: [{normal: [0, 0, 1], offset: -0.02}]   # the table top, free side up [m]
    d_safe: 0.005      # [m]
    eta: 20.0          # [1/s]
    influence: 0.05    # [m]
  - name: tray_above_table
    kind: absolute_position
    planes: [{normal: [0, 0, 1], offset: 0.015}]   # p_a ≥ -0.02 + 0.035 m
    eta: 20.0
    influence: 0.05
controllers:
  qp-dls: {type: qp, damping: dls, lambda: 1.0e-3}
  cf-dls: {type: closed_form, inversion: dls, lambda: 1.0e-3}
simulator: {type: kinematic}
