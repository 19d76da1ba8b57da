# Paper Fig. 3 (§IV): the task-priority law (9–10) with the pseudo-inverse / truncated SVD, DLS and
# SRI as the main task's inverse: (a) main-task error, (b) secondary-task error.
# The paper's parameters: main task = the tray's absolute position and the hands' distance
# (3 + 1 DOF), gain K = 0.4 1/s; the absolute and relative orientations form ONE secondary task
# (group "orientation", gain 0.8) that competes in the null space with joint-limit avoidance
# (gain 0.2), blended by χ of eq. (9); dt = 5 ms; λ_DLS = 1e-4; SRI λ_Max = μ = 1e-2, β = 1e-4;
# the truncated SVD drops σ_i < 1e-2 (the same μ as the SRI's singular region).
# What we chose, and why:
# - targets: the tray position and both orientations of the uneven configuration of
#   fig2_dls_vs_sri.yaml, hands 0.3 m apart: reachable within the joint limits, main task far
#   from singular (`reach:` below). The inversions differ only near a singular configuration, so
#   "tsvd is worst" can only be inconclusive here unless σ_min falls below the threshold.
# - secondary_inversion: dls (λ = 1e-2) in every controller: (N_s P)⁺ is the same fixed damped
#   inverse, so the runs differ only by the main task's inversion (docs/design.md §5.2).
# - start: the paper's mirrored grasp (as tasks/nao_tray_priority.yaml). χ weighs joint-limit
#   avoidance and rises smoothly from 0 to 1 as a joint comes within 10 % → 2 % of its range
#   from a limit.
# - duration 15 s.
# `cdtsqp reproduce` adds qp-dls and qp-sri (strict priorities: the QP form of a null-space law).
name: fig3_priority
description: "Paper Fig. 3: priority law (9-10) under pinv, tsvd, DLS and SRI (one fixed secondary DLS); reachable target"
robot: nao_h25
dt: 0.005
duration: 15.0
initial: {LShoulderPitch: 0.8, LShoulderRoll: 0.1, LElbowRoll: -0.9, RShoulderPitch: 0.8, RShoulderRoll: -0.1, RElbowRoll: 0.9}
tasks:
  - name: tray_position
    primitive: absolute_translation
    target: {position: [0.155471, 0.026668, 0.013984]}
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
    target: {quaternion: [0.976861661, -0.17918822, 0.019702667, 0.11508554]}
    gain: 0.8
    priority: 2
    group: orientation
    tolerance: 5.0e-3
  - name: arms
    primitive: relative_orientation
    target: {quaternion: [0.893496388, 0.079581931, -0.441273194, -0.024675656]}
    gain: 0.8
    priority: 2
    group: orientation
    tolerance: 5.0e-3
chi: {type: joint_limit_proximity, near: 0.02, far: 0.1}
controllers:
  cf-pinv: {type: closed_form, inversion: pinv, secondary_inversion: dls, secondary_lambda: 1.0e-2}
  cf-tsvd: {type: closed_form, inversion: tsvd, secondary_inversion: dls, secondary_lambda: 1.0e-2, threshold: 1.0e-2}
  cf-dls:  {type: closed_form, inversion: dls, secondary_inversion: dls, secondary_lambda: 1.0e-2, lambda: 1.0e-4}
  cf-sri:  {type: closed_form, inversion: sri, secondary_inversion: dls, secondary_lambda: 1.0e-2, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
simulator: {type: kinematic}
reach: {residual: 2.37e-06, sigma_min: 0.0606, limit_margin: 0.315, reachable: true}   # cdtsqp.scenario.reach
