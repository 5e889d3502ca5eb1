<?xml version="1.0"?>
<!--
  graspsim arm: a 7-DOF arm with the kinematics of the AMTEC / Schunk LWA 3 ("Light Weight Arm",
  built from PowerCube rotary modules) that carries the Otto Bock hand in Richtsfeld & Vincze.

  This file is the single source of truth for the arm: graspsim reads it with urdf-rs
  (src/world/arm.rs), computes forward kinematics from it and turns it into the MuJoCo bodies of
  the scene (joints arm_j1..arm_j7, bodies arm_base, arm_link1..arm_link7).

  Where the numbers come from (all APPROXIMATE): the LWA 3 / PowerCube data sheets as remembered,
  not measured on a robot. The LWA 3 is an S-R-S arm (shoulder: three intersecting axes, elbow: one
  pitch axis, wrist: three axes of which j6/j7 intersect); the axes alternate z, y, z, y, z, y, z in
  the zero configuration, where the arm stands straight up.

    link lengths (zero configuration, along +z):
      base mounting plate to shoulder (j2/j3 axes)  0.300 m  (j1 origin 0.020 + 0.280)
      shoulder to elbow (j4 axis)                    0.328 m
      elbow to wrist (j6/j7 axes)                    0.2765 m
      wrist to flange (tool mounting face)           0.1055 m
    modules and drive limits (effort = rated torque of the module, velocity = rated speed):
      j1, j2  PowerCube PR 110   ~3.6 kg each   120 N m   1.2 rad/s
      j3, j4  PowerCube PR 90    ~2.0 kg each    60 N m   1.5 rad/s
      j5      PowerCube PR 70    ~1.2 kg         20 N m   2.0 rad/s
      j6, j7  PowerCube PW 70 wrist (tilt, pan)  20 N m / 8 N m   2.0 rad/s (~1.6 kg with flange)
    joint limits: the roll joints j1, j3, j5, j7 turn +-170 deg (2.9671 rad); the pitch joints are
      limited where the links would meet: shoulder j2 +-120 deg (2.0944 rad), elbow j4 +-145 deg
      (2.5307 rad; the tubes end 0.12 m from the elbow axis so that the arm folds that far, which
      grasps tilted toward the base at 0.5 m need), wrist j6 +-120 deg (2.0944 rad).
    masses: each link carries the module that moves it plus its tube; link7 is the PW 70's pan
      rotor with the flange. Total moving mass 14.0 kg.
    inertias: each link is taken as a solid cylinder of its mass with the size of its collision
      cylinder, about its centre: I_axial = m r^2 / 2, I_transverse = m (3 r^2 + L^2) / 12.
      link1  m 3.6, r 0.055, L 0.215 (along z): Ixx = Iyy = 0.01659,    Izz = 0.005445
      link2  m 3.6, r 0.055, L 0.110 (along y): Ixx = Izz = 0.0063525,  Iyy = 0.005445
      link3  m 2.0, r 0.035, L 0.148 (along z): Ixx = Iyy = 0.00426317, Izz = 0.001225
      link4  m 2.0, r 0.050, L 0.100 (along y): Ixx = Izz = 0.00291667, Iyy = 0.0025
      link5  m 1.2, r 0.030, L 0.0765 (along z): Ixx = Iyy = 0.000855225, Izz = 0.00054
      link6  m 1.2, r 0.045, L 0.090 (along y): Ixx = Izz = 0.0014175,  Iyy = 0.001215
      link7  m 0.4, r 0.040, L 0.0255 (along z): Ixx = Iyy = 0.000181675, Izz = 0.00032
      base   m 5.0, r 0.080, L 0.020 (fixed; not simulated as moving)
    joint damping (<dynamics>): gear and bearing losses, 2 N m s/rad (j1..j4), 1 N m s/rad (j5..j7).

  Collision geometry: one primitive cylinder per link (modules along their pitch axis y, tubes
  along z), sized so that non-adjacent links do not touch inside the joint limits except near the
  shoulder limit, where the upper arm meets the column (a real self-collision).

  The flange frame is the link "arm_flange" (fixed joint, no mass) at the tip of arm_link7: its +z
  points out of the flange; the hand mounts there with hand +z along flange +z and hand +y along
  flange +y (see models/gripper.toml for the hand frame).
