# baxter: written by `cdtsqp robots add` from baxter.urdf.
# Fields: README "Robot descriptors"; check it with `cdtsqp robots show` / `cdtsqp validate`.
name: baxter
description: "baxter from baxter.urdf"
model: baxter.urdf

arms:
  - name: arm1   # chain from the arms' common root to left_gripper
    joints: [left_s0, left_s1, left_e0, left_e1, left_w0, left_w1, left_w2]
    end_effector: left_gripper
  - name: arm2   # chain from the arms' common root to right_gripper
    joints: [right_s0, right_s1, right_e0, right_e1, right_w0, right_w1, right_w2]
    end_effector: right_gripper

# Home [rad; m for prismatic joints], Θ order (arm 1 then arm 2): the pose of the rule in
# cdtsqp/robot/authoring.py, >= 20 % of each range inside the limits, with the smallest
# singular value of each arm's 6xn Jacobian sigma_min = 0.2, 0.196.
home: [0.9695, -0.3094, -0.6835, 1.9402, -0.6975, 0.749, -0.2808, 0.5789, -0.353, -1.4942, 1.6159, -0.0774,
  -0.4796, -1.5922]

limits:
  # Velocity limits [rad/s] (m/s for prismatic joints): all from the model.
  velocity:
    left_s0: 1.5
    left_s1: 1.5
    left_e0: 1.5
    left_e1: 1.5
    left_w0: 4.0
    left_w1: 4.0
    left_w2: 4.0
    right_s0: 1.5
    right_s1: 1.5
    right_e0: 1.5
    right_e1: 1.5
    right_w0: 4.0
    right_w1: 4.0
    right_w2: 4.0

# For the MuJoCo simulator: the URDF as MuJoCo reads it, written by robots add (collision
# meshes as convex-hull STLs in the folder beside it; visuals dropped). Position-servo gains are derived from the
# mass matrix at home (cdtsqp/sim/actuation.py) unless an actuation block gives them.
mujoco:
  model: baxter.mujoco.urdf
  # Body pairs without contacts: adjacent (at most two moving joints apart) or touching in
  # every sampled configuration (cdtsqp/robot/mujoco_export.py).
  exclude:
    - [collision_head_link_1, head]
    - [collision_head_link_1, left_upper_elbow_visual]
    - [collision_head_link_1, right_upper_elbow_visual]
    - [collision_head_link_1, screen]
    - [collision_head_link_2, head]
    - [collision_head_link_2, left_upper_elbow_visual]
    - [collision_head_link_2, right_upper_elbow_visual]
    - [collision_head_link_2, screen]
    - [head, torso]
    - [l_gripper_l_finger, l_gripper_r_finger]
    - [left_lower_elbow, left_upper_elbow_visual]
    - [left_lower_forearm, left_upper_forearm_visual]
    - [left_lower_shoulder, torso]
    - [left_upper_elbow, left_upper_shoulder]
    - [left_upper_elbow_visual, torso]
    - [left_upper_shoulder, torso]
    - [r_gripper_l_finger, r_gripper_r_finger]
    - [right_lower_elbow, right_upper_elbow_visual]
    - [right_lower_forearm, right_upper_forearm_visual]
    - [right_lower_shoulder, torso]
    - [right_upper_elbow, right_upper_shoulder]
    - [right_upper_elbow_visual, torso]
    - [right_upper_shoulder, torso]
  # Rendered frames (simulator.render): azimuth, elevation [deg], distance, lookat [m].
  camera: {azimuth: 180.0, elevation: -20.0, distance: 2.0, lookat: [0.504, -0.341, 0.27]}
