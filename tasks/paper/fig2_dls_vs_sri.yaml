# Paper Fig. 2 (§IV): DLS vs SRI on the simulated tray task, error norm over time.
# The paper's task and parameters: absolute pose of the tray, hands 0.3 m apart, mirrored arms
# (8 + 1 + 4 = 13 rows, 6 + 1 + 3 = 10 DOF = all of NAO's arm joints), dt = 5 ms, K = 0.4 1/s,
# λ_DLS = 1e-4, SRI with λ_Max = 1e-2, μ = 1e-2, β = 1e-4. Target: the paper's mirrored pose
# (the CDTS of L = [0.6, 0.271535, -π/2, -0.8, 0], R mirrored), as in tasks/nao_tray.yaml.
# What we chose, and why:
# - start: an UNEVEN grasp (left hand higher and further out than the right). Every
#   mirror-symmetric configuration of this task is exactly singular (σ_min ≈ 1e-17: symmetric joint
#   motions reach only 5 of the 6 symmetric task directions) and a mirrored start with a
#   mirrored target keeps the whole path mirrored, so every inversion then computes the same
#   command and the comparison is empty. From an uneven start the path approaches the singular
#   target configuration from outside the symmetric set, where the inversions differ.
# - duration 15 s: e^(-0.4·15) = 0.25 % of the initial error is left for a perfect law.
# `cdtsqp reproduce` adds qp-dls and qp-sri with the same damping parameters.
name: fig2_dls_vs_sri
description: "Paper Fig. 2: DLS vs SRI, NAO tray (absolute pose + hands 0.3 m apart + mirrored arms) from an uneven grasp"
robot: nao_h25
dt: 0.005          # [s]
duration: 15.0     # [s]
initial: {LShoulderPitch: 0.6, LShoulderRoll: 0.3, LElbowRoll: -0.6, RShoulderPitch: 1.0, RShoulderRoll: -0.1, RElbowRoll: 1.1}
tasks:
  - name: tray_pose
    primitive: absolute_pose
    target: {position: [0.191928, 0.0, 0.067520], rpy: [0.0, -0.2, 0.0]}
    gain: 0.4           # K [1/s]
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
  cf-dls: {type: closed_form, inversion: dls, lambda: 1.0e-4}
  cf-sri: {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
simulator: {type: kinematic}
