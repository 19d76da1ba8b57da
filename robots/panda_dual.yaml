# Two Franka Emika Panda arms, 0.6 m apart and facing each other (model: panda_dual.xml, written
# from the published modified-DH table and limits; link inertias are estimates).
name: panda_dual
description: Two Franka Panda arms (7 DOF each) 0.6 m apart facing each other, from the published DH table
model: panda_dual.xml

arms:
  - name: arm1            # base at (0, -0.3, 0), rotated +pi/2 about z
    joints: [arm1_joint1, arm1_joint2, arm1_joint3, arm1_joint4, arm1_joint5, arm1_joint6, arm1_joint7]
    end_effector: arm1_tool   # flange point (0.107 m along the flange z), no hand / TCP offset
  - name: arm2            # base at (0, +0.3, 0), rotated -pi/2 about z
    joints: [arm2_joint1, arm2_joint2, arm2_joint3, arm2_joint4, arm2_joint5, arm2_joint6, arm2_joint7]
    end_effector: arm2_tool

# Home [rad], Θ order (arm 1 then arm 2; arm 2 is the mirror image of arm 1). The flanges face
# each other (arm 1's z toward +y, arm 2's toward -y) with the tool points at
# (0.4987, -0.1485, 0.3978) and (0.4987, +0.1485, 0.3978) m, 0.297 m apart, in front of the bases.
# Every joint is >= 0.8 rad inside its limits; the smallest singular value of each arm's 6x7
# flange Jacobian is 0.23. Both tool frames have the world orientation here.
home: [-1.39, 0.03, -0.08, -2.26, 1.64, 1.64, 0.86,
        1.39, 0.03, 0.08, -2.26, -1.64, 1.64, -0.86]

limits:
  # Position limits come from the MJCF ranges (Franka's published ones). MJCF has no velocity
  # limits, so they are given here (Franka's published maxima) [rad/s].
  velocity:
    arm1_joint1: 2.1750
    arm1_joint2: 2.1750
    arm1_joint3: 2.1750
    arm1_joint4: 2.1750
    arm1_joint5: 2.6100
    arm1_joint6: 2.6100
    arm1_joint7: 2.6100
    arm2_joint1: 2.1750
    arm2_joint2: 2.1750
    arm2_joint3: 2.1750
    arm2_joint4: 2.1750
    arm2_joint5: 2.6100
    arm2_joint6: 2.6100
    arm2_joint7: 2.6100

# For the MuJoCo simulator: position servos. forcerange = Franka's published joint torque limits
# (87 N·m for joints 1-4, 12 N·m for 5-7). kp [N·m/rad] keeps the gravity sag at home near
# 0.02 rad (with the estimated masses); the fastest closed-loop mode is about 380 rad/s
# (omega*dt = 0.76 at dt = 2 ms). kv [N·m·s/rad] is about critical damping at home.
actuation:
  type: position
  kp: {arm1_joint1: 1000, arm1_joint2: 1000, arm1_joint3: 600, arm1_joint4: 600,
       arm1_joint5: 150, arm1_joint6: 150, arm1_joint7: 50,
       arm2_joint1: 1000, arm2_joint2: 1000, arm2_joint3: 600, arm2_joint4: 600,
       arm2_joint5: 150, arm2_joint6: 150, arm2_joint7: 50}
  kv: {arm1_joint1: 56, arm1_joint2: 74, arm1_joint3: 42, arm1_joint4: 37,
       arm1_joint5: 2.1, arm1_joint6: 2.4, arm1_joint7: 0.27,
       arm2_joint1: 56, arm2_joint2: 74, arm2_joint3: 42, arm2_joint4: 37,
       arm2_joint5: 2.1, arm2_joint6: 2.4, arm2_joint7: 0.27}
  forcerange: {arm1_joint1: 87, arm1_joint2: 87, arm1_joint3: 87, arm1_joint4: 87,
               arm1_joint5: 12, arm1_joint6: 12, arm1_joint7: 12,
               arm2_joint1: 87, arm2_joint2: 87, arm2_joint3: 87, arm2_joint4: 87,
               arm2_joint5: 12, arm2_joint6: 12, arm2_joint7: 12}
