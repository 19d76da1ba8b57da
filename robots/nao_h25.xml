<!--
  NAO H25 (V5/V6) torso and two 5-DOF arms, written from scratch from published numbers
  (Aldebaran's "H25 - Links", "H25 - Joints" and "Masses" documentation pages and the
  BSD-3-Clause ros-naoqi nao_description numbers). No third-party model file is copied.

  Frames: the root body is the NAO "Torso" point, +X forward, +Y to NAO's left, +Z up.
  At the zero pose every joint frame has the torso orientation (arms straight forward).
  Joint axes: ShoulderPitch +Y, ShoulderRoll +Z, ElbowYaw +X, ElbowRoll +Z, WristYaw +X, the
  same vectors on both arms; the right arm's Roll ranges are the mirror of the left's.

  Inertials: explicit <inertial> from the V5/V6 table (CoM in the link frame, inertia about the
  CoM, fullinertia = ixx iyy izz ixy ixz iyz). The right arm is the exact mirror of the left arm
  (CoM y, ixy and iyz negated). Geoms carry no mass
  (inertiafromgeom="false"), so MuJoCo and Pinocchio use the same inertials.

  Pinocchio-compatibility rules (docs/design.md §6): ONE top-level body under <worldbody>
  (the fixed torso, no freejoint) holding both arms, no <frame>, no joint ref, unit axes,
  explicit inertials everywhere, angles in radians, limited ranges (mechanical stops in MuJoCo).
  No actuators: the simulator adds them from the descriptor (nao_h25.yaml, block "actuation").

  Hand sites (l_hand, r_hand): at the Aldebaran hand point (HandOffsetX, 0, -HandOffsetZ) =
  (0.05775, 0, -0.01231) m in the WristYaw body. Their orientation was computed by forward
  kinematics so that at the nominal tray grasp (pose A, "waiter"):
      left  q = [1.0, 0, -pi/2, -1.0, 0]   right q = [1.0, 0, +pi/2, +1.0, 0]
  both hand frames have the torso's orientation: site quat = R_wrist(q_A)^T.
  FK gives R_wrist,L(q_A) = RotX(-pi/2) and R_wrist,R(q_A) = RotX(+pi/2) exactly, so the site
  quats are RotX(+pi/2) = [w x y z] = [0.7071067811865476 0.7071067811865476 0 0] (left) and
  RotX(-pi/2) = [0.7071067811865476 -0.7071067811865476 0 0] (right), written at full double
  precision. The relative rotation of the grasp is then the identity, far from pi (docs/design.md §3.2).
  In the hand frame x runs along the forearm; the grip axis (wrist z, along which thumb and
  fingers close) is +y of the left hand frame and -y of the right one, so at pose A it points
  outward (world +Y on the left, -Y on the right), away from the tray the hands squeeze.
