# Two Pandas swap their hand positions past each other (issue 15): the relative translation goes
# from (0, -0.297, 0) to (0, +0.297, 0.12) m in hand 2's frame while the midpoint and the
# absolute orientation stay (absolute pose, relative: zero change): hand 1 ends where hand 2 was,
# 6 cm higher, and hand 2 where hand 1 was, 6 cm lower. The straight way passes the flanges 6 cm
# apart (centre to centre) where their capsules need 8 cm; the arm_arm constraint (every capsule of
# arm 1 against every capsule of arm 2, d ≥ 3 cm) makes the QP take them round each other.
# (With no height change at all the way round is a tie and the QP stops at the constraint: a
# velocity damper is a local method.) Closed-form controllers ignore the constraint: the summary
# counts the ticks they violate it.
name: panda_swap
description: Dual Panda swaps hand positions; capsule arm-arm constraint keeps 3 cm between the arms
robot: panda_dual
dt: 0.005
duration: 6.0
initial: home
tasks:
  - name: swap
    primitive: relative_translation
    target: {position: [0.0, 0.297, 0.06]}
    gain: 1.5
    tolerance: 1.0e-2
  - name: midpoint
    primitive: absolute_translation
    target: {position: [0.0, 0.0, 0.0], relative: true}
    gain: 1.5
    tolerance: 1.0e-2
  - name: posture
    primitive: posture
    target: {joints: home}
    gain: 0.5
    priority: 2
constraints:
  - name: arms_apart
    kind: arm_arm
    d_safe: 0.03       # [m]
    eta: 20.0          # [1/s] (η dt = 0.1)
    influence: 0.12    # [m]
controllers:
  qp-dls: {type: qp, damping: dls, lambda: 1.0e-2, priority: strict}
  cf-dls: {type: closed_form, inversion: dls, lambda: 1.0e-2}
simulator: {type: kinematic}
