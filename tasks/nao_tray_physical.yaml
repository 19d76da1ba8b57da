# The paper's physical setup (§IV, Fig. 4–6): the tray's absolute position and the relative and
# absolute orientations (3 + 3 + 3 = 9 of 10 DOF) as the main task; the one DOF left drives
# joint-limit avoidance in the null space (law (8)). λ_DLS = 1e-3 as on the real robot.
# Simulated in MuJoCo: position servos, gravity, a 0.1 kg tray welded between the hands and
# 0.5 mrad of joint-encoder noise stand in for the paper's "real-world disturbances".
# The welded tray fixes the hands' relative pose, so the relative orientation is held at its start
# value and the tray is moved relative to where it starts: 3 cm up, 2 cm forward, pitched -0.1 rad.
name: nao_tray_physical
description: NAO tray on the physical setup, 9-DOF main task + joint-limit avoidance (paper Fig. 4)
robot: nao_h25
dt: 0.005
duration: 10.0
initial: {LShoulderPitch: 0.8, LShoulderRoll: 0.1, LElbowRoll: -0.9, RShoulderPitch: 0.8, RShoulderRoll: -0.1, RElbowRoll: 0.9}
tasks:
  - name: tray_position
    primitive: absolute_translation
    target: {position: [0.02, 0.0, 0.03], relative: true}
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
  - name: joint_limits
    primitive: joint_limits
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
  disturbance: {payload: {mass: 0.1}}
