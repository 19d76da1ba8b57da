# Joint stops (paper Fig. 6 (b), "the robot movement is hampered by joints reaching their limits"):
# the nao_tray task with targets the arms cannot reach inside their limits. The targets are the
# CDTS of the mirrored configuration
#   L = [0.6, 0.271535, -pi/2, +0.065, 0], R = [0.6, -0.271535, pi/2, -0.065, 0]
# whose elbows are hyperextended 0.1 rad past their straight stop (LElbowRoll ≤ -0.0349,
# RElbowRoll ≥ 0.0349): the tray held 9 cm lower, pitched forward by 0.665 rad, hands 0.318 m
# apart. With all 10 DOF taken by the task there is no other solution nearby.
# Without joint-limit avoidance the closed form drives both ElbowRolls into their stops and
# keeps pushing them there; the QP, whose position bounds know the limits, brings the elbows to
# their limits without ever commanding past them (no stop events) and ends with smaller errors.
# Neither converges: the target is out of reach. Under MuJoCo gravity leans the straightened
# forearms on their stops in both runs (at most 0.04 mrad of soft-stop penetration).
name: nao_tray_stops
description: NAO tray with a target beyond the elbows' straight stops (paper Fig. 6 b)
robot: nao_h25
dt: 0.005          # [s]
duration: 8.0      # [s] the closed form reaches the stops after about 6.8 s (MuJoCo), 5.9 s (kinematic)
initial: {LShoulderPitch: 0.8, LShoulderRoll: 0.1, LElbowRoll: -0.9, RShoulderPitch: 0.8, RShoulderRoll: -0.1, RElbowRoll: 0.9}
tasks:
  - name: tray_pose
    primitive: absolute_pose
    target: {position: [0.168931, 0.0, -0.024520], rpy: [0.0, 0.665, 0.0]}
    gain: 0.4        # K [1/s]
    tolerance: 5.0e-3
  - name: hands_apart
    primitive: relative_distance
    target: {distance: 0.318369}
    gain: 0.4
    tolerance: 1.0e-3   # [m²]
  - name: mirrored
    primitive: relative_orientation
    target: {quaternion: [0.963360328, -0.017421410, 0.0, 0.267644115]}
    gain: 0.4
    tolerance: 5.0e-3
controllers:
  cf-sri:  {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
  qp-sri:  {type: qp, damping: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
simulator: {type: mujoco, timestep: 0.001}