-->
<mujoco model="nao_h25">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.68 0.71 0.74"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="body_white" rgba="0.93 0.93 0.91 1" specular="0.3" shininess="0.4"/>
    <material name="joint_grey" rgba="0.45 0.47 0.50 1" specular="0.3" shininess="0.4"/>
    <material name="hand_left" rgba="0.85 0.45 0.20 1" specular="0.3" shininess="0.4"/>
    <material name="hand_right" rgba="0.20 0.45 0.85 1" specular="0.3" shininess="0.4"/>
  </asset>

  <default>
    <joint limited="true" damping="0" armature="0"/>
    <geom type="capsule" contype="1" conaffinity="1" mass="0" material="body_white"/>
    <!-- Collision bits: torso and floor 1/1 (defaults), left arm contype 2 / conaffinity 5,
         right arm 4 / 3: an arm never collides with itself (neighbouring capsules overlap at
         the joints) but collides with the other arm, the torso, the floor and contype-1 objects. -->
    <site type="sphere" size="0.006" rgba="1 0.1 0.1 1" group="3"/>
  </default>

  <worldbody>
    <light name="key" pos="0.6 -0.4 1.2" dir="-0.5 0.3 -1" directional="true" diffuse="0.7 0.7 0.7"/>
    <!-- Floor: a geom of worldbody (not a body), 0.333 m below the torso point, where the feet of
         a standing NAO are (HipOffsetZ 0.085 + thigh 0.100 + tibia 0.1029 + foot height 0.04519).
         Pinocchio ignores it for the kinematic model. -->
    <geom name="floor" type="plane" pos="0 0 -0.333" size="1.5 1.5 0.05" material="floor"/>

    <body name="torso" pos="0 0 0">
      <inertial pos="-0.00413 0 0.04342" mass="1.04956"
                fullinertia="3.08361e-3 2.88350e-3 1.59240e-3 1.43116e-5 -3.30211e-5 -2.70793e-5"/>
      <!-- Torso hull from the V6 self-collision spheres: r 0.0642 at z 0.056 and r 0.060 at the
           torso point, joined as a capsule; r 0.040 lower back. -->
      <geom name="torso_chest" fromto="-0.010 0 0  0.0019 0 0.056" size="0.062"/>
      <geom name="torso_belly" type="sphere" pos="-0.030 0 -0.060" size="0.040"/>

      <!-- ============================ left arm ============================ -->
      <body name="LShoulder" pos="0 0.098 0.100">
        <joint name="LShoulderPitch" type="hinge" axis="0 1 0" range="-2.08567 2.08567"/>
        <inertial pos="-0.00165 -0.02663 0.00014" mass="0.09304"
                  fullinertia="1.83025e-5 1.39005e-5 2.01862e-5 2.06011e-6 1.88776e-9 -3.66592e-7"/>
        <geom contype="2" conaffinity="5" name="LShoulder_geom" fromto="0 -0.020 0  0 0.004 0" size="0.028" material="joint_grey"/>

        <body name="LBicep" pos="0 0 0">
          <joint name="LShoulderRoll" type="hinge" axis="0 0 1" range="-0.314159 1.32645"/>
          <inertial pos="0.02455 0.00563 0.00330" mass="0.15777"
                    fullinertia="8.71810e-5 2.74712e-4 2.41812e-4 -2.53381e-5 -1.42130e-5 4.71439e-7"/>
          <!-- upper arm: Webots-style capsule r 0.024 from the shoulder to the elbow -->
          <geom contype="2" conaffinity="5" name="LBicep_geom" fromto="0.010 0.0014 0  0.095 0.0136 0" size="0.024"/>

          <body name="LElbow" pos="0.105 0.015 0">
            <joint name="LElbowYaw" type="hinge" axis="1 0 0" range="-2.08567 2.08567"/>
            <inertial pos="-0.02744 0 -0.00014" mass="0.06483"
                      fullinertia="5.59588e-6 2.66179e-5 2.76294e-5 4.21e-9 2.92241e-7 -1.84e-9"/>
            <geom contype="2" conaffinity="5" name="LElbow_geom" type="sphere" size="0.020" material="joint_grey"/>

            <body name="LForeArm" pos="0 0 0">
              <joint name="LElbowRoll" type="hinge" axis="0 0 1" range="-1.54462 -0.0349066"/>
              <inertial pos="0.02556 0.00281 0.00076" mass="0.07761"
                        fullinertia="2.46746e-5 3.83837e-5 3.59708e-5 3.23152e-6 1.58221e-6 1.39194e-7"/>
              <!-- forearm: B-Human armRadius 0.025, from the elbow to the wrist -->
              <geom contype="2" conaffinity="5" name="LForeArm_geom" fromto="0.012 0 0  0.050 0 0" size="0.025"/>

              <body name="l_wrist" pos="0.05595 0 0">
                <joint name="LWristYaw" type="hinge" axis="1 0 0" range="-1.82387 1.82387"/>
                <inertial pos="0.03434 -0.00088 0.00308" mass="0.18533"
                          fullinertia="6.86477e-5 1.35756e-4 1.33228e-4 1.15465e-7 -2.87254e-6 2.67539e-6"/>
                <!-- hand: B-Human handRadius 0.0325, around the hand point -->
                <geom contype="2" conaffinity="5" name="l_hand_geom" fromto="0.012 0 -0.004  0.056 0 -0.012" size="0.0325"
                      material="hand_left"/>
                <site name="l_hand" pos="0.05775 0 -0.01231"
                      quat="0.7071067811865476 0.7071067811865476 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ============================ right arm =========================== -->
      <body name="RShoulder" pos="0 -0.098 0.100">
        <joint name="RShoulderPitch" type="hinge" axis="0 1 0" range="-2.08567 2.08567"/>
        <inertial pos="-0.00165 0.02663 0.00014" mass="0.09304"
                  fullinertia="1.83025e-5 1.39005e-5 2.01862e-5 -2.06011e-6 1.88776e-9 3.66592e-7"/>
        <geom contype="4" conaffinity="3" name="RShoulder_geom" fromto="0 0.020 0  0 -0.004 0" size="0.028" material="joint_grey"/>

        <body name="RBicep" pos="0 0 0">
          <joint name="RShoulderRoll" type="hinge" axis="0 0 1" range="-1.32645 0.314159"/>
          <inertial pos="0.02455 -0.00563 0.00330" mass="0.15777"
                    fullinertia="8.71810e-5 2.74712e-4 2.41812e-4 2.53381e-5 -1.42130e-5 -4.71439e-7"/>
          <geom contype="4" conaffinity="3" name="RBicep_geom" fromto="0.010 -0.0014 0  0.095 -0.0136 0" size="0.024"/>

          <body name="RElbow" pos="0.105 -0.015 0">
            <joint name="RElbowYaw" type="hinge" axis="1 0 0" range="-2.08567 2.08567"/>
            <inertial pos="-0.02744 0 -0.00014" mass="0.06483"
                      fullinertia="5.59588e-6 2.66179e-5 2.76294e-5 -4.21e-9 2.92241e-7 1.84e-9"/>
            <geom contype="4" conaffinity="3" name="RElbow_geom" type="sphere" size="0.020" material="joint_grey"/>

            <body name="RForeArm" pos="0 0 0">
              <joint name="RElbowRoll" type="hinge" axis="0 0 1" range="0.0349066 1.54462"/>
              <inertial pos="0.02556 -0.00281 0.00076" mass="0.07761"
                        fullinertia="2.46746e-5 3.83837e-5 3.59708e-5 -3.23152e-6 1.58221e-6 -1.39194e-7"/>
              <geom contype="4" conaffinity="3" name="RForeArm_geom" fromto="0.012 0 0  0.050 0 0" size="0.025"/>

              <body name="r_wrist" pos="0.05595 0 0">
                <joint name="RWristYaw" type="hinge" axis="1 0 0" range="-1.82387 1.82387"/>
                <inertial pos="0.03434 0.00088 0.00308" mass="0.18533"
                          fullinertia="6.86477e-5 1.35756e-4 1.33228e-4 -1.15465e-7 -2.87254e-6 -2.67539e-6"/>
                <geom contype="4" conaffinity="3" name="r_hand_geom" fromto="0.012 0 -0.004  0.056 0 -0.012" size="0.0325"
                      material="hand_right"/>
                <site name="r_hand" pos="0.05775 0 -0.01231"
                      quat="0.7071067811865476 -0.7071067811865476 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- The torso is welded to the world, so MuJoCo's parent-child filter does not apply to the
         shoulder pieces that sit against it. -->
    <exclude body1="torso" body2="LShoulder"/>
    <exclude body1="torso" body2="RShoulder"/>
  </contact>
</mujoco>
