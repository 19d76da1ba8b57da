# The paper's physical setup (§IV, Fig. 4–6): the tray's absolute position and the relative and
# absolute orientations (3 + 3 + 3 = 9 of 10 DOF) as the main task; the one DOF left drives
# joint-limit avoidance in the null space, by gradient projection P(−k∇s), s = ½‖Θ − Θ̄‖² (a
# posture task to the range centres at priority 2, docs/design.md §5.2; the paper's law (8) as
# written bursts at these mirrored configurations, see tasks/paper/fig4_physical.yaml).
# λ_DLS = 1e-3 as on the real robot.
# Simulated in MuJoCo: position servos, gravity, 0.5 mrad of joint-encoder noise and a 0.1 kg tray
# carried by the hands (`grasp: carried`: half its mass and inertia fixed to each hand, a third of
# the way to the tray's centre; a rigid weld to both hands would fix the hands' relative translation, which this
# task's null space moves: docs/design.md §6.1).
# The tray is moved relative to where it starts: 3 cm up and pitched -0.1 rad; the relative
# orientation is held at its start value. (3 cm up and 2 cm forward, the earlier target, is out of
# reach within the joint limits: bounded-IK residual 1.05 with σ_min 1e-9, the arms stretched.)
name: nao_tray_physical
description: NAO tray on the physical setup, 9-DOF main task + joint-limit avoidance (paper Fig. 4)
robot: nao_h25
dt: 0.005
duration: 10.0
initial: {LShoulderPitch: 0.8, LShoulderRoll: 0.1, LElbowRoll: -0.9, RShoulderPitch: 0.8, RShoulderRoll: -0.1, RElbowRoll: 0.9}
tasks:
  - name: tray_position
    primitive: absolute_translation
    target: {position: [0.0, 0.0, 0.03], relative: true}
    gain: 0.4
    tolerance: 2.0e-3    # [m]
  - name: tray_level
    primitive: absolute_orientation
    target: {rpy: [0.0, -0.1, 0.0], relative: true}
    gain: 0.4
    tolerance: 5.0e-3
  - name: mirrored
    primitive: relative_orientation
    target: {quaternion: [1.0, 0.0, 0.0, 0.0], relative: true}
    gain: 0.4
    tolerance: 5.0e-3
  - name: joint_centre      # gradient projection P(−0.2 ∇s), s = ½‖Θ − Θ̄‖²
    primitive: posture
    target: {joints: center}
    gain: 0.2
    priority: 2
controllers:
  cf-pinv: {type: closed_form, inversion: pinv}
  cf-tsvd: {type: closed_form, inversion: tsvd, threshold: 1.0e-2}
  cf-dls:  {type: closed_form, inversion: dls, lambda: 1.0e-3}
  cf-sri:  {type: closed_form, inversion: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4}
  qp-dls:  {type: qp, damping: dls, lambda: 1.0e-3, priority: strict}
  qp-sri:  {type: qp, damping: sri, lambda_max: 1.0e-2, mu: 1.0e-2, beta: 1.0e-4, priority: strict}
simulator:
  type: mujoco
  timestep: 0.001
  noise: {std: 5.0e-4}
  seed: 1
  disturbance: {payload: {mass: 0.1, grasp: carried}}    # [kg]; half sizes (0.06, 0.12, 0.005) m
reach: {residual: 5.07e-14, sigma_min: 0.0255, limit_margin: 0.177, reachable: true}   # cdtsqp.scenario.reach
