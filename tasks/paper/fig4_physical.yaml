# Paper Fig. 4 (§IV): the physical setup, (a) error norm and (b) σ_min for the truncated SVD,
# DLS and SRI. The paper's parameters: main task = the tray's absolute position and the
# relative and absolute orientations (3 + 3 + 3 = 9 of 10 DOF), K = 0.4 1/s; the one DOF left
# drives joint-limit avoidance (gain 0.2) in the null space; dt = 5 ms; λ_DLS = 1e-3 (the
# physical robot's value); SRI λ_Max = μ = 1e-2, β = 1e-4; tsvd threshold 1e-2.
# What we chose, and why:
# - joint-limit avoidance by gradient projection P(−k∇s), s = ½‖Θ − Θ̄‖² (Liégeois, the form the
#   paper cites): a posture task to the range centres at priority 2 is exactly that under every
#   law, the strict QP included (docs/design.md §5.2). `cdtsqp reproduce` also runs cf-sri with
#   the paper's law (8) as written (a joint_limits task, z = (N_s P)⁺ r with one fixed DLS) and
#   reports it as measured: at mirrored configurations N_s P → 0 and that step bursts.
# - "physical": MuJoCo with NAO's position servos, gravity, soft joint stops, 0.5 mrad of
#   Gaussian encoder noise (seeds 1–5), a 1 N downward push on the left wrist from 3 s to 3.5 s and
#   a 0.1 kg tray (12 × 24 × 1 cm) carried by the hands: `grasp: carried`, half of its mass and
#   inertia fixed to each hand a third of the way to the tray's centre (the end force m g / 2 and
#   moment m g L / 12 of a tray clamped in both hands), so the wrists carry its weight and inertia.
# - not a rigid weld to both hands (`grasp: rigid`): that closes the chain (10 − 6 = 4 DOF left)
#   and fixes the hands' relative pose, which this 9-DOF task and its null space move (the
#   joint-centre step spreads the hands from 23.7 to 30 cm). Measured: nothing converges rigid;
#   a soft weld at hand 2 (MuJoCo solref time constant 0.1 / 0.2 s) leaves the relative
#   orientation at 12.7 / 3.9× its tolerance; a palm sliding along the hands' line fails (7.3×)
#   because the start's relative orientation is 0.17 rad from the target's (docs/design.md §6.1).
# - start and targets: the paper's mirrored grasp and mirrored target pose; reachable, σ_min 0.02
#   at the bounded-IK solution (`reach:`).
# - duration 12 s.
# `cdtsqp reproduce` adds qp-sri (strict priorities).
name: fig4_physical
description: "Paper Fig. 4: the physical setup in MuJoCo (servos, gravity, noise, a push, a 0.1 kg tray), tsvd vs DLS vs SRI, gradient-projection joint-limit avoidance"
robot: nao_h25
dt: 0.005
duration: 12.0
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
  - name: joint_centre      # gradient projection P(−0.2 ∇s), s = ½‖Θ − Θ̄‖²
    primitive: posture
    target: {joints: center}
    gain: 0.2
    priority: 2
controllers:
  cf-tsvd: {type: closed_form, inversion: tsvd, threshold: 1.0e-2, secondary_inversion: dls, secondary_lambda: 1.0e-2}
  cf-dls:  {type: closed_form, inversion: dls, lambda: 1.0e-3, secondary_inversion: dls, secondary_lambda: 1.0e-2}
  cf-sri:  {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4, secondary_inversion: dls, secondary_lambda: 1.0e-2}
simulator:
  type: mujoco
  timestep: 0.001
  noise: {std: 5.0e-4}
  seed: 1
  disturbance:
    push: {body: l_wrist, force: [0.0, 0.0, -1.0], start: 3.0, duration: 0.5}
    payload: {mass: 0.1, grasp: carried}    # [kg]; half sizes (0.06, 0.12, 0.005) m
reach: {residual: 5.13e-14, sigma_min: 0.0205, limit_margin: 0.0767, reachable: true}   # cdtsqp.scenario.reach
