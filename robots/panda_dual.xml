<!--
  Two Franka Emika Panda arms (7 DOF each), written from scratch from the modified (Craig) DH
  table and the joint limits of the Franka Control Interface documentation ("Robot and interface
  specifications"). No third-party model file is copied.

  Kinematics: link_i sits in link_{i-1} at T = RotX(alpha_{i-1}) TransX(a_{i-1}) TransZ(d_i), i.e.
  pos = (a, -sin(alpha) d, cos(alpha) d) and quat = RotX(alpha) (alpha = 0 or +-pi/2, written as
  [w x y z] = [0.7071067811865476 +-0.7071067811865476 0 0]); joint i turns about its body's z.
  The flange is 0.107 m along link7's z (site armK_flange, link7's orientation). No hand is
  modelled, so the tool point is the flange point (no TCP offset).
  tests/test_models.py checks the flange pose against the product of the DH transforms.

  Placement: one joint-less root body "base" (Pinocchio parses only the first top-level body of
  <worldbody>), arm 1 base at (0, -0.3, 0) rotated +pi/2 about z, arm 2 base at (0, +0.3, 0)
  rotated -pi/2 about z: 0.6 m apart, facing each other.

  Inertials are ESTIMATES (Franka publishes none): each link is given a plausible mass
  (link0..7 = 2.9, 2.7, 2.7, 2.4, 2.4, 2.6, 1.5, 0.5 kg, about 17.7 kg per arm like the real
  ~18 kg arm) spread as a uniform-density solid over its capsule geoms; MuJoCo computed the CoM
  and the inertia about it, written here as explicit <inertial> (fullinertia = ixx iyy izz ixy ixz
  iyz). Geoms carry no mass (inertiafromgeom="false"), so MuJoCo and Pinocchio see the same
  inertials. No actuators: the simulator adds them from the descriptor.

  Collision bits: arm 1 geoms contype 2 / conaffinity 5, arm 2 contype 4 / conaffinity 3, floor
  contype 1 / conaffinity 7: an arm never collides with itself (its capsules overlap at the
  joints), but does collide with the other arm, the floor and anything with contype 1.

  Tool sites (armK_tool): at the flange point, oriented so that at the home pose of
  panda_dual.yaml,
      arm 1 q = [-1.39, 0.03, -0.08, -2.26, 1.64, 1.64, 0.86]
      arm 2 q = [ 1.39, 0.03,  0.08, -2.26, -1.64, 1.64, -0.86]   (the mirror image of arm 1)
  both tool frames have the world orientation: site quat = R_flange(q_home)^T, computed by
  forward kinematics and written at full double precision. The relative rotation at home is then
  the identity, far from pi (docs/design.md section 3.2). At home the flange z axes point at each other
  (arm 1 toward +y, arm 2 toward -y) and the tool points sit at (0.4987, -+0.1485, 0.3978) m,
  0.297 m apart.
