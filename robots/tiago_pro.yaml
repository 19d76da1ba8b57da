# tiago_pro: written by `cdtsqp robots add` from tiago_pro.urdf.
# Fields: README "Robot descriptors"; check it with `cdtsqp robots show` / `cdtsqp validate`.
name: tiago_pro
description: "tiago_pro from tiago_pro.urdf"
model: tiago_pro.urdf

arms:
  - name: arm1   # chain from the arms' common root to arm_left_tool_link
    joints: [arm_left_1_joint, arm_left_2_joint, arm_left_3_joint, arm_left_4_joint, arm_left_5_joint, arm_left_6_joint,
  arm_left_7_joint]
    end_effector: arm_left_tool_link
  - name: arm2   # chain from the arms' common root to arm_right_tool_link
    joints: [arm_right_1_joint, arm_right_2_joint, arm_right_3_joint, arm_right_4_joint, arm_right_5_joint, arm_right_6_joint,
  arm_right_7_joint]
    end_effector: arm_right_tool_link

# Home [rad; m for prismatic joints], Θ order (arm 1 then arm 2): the pose of the rule in
# cdtsqp/robot/authoring.py, >= 20 % of each range inside the limits, with the smallest
# singular value of each arm's 6xn Jacobian sigma_min = 0.124, 0.187.
home: [3.2691, -0.5865, 1.3349, -1.5138, -0.5425, 1.6178, -0.3496, -1.948, -0.6753, 0.1569, -1.7094, -0.3519,
  1.3787, -0.1815]

limits:
  # Velocity limits [rad/s] (m/s for prismatic joints): all from the model.
  velocity:
    arm_left_1_joint: 2.5
    arm_left_2_joint: 2.5
    arm_left_3_joint: 2.5
    arm_left_4_joint: 2.5
    arm_left_5_joint: 2.5
    arm_left_6_joint: 2.5
    arm_left_7_joint: 2.5
    arm_right_1_joint: 2.5
    arm_right_2_joint: 2.5
    arm_right_3_joint: 2.5
    arm_right_4_joint: 2.5
    arm_right_5_joint: 2.5
    arm_right_6_joint: 2.5
    arm_right_7_joint: 2.5

# For the MuJoCo simulator: the URDF as MuJoCo reads it, written by robots add (collision
# meshes as convex-hull STLs in the folder beside it; visuals dropped). Position-servo gains are derived from the
# mass matrix at home (cdtsqp/sim/actuation.py) unless an actuation block gives them.
mujoco:
  model: tiago_pro.mujoco.urdf
  # Body pairs without contacts: adjacent (at most two moving joints apart) or touching in
  # every sampled configuration (cdtsqp/robot/mujoco_export.py).
  exclude:
    - [arm_left_1_link, torso_base_link]
    - [arm_left_2_link, torso_lift_link]
    - [arm_left_5_link, arm_left_7_link]
    - [arm_right_1_link, torso_base_link]
    - [arm_right_2_link, torso_lift_link]
    - [arm_right_5_link, arm_right_7_link]
    - [arm_right_5_link, gripper_right_base_link]
    - [base_link, wheel_front_left_link]
    - [base_link, wheel_front_right_link]
    - [base_link, wheel_rear_left_link]
    - [base_link, wheel_rear_right_link]
    - [gripper_left_fingertip_left_link, gripper_left_outer_finger_left_link]
    - [gripper_left_fingertip_right_link, gripper_left_outer_finger_right_link]
    - [gripper_left_inner_finger_left_link, gripper_left_outer_finger_left_link]
    - [gripper_left_inner_finger_right_link, gripper_left_outer_finger_right_link]
    - [gripper_right_fingertip_left_link, gripper_right_outer_finger_left_link]
    - [gripper_right_fingertip_right_link, gripper_right_outer_finger_right_link]
    - [gripper_right_inner_finger_left_link, gripper_right_outer_finger_left_link]
    - [gripper_right_inner_finger_right_link, gripper_right_outer_finger_right_link]
    - [torso_base_link, torso_lift_link]
  # Rendered frames (simulator.render): azimuth, elevation [deg], distance, lookat [m].
  camera: {azimuth: 180.0, elevation: -20.0, distance: 2.65, lookat: [0.633, 0.244, 0.563]}