-->
<robot name="graspsim_lwa3">
  <link name="arm_base">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.00816667" ixy="0" ixz="0" iyy="0.00816667" iyz="0" izz="0.016"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.02"/></geometry>
    </collision>
  </link>

  <joint name="arm_j1" type="revolute">
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <parent link="arm_base"/>
    <child link="arm_link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="120" velocity="1.2"/>
    <dynamics damping="2.0" friction="0.0"/>
  </joint>

  <link name="arm_link1">
    <inertial>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <mass value="3.6"/>
      <inertia ixx="0.01659" ixy="0" ixz="0" iyy="0.01659" iyz="0" izz="0.005445"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.1125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.215"/></geometry>
    </collision>
  </link>

  <joint name="arm_j2" type="revolute">
    <origin xyz="0 0 0.28" rpy="0 0 0"/>
    <parent link="arm_link1"/>
    <child link="arm_link2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="120" velocity="1.2"/>
    <dynamics damping="2.0" friction="0.0"/>
  </joint>

  <link name="arm_link2">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.6"/>
      <inertia ixx="0.0063525" ixy="0" ixz="0" iyy="0.005445" iyz="0" izz="0.0063525"/>
    </inertial>
    <collision>
      <!-- the shoulder module, a cylinder along the pitch axis y (roll by 90 deg about x) -->
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.11"/></geometry>
    </collision>
  </link>

  <joint name="arm_j3" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="arm_link2"/>
    <child link="arm_link3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="60" velocity="1.5"/>
    <dynamics damping="2.0" friction="0.0"/>
  </joint>

  <link name="arm_link3">
    <inertial>
      <origin xyz="0 0 0.134" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00426317" ixy="0" ixz="0" iyy="0.00426317" iyz="0" izz="0.001225"/>
    </inertial>
    <collision>
      <!-- upper arm tube, 0.06 .. 0.208 m above the shoulder -->
      <origin xyz="0 0 0.134" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.148"/></geometry>
    </collision>
  </link>

  <joint name="arm_j4" type="revolute">
    <origin xyz="0 0 0.328" rpy="0 0 0"/>
    <parent link="arm_link3"/>
    <child link="arm_link4"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5307" upper="2.5307" effort="60" velocity="1.5"/>
    <dynamics damping="2.0" friction="0.0"/>
  </joint>

  <link name="arm_link4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00291667" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.00291667"/>
    </inertial>
    <collision>
      <!-- the elbow module along the pitch axis y -->
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.10"/></geometry>
    </collision>
  </link>

  <joint name="arm_j5" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="arm_link4"/>
    <child link="arm_link5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="20" velocity="2.0"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>

  <link name="arm_link5">
    <inertial>
      <origin xyz="0 0 0.15825" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.000855225" ixy="0" ixz="0" iyy="0.000855225" iyz="0" izz="0.00054"/>
    </inertial>
    <collision>
      <!-- forearm tube, 0.12 .. 0.1965 m past the elbow -->
      <origin xyz="0 0 0.15825" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.0765"/></geometry>
    </collision>
  </link>

  <joint name="arm_j6" type="revolute">
    <origin xyz="0 0 0.2765" rpy="0 0 0"/>
    <parent link="arm_link5"/>
    <child link="arm_link6"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="20" velocity="2.0"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>

  <link name="arm_link6">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0014175" ixy="0" ixz="0" iyy="0.001215" iyz="0" izz="0.0014175"/>
    </inertial>
    <collision>
      <!-- the wrist (tilt) module along the pitch axis y -->
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
    </collision>
  </link>

  <joint name="arm_j7" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="arm_link6"/>
    <child link="arm_link7"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9671" upper="2.9671" effort="8" velocity="2.0"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>

  <link name="arm_link7">
    <inertial>
      <origin xyz="0 0 0.09275" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.000181675" ixy="0" ixz="0" iyy="0.000181675" iyz="0" izz="0.00032"/>
    </inertial>
    <collision>
      <!-- pan rotor and flange, 0.08 .. 0.1055 m past the wrist -->
      <origin xyz="0 0 0.09275" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.0255"/></geometry>
    </collision>
  </link>

  <joint name="arm_flange_fixed" type="fixed">
    <origin xyz="0 0 0.1055" rpy="0 0 0"/>
    <parent link="arm_link7"/>
    <child link="arm_flange"/>
  </joint>

  <!-- the tool flange frame: no mass, no geometry; the hand mounts here -->
  <link name="arm_flange"/>
</robot>
