# Paper Fig. 3 (§IV): the task-priority law (9–10) with the pseudo-inverse / truncated SVD, DLS and
# SRI as the main task's inverse: (a) main-task error, (b) secondary-task error.
# The paper's parameters: main task = the tray's absolute position and the hands' distance
# (3 + 1 DOF), gain K = 0.4 1/s; the absolute and relative orientations form ONE secondary task
# (group "orientation", gain 0.8) that competes in the null space with joint-limit avoidance
# (gain 0.2), blended by χ of eq. (9); dt = 5 ms; λ_DLS = 1e-4; SRI λ_Max = μ = 1e-2, β = 1e-4;
# the truncated SVD drops σ_i < 1e-2 (the same μ as the SRI's singular region).
# What we chose, and why:
# - target: the tray held out at arm's length (0.215 m in front of the torso, at shoulder
#   height 0.10 m, hands 0.3 m apart): the 4-DOF main task is well conditioned almost everywhere
#   (σ_min 0.02–0.07 on random configurations) and the inversions only differ near a singular
#   configuration, here the stretched-arm boundary of the workspace, where σ_min falls below
#   the truncation threshold.
# - start: the paper's mirrored grasp (as tasks/nao_tray_priority.yaml); orientation targets as
#   in Fig. 2. χ weighs joint-limit avoidance and rises smoothly from 0 to 1 as a joint comes
#   within 10 % → 2 % of its range from a limit.
# - duration 15 s.
# `cdtsqp reproduce` adds qp-dls and qp-sri (strict priorities: the QP form of a null-space law).
name: fig3_priority
description: "Paper Fig. 3: priority law (9-10) under pinv, tsvd, DLS and SRI; tray held at arm's length"
robot: nao_h25
dt: 0.005
duration: 15.0
initial: {LShoulderPitch: 0.8, LShoulderRoll: 0.1, LElbowRoll: -0.9, RShoulderPitch: 0.8, RShoulderRoll: -0.1, RElbowRoll: 0.9}
tasks:
  - name: tray_position
    primitive: absolute_translation
    target: {position: [0.215, 0.0, 0.10]}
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
simulator: {type: kinematic}
