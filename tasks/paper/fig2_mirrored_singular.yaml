# A true singularity, kept to show what the inversions do there (not a test of the paper's Fig. 2
# claims; fig2_dls_vs_sri.yaml is). The paper's simulated tray task (absolute pose, hands 0.3 m
# apart, mirrored arms: 8 + 1 + 4 = 13 rows, 10 DOF) driven to the CDTS of a MIRRORED configuration,
# which is exactly singular for this task: symmetric joint motions reach only 5 of the 6 symmetric
# task directions (σ_min ≈ 0 at every bounded-IK solution found, `reach:` below). The run ends in the
# singularity by design. `cdtsqp reproduce` checks that the pseudo-inverse's command grows without
# bound there while tsvd, DLS and SRI stay bounded (row "S").
name: fig2_mirrored_singular
description: "A true singularity: the tray task driven to a mirrored target (exactly singular); pinv vs tsvd, DLS, SRI"
robot: nao_h25
dt: 0.005          # [s]
duration: 8.0      # [s]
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
  cf-pinv: {type: closed_form, inversion: pinv}
  cf-tsvd: {type: closed_form, inversion: tsvd, threshold: 1.0e-2}
  cf-dls: {type: closed_form, inversion: dls, lambda: 1.0e-4}
  cf-sri: {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
simulator: {type: kinematic}
reach: {residual: 1.35e-05, sigma_min: 7.93e-10, limit_margin: 0.515, reachable: true}   # cdtsqp.scenario.reach
