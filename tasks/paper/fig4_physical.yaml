# Paper Fig. 4 (§IV): the physical setup, (a) error norm and (b) σ_min for the truncated SVD,
# DLS and SRI. The paper's parameters: main task = the tray's absolute position and the
# relative and absolute orientations (3 + 3 + 3 = 9 of 10 DOF), K = 0.4 1/s; the one DOF left
# drives joint-limit avoidance (gain 0.2) in the null space, law (8); dt = 5 ms; λ_DLS = 1e-3
# (the physical robot's value); SRI λ_Max = μ = 1e-2, β = 1e-4; tsvd threshold 1e-2.
# What we chose, and why:
# - "physical": MuJoCo with NAO's position servos, gravity, soft joint stops, 0.5 mrad of
#   Gaussian encoder noise (seed 1) and a 1 N downward push on the left wrist from 3 s to 3.5 s
#   (someone bumps the tray), standing in for the real robot's disturbances.
# - no welded payload: a tray welded to both hands fixes the relative pose, i.e. the very DOF
#   (the hands' distance) the null-space joint-limit task moves; the two would fight.
# - start and targets: the paper's mirrored grasp and mirrored target pose (tasks/nao_tray.yaml);
#   the noise and the push break the symmetry as on the real robot.
# - duration 15 s.
# `cdtsqp reproduce` adds qp-dls and qp-sri (strict priorities).
name: fig4_physical
description: "Paper Fig. 4: the physical setup in MuJoCo (servos, gravity, noise, a push), tsvd vs DLS vs SRI, joint-limit avoidance in the null space"
robot: nao_h25
dt: 0.005
duration: 15.0
initial: {LShoulderPitch: 0.8, LShoulderRoll: 0.1, LElbowRoll: -0.9, RShoulderPitch: 0.8, RShoulderRoll: -0.1, RElbowRoll: 0.9}
tasks:
  - name: tray_position
    primitive: absolute_translation
    target: {position: [0.191928, 0.0, 0.067520]}
    gain: 0.4
    tolerance: 2.0e-3    # [m]
  - name: tray_level
    primitive: absolute_orientation
    target: {rpy: [0.0, -0.2, 0.0]}
    gain: 0.4
    tolerance: 5.0e-3
  - name: mirrored
    primitive: relative_orientation
    target: {quaternion: [0.963360308, 0.192402495, 0.0, 0.186864112]}
    gain: 0.4
    tolerance: 5.0e-3
  - name: joint_limits
    primitive: joint_limits
    gain: 0.2
    priority: 2
controllers:
  cf-tsvd: {type: closed_form, inversion: tsvd, threshold: 1.0e-2}
  cf-dls:  {type: closed_form, inversion: dls, lambda: 1.0e-3}
  cf-sri:  {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
simulator:
  type: mujoco
  timestep: 0.001
  noise: {std: 5.0e-4}
  seed: 1
  disturbance: {push: {body: l_wrist, force: [0.0, 0.0, -1.0], start: 3.0, duration: 0.5}}
