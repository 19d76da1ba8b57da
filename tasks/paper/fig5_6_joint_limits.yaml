# Paper Fig. 5–6 (§IV): SRI with and without joint-limit avoidance in the null space: error norm
# (Fig. 5) and the joints against their limits (Fig. 6). The paper's parameters: the physical
# setup's 9-DOF main task (absolute position, relative and absolute orientations, K = 0.4 1/s),
# joint-limit avoidance s = ½‖Θ − Θ̄‖² with gain 0.2 in the one-DOF null space; SRI with
# λ_Max = μ = 1e-2, β = 1e-4; dt = 5 ms.
# This file is the run WITH avoidance (gradient projection P(−k∇s): a posture task to the range
# centres at priority 2, docs/design.md §5.2); `cdtsqp reproduce` also runs it with that task
# removed (suffix "-nojla") and with the paper's law (8) as written (suffix "-law8"), and adds
# qp-sri (hard limits).
# What we chose, and why:
# - target and start: found by search so that the minimum-norm path (law 7, no avoidance) runs
#   RShoulderRoll and RElbowYaw onto their stops, while a solution inside the limits exists: the
#   target is the CDTS of Θ* = [1.43, -0.111, -1.115, -1.15, -0.19, 0.743, 0.184, 2.046, 0.671,
#   0.549] rad (0.04 rad inside RElbowYaw's limit; the bounded IK, `reach:`, finds one 0.15 rad
#   inside every limit). The start is an uneven grasp, off the mirrored set where the null-space
#   leverage of the joint-limit gradient vanishes (docs/design.md §5.2).
# - simulator: MuJoCo as in Fig. 4 (servos, gravity, soft stops, 0.5 mrad noise, seeds 1–5),
#   without the push, so the only difference between the runs is the null-space task.
# - duration 16 s.
name: fig5_6_joint_limits
description: "Paper Fig. 5-6: SRI with and without null-space joint-limit avoidance; a target whose minimum-norm path runs two joints onto their stops"
robot: nao_h25
dt: 0.005
duration: 16.0
initial: {LShoulderPitch: 1.163, LShoulderRoll: -0.049, LElbowYaw: -1.276, LElbowRoll: -0.824, LWristYaw: 0.384,
          RShoulderPitch: 0.531, RShoulderRoll: 0.214, RElbowYaw: 1.789, RElbowRoll: 0.954, RWristYaw: 0.167}
tasks:
  - name: tray_position
    primitive: absolute_translation
    target: {position: [0.149925, -0.031546, -0.004074]}
    gain: 0.4
    tolerance: 2.0e-03
  - name: tray_level
    primitive: absolute_orientation
    target: {quaternion: [0.95826618, 0.2140866, 0.092383634, -0.165402903]}
    gain: 0.4
    tolerance: 5.0e-03
  - name: arms
    primitive: relative_orientation
    target: {quaternion: [0.818921629, -0.54770722, -0.01984602, -0.17026539]}
    gain: 0.4
    tolerance: 5.0e-03
  - name: joint_centre      # gradient projection P(−0.2 ∇s), s = ½‖Θ − Θ̄‖²
    primitive: posture
    target: {joints: center}
    gain: 0.2
    priority: 2
controllers:
  cf-sri: {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4, secondary_inversion: dls, secondary_lambda: 1.0e-2}
simulator:
  type: mujoco
  timestep: 0.001
  noise: {std: 5.0e-4}
  seed: 1
reach: {residual: 1.06e-13, sigma_min: 0.0174, limit_margin: 0.151, reachable: true}   # cdtsqp.scenario.reach
