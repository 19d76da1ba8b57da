# Paper Fig. 5–6 (§IV): SRI with and without joint-limit avoidance in the null space: error norm
# (Fig. 5) and the joints against their limits (Fig. 6). The paper's parameters: the physical
# setup's 9-DOF main task (absolute position, relative and absolute orientations, K = 0.4 1/s),
# joint-limit avoidance ½‖Θ − Θ̄‖² with gain 0.2 in the one-DOF null space, law (8); SRI with
# λ_Max = μ = 1e-2, β = 1e-4; dt = 5 ms.
# This file is the run WITH avoidance; `cdtsqp reproduce` also runs it with the joint_limits
# task removed (controllers suffixed "-nojla") and adds qp-sri (hard limits) to both.
# What we chose, and why:
# - target: the tray pushed 22 cm forward, at the torso point's height and tilted 0.3 rad toward
#   the robot (pitch +0.3), arms mirrored. Without avoidance the minimum-norm motion drives
#   both ElbowYaw joints onto their stops (the paper: "two joints reached their limits").
# - simulator: MuJoCo as in Fig. 4 (servos, gravity, stops, 0.5 mrad encoder noise, seed 1),
#   without the push, so the only difference between the two runs is the null-space task.
# - start: the paper's mirrored grasp; duration 15 s.
name: fig5_6_joint_limits
description: "Paper Fig. 5-6: SRI with and without null-space joint-limit avoidance; a target that drives two joints onto their stops"
robot: nao_h25
dt: 0.005
duration: 15.0
initial: {LShoulderPitch: 0.8, LShoulderRoll: 0.1, LElbowRoll: -0.9, RShoulderPitch: 0.8, RShoulderRoll: -0.1, RElbowRoll: 0.9}
tasks:
  - name: tray_position
    primitive: absolute_translation
    target: {position: [0.22, 0.0, 0.0]}
    gain: 0.4
    tolerance: 2.0e-3    # [m]
  - name: tray_level
    primitive: absolute_orientation
    target: {rpy: [0.0, 0.3, 0.0]}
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
  cf-sri: {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
simulator:
  type: mujoco
  timestep: 0.001
  noise: {std: 5.0e-4}
  seed: 1
