# NAO H25 (V5/V6): fixed torso and two 5-DOF arms. The model (nao_h25.xml) is written from the
# published dimensions, limits and masses (see its header comment). Arm 1 = left, arm 2 = right,
# as in the paper (x1 = left hand, x2 = right hand).
name: nao_h25
description: NAO H25 V5/V6 torso with two 5-DOF arms, written from Aldebaran's published numbers
model: nao_h25.xml

arms:
  - name: left
    joints: [LShoulderPitch, LShoulderRoll, LElbowYaw, LElbowRoll, LWristYaw]
    end_effector: l_hand      # site at the hand point (0.05775, 0, -0.01231) m in l_wrist
  - name: right
    joints: [RShoulderPitch, RShoulderRoll, RElbowYaw, RElbowRoll, RWristYaw]
    end_effector: r_hand

# Pose A, "waiter" (nominal tray grasp): upper arms 57 deg below horizontal, forearms horizontal
# and forward, palms facing each other; hands at (0.1704, +-0.1007, 0.0116) m, 0.201 m apart.
# Both hand frames have the torso's orientation here (relative rotation = identity).
home:   # [rad]
  LShoulderPitch: 1.0
  LShoulderRoll: 0.0
  LElbowYaw: -1.5707963267948966
  LElbowRoll: -1.0
  LWristYaw: 0.0
  RShoulderPitch: 1.0
  RShoulderRoll: 0.0
  RElbowYaw: 1.5707963267948966
  RElbowRoll: 1.0
  RWristYaw: 0.0

limits:
  # Position limits come from the MJCF ranges (the published ones). MJCF has no velocity limits,
  # so they are given here: the motor no-load speeds of the URDF / Aldebaran motor table [rad/s].
  velocity:
    LShoulderPitch: 8.26797
    LShoulderRoll: 7.19407
    LElbowYaw: 8.26797
    LElbowRoll: 7.19407
    LWristYaw: 24.6229
    RShoulderPitch: 8.26797
    RShoulderRoll: 7.19407
    RElbowYaw: 8.26797
    RElbowRoll: 7.19407
    RWristYaw: 24.6229

# For the MuJoCo simulator: position servos (NAO's joints are position-controlled).
# forcerange = the URDF efforts [N·m]. kp [N·m/rad] keeps the gravity sag at pose A below
# 0.05 rad while the fastest closed-loop mode, max sqrt(eig(M^-1 Kp)) over random poses, stays
# at about 320 rad/s (omega*dt = 0.64 at dt = 2 ms: use dt <= 2 ms). kv [N·m·s/rad] is about
# critical damping, 2 sqrt(kp M_ii) with M_ii the mass-matrix diagonal at pose A.
actuation:
  type: position
  kp: {LShoulderPitch: 8.0, LShoulderRoll: 6.0, LElbowYaw: 1.5, LElbowRoll: 4.0, LWristYaw: 0.5,
       RShoulderPitch: 8.0, RShoulderRoll: 6.0, RElbowYaw: 1.5, RElbowRoll: 4.0, RWristYaw: 0.5}
  kv: {LShoulderPitch: 0.49, LShoulderRoll: 0.39, LElbowYaw: 0.088, LElbowRoll: 0.165, LWristYaw: 0.012,
       RShoulderPitch: 0.49, RShoulderRoll: 0.39, RElbowYaw: 0.088, RElbowRoll: 0.165, RWristYaw: 0.012}
  forcerange: {LShoulderPitch: 1.329, LShoulderRoll: 1.7835, LElbowYaw: 1.547, LElbowRoll: 1.532, LWristYaw: 0.4075,
               RShoulderPitch: 1.329, RShoulderRoll: 1.783, RElbowYaw: 1.547, RElbowRoll: 1.532, RWristYaw: 0.4075}
