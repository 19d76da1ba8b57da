# The NAO carries the tray along a short path: 3 waypoints relative to where the tray starts
# (still; 2 cm forward and 2 cm up at 2 s; 2 cm to the left at 4 s), the tray kept level, each
# segment timed by a minimum-jerk (quintic) profile, at rest at every waypoint. The hands keep
# their distance and their mirrored orientation as at the start: 6 + 1 + 3 = the NAO's 10 joints,
# a square task that passes near singular configurations (σ_min → 0; SRI damps them). cf-sri
# and qp-sri track with the feed-forward of the path's rate (docs/design.md §4.1); the "-noff"
# controllers without it (kinematic: tray position error 1.6 mm RMS with, 5.7 mm without).
name: nao_tray_path
description: NAO carrying the tray along 3 waypoints (quintic timing), with and without feed-forward
robot: nao_h25
dt: 0.005          # [s]
duration: 5.0      # [s]
initial: {LShoulderPitch: 0.8, LShoulderRoll: 0.1, LElbowRoll: -0.9, RShoulderPitch: 0.8, RShoulderRoll: -0.1, RElbowRoll: 0.9}
tasks:
  - name: tray_path
    primitive: absolute_pose
    target:
      relative: true
      timing: quintic
      waypoints:
        - {t: 0.0, position: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
        - {t: 2.0, position: [0.02, 0.0, 0.02], rpy: [0.0, 0.0, 0.0]}
        - {t: 4.0, position: [0.02, 0.02, 0.02], rpy: [0.0, 0.0, 0.0]}
    gain: 2.0          # K [1/s]
    tolerance: 5.0e-3
  - name: hands_apart
    primitive: relative_distance
    target: {distance: 0.23643}   # [m] as at the start
    gain: 2.0
    tolerance: 1.0e-3
  - name: mirrored
    primitive: relative_orientation
    target: {quaternion: [1.0, 0.0, 0.0, 0.0], relative: true}
    gain: 2.0
    tolerance: 5.0e-3
controllers:
  cf-sri:      {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
  cf-sri-noff: {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4, feedforward: false}
  qp-sri:      {type: qp, damping: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
  qp-sri-noff: {type: qp, damping: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4, feedforward: false}
simulator: {type: kinematic}
