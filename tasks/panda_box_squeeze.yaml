# A target that would squeeze the box (issue 15). The dual Panda holds a box 0.297 m wide between
# its tool points (as in panda_box.yaml) and is asked to move it 10 cm up and, by mistake, to
# bring the hands 10 cm closer (relative pose target: hand 1 0.1 m nearer hand 2). The
# relative_distance constraint keeps 0.28 m ≤ ‖p_r‖ ≤ 0.32 m (the box may be pressed 1.7 cm,
# never crushed or dropped): the QP moves the box and stops the squeeze at 0.28 m; the closed
# form crushes it to 0.197 m, and its summary counts the violating ticks.
name: panda_box_squeeze
description: Dual Panda asked to squeeze the box it carries; relative-distance bound 0.28-0.32 m holds
robot: panda_dual
dt: 0.005
duration: 4.0
initial: home
tasks:
  - name: grasp
    primitive: relative_pose
    target: {position: [0.0, 0.1, 0.0], quaternion: [1.0, 0.0, 0.0, 0.0], relative: true}
    gain: 2.0
    tolerance: 1.0e-3
  - name: box_pose
    primitive: absolute_pose
    target: {position: [0.0, 0.0, 0.10], rpy: [0.0, 0.0, 0.0], relative: true}
    gain: 2.0
    tolerance: 1.0e-3
  - name: posture
    primitive: posture
    target: {joints: home}
    gain: 0.5
    priority: 2
constraints:
  - name: box_width
    kind: relative_distance
    min: 0.28          # [m]
    max: 0.32          # [m]
    eta: 20.0          # [1/s]
    influence: 0.01    # [m]
controllers:
  qp-dls: {type: qp, damping: dls, lambda: 1.0e-2, priority: strict}
  cf-dls: {type: closed_form, inversion: dls, lambda: 1.0e-2}
simulator: {type: kinematic}
