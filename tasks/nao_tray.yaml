# The paper's simulation (§IV, Fig. 2): NAO H25 carrying a tray with both hands.
# Main task: the absolute pose of the tray (x_a), the hands 0.3 m apart (relative distance) and
# mirrored arms (relative orientation); 8 + 1 + 4 = 13 rows, 6 + 1 + 3 = 10 DOF = all 10 joints.
# Start: a mirrored grasp between the "waiter" pose and the target (hands 0.24 m apart).
# Every mirror-symmetric configuration of this task is singular (σ_min = 0: symmetric joint
# motions can reach only 5 of the 6 symmetric task directions), which is what the singularity-
# robust inversions are for. With K = 0.4 1/s the errors decay as e^(-0.4 t): 98 % in 10 s.
# Targets: the CDTS of the mirrored configuration
#   L = [0.6, 0.271535, -pi/2, -0.8, 0], R = [0.6, -0.271535, pi/2, 0.8, 0]
# (hands 0.3 m apart, tray raised 5.6 cm and pitched by -0.2 rad), so the task is reachable.
name: nao_tray
description: NAO tray, absolute pose + relative distance 0.3 m + mirrored arms (paper Fig. 2)
robot: nao_h25
dt: 0.005          # [s]
duration: 10.0     # [s]
initial: {LShoulderPitch: 0.8, LShoulderRoll: 0.1, LElbowRoll: -0.9, RShoulderPitch: 0.8, RShoulderRoll: -0.1, RElbowRoll: 0.9}
tasks:
  - name: tray_pose
    primitive: absolute_pose
    target: {position: [0.191928, 0.0, 0.067520], rpy: [0.0, -0.2, 0.0]}
    gain: 0.4        # K [1/s]
    tolerance: 5.0e-3   # invariant error norm: ≈ 0.6° or 1 cm
  - name: hands_apart
    primitive: relative_distance
    target: {distance: 0.3}
    gain: 0.4
    tolerance: 1.0e-3   # [m²]: ≈ 1.7 mm at 0.3 m
  - name: mirrored
    primitive: relative_orientation
    target: {quaternion: [0.963360308, 0.192402495, 0.0, 0.186864112]}
    gain: 0.4
    tolerance: 5.0e-3
controllers:
  cf-pinv: {type: closed_form, inversion: pinv}
  cf-tsvd: {type: closed_form, inversion: tsvd, threshold: 1.0e-2}
  cf-dls:  {type: closed_form, inversion: dls, lambda: 1.0e-4}
  cf-sri:  {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
  qp-dls:  {type: qp, damping: dls, lambda: 1.0e-4}
  qp-sri:  {type: qp, damping: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
simulator: {type: kinematic}
