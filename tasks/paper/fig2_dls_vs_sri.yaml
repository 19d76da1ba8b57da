# Paper Fig. 2 (§IV): DLS vs SRI on the simulated tray task, error norm over time.
# The paper's task and parameters: absolute pose of the tray, hands 0.3 m apart, relative
# orientation of the arms (8 + 1 + 4 = 13 rows, 10 DOF = all of NAO's arm joints), dt = 5 ms,
# K = 0.4 1/s, λ_DLS = 1e-4, SRI with λ_Max = 1e-2, μ = 1e-2, β = 1e-4.
# What we chose, and why:
# - target: the CDTS of an UNEVEN configuration (Θ* = [0.659, 0.271, -1.778, -0.994, -0.285,
#   1.217, -0.134, 1.351, 0.728, -0.26] rad), hands 0.3 m apart. The paper's mirrored target is
#   exactly singular for this task (see fig2_mirrored_singular.yaml); this one is reachable within
#   the joint limits and not singular (`reach:` below, recomputed by `cdtsqp reproduce`).
# - start: an uneven grasp (left hand higher and further out than the right), off the mirrored set.
# - a λ_DLS sweep (1e-3, 1e-2): with the printed β = λ_DLS = 1e-4, SRI damps every direction at
#   least as much as DLS, so "SRI converges faster" cannot hold direction by direction; it can
#   where λ_DLS is large enough for DLS to damp the directions SRI leaves alone (σ_i ≥ μ or
#   not the σ_min direction).
# - duration 15 s: e^(-0.4·15) = 0.25 % of the initial error is left for a perfect law.
# `cdtsqp reproduce` adds qp-sri (same damping, the QP solved on every tick: shortcut off).
name: fig2_dls_vs_sri
description: "Paper Fig. 2: DLS vs SRI (and a λ_DLS sweep), NAO tray task to a reachable, non-singular target"
robot: nao_h25
dt: 0.005          # [s]
duration: 15.0     # [s]
initial: {LShoulderPitch: 0.6, LShoulderRoll: 0.3, LElbowRoll: -0.6, RShoulderPitch: 1.0, RShoulderRoll: -0.1, RElbowRoll: 1.1}
tasks:
  - name: tray_pose
    primitive: absolute_pose
    target: {position: [0.155471, 0.026668, 0.013984], quaternion: [0.976861661, -0.17918822, 0.019702667, 0.11508554]}
    gain: 0.4           # K [1/s]
    tolerance: 5.0e-3   # invariant error norm: ≈ 0.6° or 1 cm
  - name: hands_apart
    primitive: relative_distance
    target: {distance: 0.3}
    gain: 0.4
    tolerance: 1.0e-3   # [m²]: ≈ 1.7 mm at 0.3 m
  - name: arms
    primitive: relative_orientation
    target: {quaternion: [0.893496388, 0.079581931, -0.441273194, -0.024675656]}
    gain: 0.4
    tolerance: 5.0e-3
controllers:
  cf-dls: {type: closed_form, inversion: dls, lambda: 1.0e-4}
  cf-sri: {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
  cf-dls-l1e-3: {type: closed_form, inversion: dls, lambda: 1.0e-3}
  cf-dls-l1e-2: {type: closed_form, inversion: dls, lambda: 1.0e-2}
simulator: {type: kinematic}
reach: {residual: 1.6e-14, sigma_min: 0.00528, limit_margin: 0.22, reachable: true}   # cdtsqp.scenario.reach