-->
<mujoco model="panda_dual">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.68 0.71 0.74"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="link_white" rgba="0.94 0.94 0.94 1" specular="0.4" shininess="0.5"/>
    <material name="link_dark" rgba="0.25 0.25 0.27 1" specular="0.4" shininess="0.5"/>
    <material name="base_grey" rgba="0.55 0.56 0.58 1" specular="0.3" shininess="0.4"/>
  </asset>

  <default>
    <joint type="hinge" limited="true" damping="0" armature="0"/>
    <geom type="capsule" mass="0" material="link_white"/>
    <site type="sphere" size="0.008" rgba="1 0.1 0.1 1" group="3"/>
  </default>

  <worldbody>
    <light name="key" pos="1.0 -0.6 1.6" dir="-0.5 0.3 -1" directional="true" diffuse="0.7 0.7 0.7"/>
    <!-- Floor: a geom of worldbody (not a body); Pinocchio ignores it for the kinematic model.
         contype 1 / conaffinity 7: it touches both arms (bits 2 and 4). -->
    <geom name="floor" type="plane" size="2 2 0.05" material="floor" contype="1" conaffinity="7"/>

    <!-- The single joint-less root body (Pinocchio parses only the first top-level body). -->
    <body name="base" pos="0 0 0">
      <inertial pos="0 0 0" mass="0.001" diaginertia="1e-6 1e-6 1e-6"/>
      <body name="arm1_link0" pos="0 -0.3 0" quat="0.7071067811865476 0 0 0.7071067811865476">
        <inertial pos="0 0 0.1" mass="2.9" fullinertia="0.00909633 0.00909633 0.004698 0 0 0"/>
        <geom name="arm1_link0_geom0" fromto="0 0 0.06  0 0 0.14" size="0.06" contype="2" conaffinity="5" material="base_grey"/>
        <body name="arm1_link1" pos="0 0 0.333">
          <joint name="arm1_joint1" axis="0 0 1" range="-2.8973 2.8973"/>
          <inertial pos="0 0 -0.11" mass="2.7" fullinertia="0.015756 0.015756 0.004536 0 0 0"/>
          <geom name="arm1_link1_geom0" fromto="0 0 -0.19  0 0 -0.03" size="0.06" contype="2" conaffinity="5"/>
          <body name="arm1_link2" pos="0 0 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
            <joint name="arm1_joint2" axis="0 0 1" range="-1.7628 1.7628"/>
            <inertial pos="0 -0.045 0" mass="2.7" fullinertia="0.0172287 0.0081162 0.0135837 0 0 0"/>
            <geom name="arm1_link2_geom0" fromto="0 0 -0.06  0 0 0.06" size="0.06" contype="2" conaffinity="5"/>
            <geom name="arm1_link2_geom1" fromto="0 -0.03 0  0 -0.15 0" size="0.06" contype="2" conaffinity="5"/>
            <body name="arm1_link3" pos="0 -0.316 0" quat="0.7071067811865476 0.7071067811865476 0 0">
              <joint name="arm1_joint3" axis="0 0 1" range="-2.8973 2.8973"/>
              <inertial pos="0.0184099 0 -0.0498329" mass="2.4" fullinertia="0.0115571 0.0141745 0.00594237 0 -0.00220181 0"/>
              <geom name="arm1_link3_geom0" fromto="0 0 -0.15  0 0 -0.03" size="0.055" contype="2" conaffinity="5"/>
              <geom name="arm1_link3_geom1" fromto="0 0 0  0.0825 0 0" size="0.055" contype="2" conaffinity="5"/>
              <body name="arm1_link4" pos="0.0825 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                <joint name="arm1_joint4" axis="0 0 1" range="-3.0718 -0.0698"/>
                <inertial pos="-0.0193658 0.0234737 0" mass="2.4" fullinertia="0.00932104 0.00825183 0.00871094 0.00276195 0 0"/>
                <geom name="arm1_link4_geom0" fromto="0 0 -0.055  0 0 0.055" size="0.055" contype="2" conaffinity="5"/>
                <geom name="arm1_link4_geom1" fromto="0 0 0  -0.0825 0.10 0" size="0.05" contype="2" conaffinity="5"/>
                <body name="arm1_link5" pos="-0.0825 0.384 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
                  <joint name="arm1_joint5" axis="0 0 1" range="-2.8973 2.8973"/>
                  <inertial pos="0 0 -0.16" mass="2.6" fullinertia="0.0197101 0.0197101 0.00309884 0 0 0"/>
                  <geom name="arm1_link5_geom0" fromto="0 0 -0.27  0 0 -0.05" size="0.05" contype="2" conaffinity="5"/>
                  <body name="arm1_link6" pos="0 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                    <joint name="arm1_joint6" axis="0 0 1" range="-0.0175 3.7525"/>
                    <inertial pos="0.0197891 0 -0.00550247" mass="1.5" fullinertia="0.00272448 0.00443457 0.0032757 0 -0.000163334 0"/>
                    <geom name="arm1_link6_geom0" fromto="0 0 -0.05  0 0 0.03" size="0.05" contype="2" conaffinity="5"/>
                    <geom name="arm1_link6_geom1" fromto="0 0 0  0.088 0 0" size="0.045" contype="2" conaffinity="5"/>
                    <body name="arm1_link7" pos="0.088 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                      <joint name="arm1_joint7" axis="0 0 1" range="-2.8973 2.8973"/>
                      <inertial pos="0 0 0.035" mass="0.5" fullinertia="0.00134199 0.00134199 0.000373878 0 0 0"/>
                      <geom name="arm1_link7_geom0" fromto="0 0 -0.02  0 0 0.09" size="0.04" contype="2" conaffinity="5" material="link_dark"/>
                      <site name="arm1_flange" pos="0 0 0.107" group="4"/>
                      <site name="arm1_tool" pos="0 0 0.107" quat="0.4974732092114849 0.49711350750160027 -0.5008935302568084 -0.5044841306950807"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="arm2_link0" pos="0 0.3 0" quat="0.7071067811865476 0 0 -0.7071067811865476">
        <inertial pos="0 0 0.1" mass="2.9" fullinertia="0.00909633 0.00909633 0.004698 0 0 0"/>
        <geom name="arm2_link0_geom0" fromto="0 0 0.06  0 0 0.14" size="0.06" contype="4" conaffinity="3" material="base_grey"/>
        <body name="arm2_link1" pos="0 0 0.333">
          <joint name="arm2_joint1" axis="0 0 1" range="-2.8973 2.8973"/>
          <inertial pos="0 0 -0.11" mass="2.7" fullinertia="0.015756 0.015756 0.004536 0 0 0"/>
          <geom name="arm2_link1_geom0" fromto="0 0 -0.19  0 0 -0.03" size="0.06" contype="4" conaffinity="3"/>
          <body name="arm2_link2" pos="0 0 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
            <joint name="arm2_joint2" axis="0 0 1" range="-1.7628 1.7628"/>
            <inertial pos="0 -0.045 0" mass="2.7" fullinertia="0.0172287 0.0081162 0.0135837 0 0 0"/>
            <geom name="arm2_link2_geom0" fromto="0 0 -0.06  0 0 0.06" size="0.06" contype="4" conaffinity="3"/>
            <geom name="arm2_link2_geom1" fromto="0 -0.03 0  0 -0.15 0" size="0.06" contype="4" conaffinity="3"/>
            <body name="arm2_link3" pos="0 -0.316 0" quat="0.7071067811865476 0.7071067811865476 0 0">
              <joint name="arm2_joint3" axis="0 0 1" range="-2.8973 2.8973"/>
              <inertial pos="0.0184099 0 -0.0498329" mass="2.4" fullinertia="0.0115571 0.0141745 0.00594237 0 -0.00220181 0"/>
              <geom name="arm2_link3_geom0" fromto="0 0 -0.15  0 0 -0.03" size="0.055" contype="4" conaffinity="3"/>
              <geom name="arm2_link3_geom1" fromto="0 0 0  0.0825 0 0" size="0.055" contype="4" conaffinity="3"/>
              <body name="arm2_link4" pos="0.0825 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                <joint name="arm2_joint4" axis="0 0 1" range="-3.0718 -0.0698"/>
                <inertial pos="-0.0193658 0.0234737 0" mass="2.4" fullinertia="0.00932104 0.00825183 0.00871094 0.00276195 0 0"/>
                <geom name="arm2_link4_geom0" fromto="0 0 -0.055  0 0 0.055" size="0.055" contype="4" conaffinity="3"/>
                <geom name="arm2_link4_geom1" fromto="0 0 0  -0.0825 0.10 0" size="0.05" contype="4" conaffinity="3"/>
                <body name="arm2_link5" pos="-0.0825 0.384 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
                  <joint name="arm2_joint5" axis="0 0 1" range="-2.8973 2.8973"/>
                  <inertial pos="0 0 -0.16" mass="2.6" fullinertia="0.0197101 0.0197101 0.00309884 0 0 0"/>
                  <geom name="arm2_link5_geom0" fromto="0 0 -0.27  0 0 -0.05" size="0.05" contype="4" conaffinity="3"/>
                  <body name="arm2_link6" pos="0 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                    <joint name="arm2_joint6" axis="0 0 1" range="-0.0175 3.7525"/>
                    <inertial pos="0.0197891 0 -0.00550247" mass="1.5" fullinertia="0.00272448 0.00443457 0.0032757 0 -0.000163334 0"/>
                    <geom name="arm2_link6_geom0" fromto="0 0 -0.05  0 0 0.03" size="0.05" contype="4" conaffinity="3"/>
                    <geom name="arm2_link6_geom1" fromto="0 0 0  0.088 0 0" size="0.045" contype="4" conaffinity="3"/>
                    <body name="arm2_link7" pos="0.088 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                      <joint name="arm2_joint7" axis="0 0 1" range="-2.8973 2.8973"/>
                      <inertial pos="0 0 0.035" mass="0.5" fullinertia="0.00134199 0.00134199 0.000373878 0 0 0"/>
                      <geom name="arm2_link7_geom0" fromto="0 0 -0.02  0 0 0.09" size="0.04" contype="4" conaffinity="3" material="link_dark"/>
                      <site name="arm2_flange" pos="0 0 0.107" group="4"/>
                      <site name="arm2_tool" pos="0 0 0.107" quat="0.4974732092114848 -0.4971135075016006 -0.5008935302568086 0.5044841306950802"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
