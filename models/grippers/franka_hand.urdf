<?xml version="1.0"?>
<!-- A Franka Hand style parallel-jaw gripper (Franka Emika / Franka Robotics "Franka Hand").
     Sources (numbers in metres): the collision primitives of franka_description (franka_ros,
     robots/common/franka_hand.xacro and hand.xacro: the hand's self-collision capsule and the
     fingers' collision boxes), which Franka publishes as the hand's geometry; the finger joints'
     origin (58.4 mm in front of the flange) and stroke (0 .. 40 mm each) are those of the same
     URDF; the TCP (103.4 mm in front of the flange) is franka_description's `tcp_xyz`. Check
     the numbers against your copy of franka_description: they are quoted from it, not measured.

     Frames: the root link `hand` sits on the arm's flange (+z out of the flange, the approach
     direction); the fingers slide along ±y. The `index` side is the URDF's `leftfinger` (+y), the
     `thumb` side its `rightfinger` (turned 180° about z, so its +y is the hand's -y). -->
<robot name="franka_hand">
  <link name="hand">
    <!-- The hand body: franka_description's self-collision capsule of the hand, a cylinder of
         radius 40 mm and length 100 mm along y with two spheres of radius 40 mm at its ends (a
         capsule), centred 40 mm in front of the flange. -->
    <collision>
      <origin xyz="0 0 0.04" rpy="1.5707963267948966 0 0"/>
      <geometry><capsule radius="0.04" length="0.1"/></geometry>
    </collision>
  </link>
  <joint name="finger_joint1" type="prismatic">
    <parent link="hand"/>
    <child link="leftfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="100" velocity="0.2"/>
  </joint>
  <joint name="finger_joint2" type="prismatic">
    <parent link="hand"/>
    <child link="rightfinger"/>
    <origin xyz="0 0 0.0584" rpy="0 0 3.141592653589793"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="100" velocity="0.2"/>
    <mimic joint="finger_joint1" multiplier="1" offset="0"/>
  </joint>
  <!-- The fingers: franka_description's four collision boxes per finger (base, inner web,
       slanted middle and the fingertip pad, 17.5 mm wide and 18.5 mm long, its inner face at
       y = 0 when closed). -->
  <link name="leftfinger">
    <collision><origin xyz="0 0.0185 0.011" rpy="0 0 0"/><geometry><box size="0.022 0.015 0.02"/></geometry></collision>
    <collision><origin xyz="0 0.0068 0.0022" rpy="0 0 0"/><geometry><box size="0.022 0.0088 0.0038"/></geometry></collision>
    <collision><origin xyz="0 0.0159 0.02835" rpy="0.5235987755982988 0 0"/><geometry><box size="0.0175 0.007 0.0235"/></geometry></collision>
    <collision><origin xyz="0 0.00758 0.04525" rpy="0 0 0"/><geometry><box size="0.0175 0.0152 0.0185"/></geometry></collision>
  </link>
  <link name="rightfinger">
    <collision><origin xyz="0 0.0185 0.011" rpy="0 0 0"/><geometry><box size="0.022 0.015 0.02"/></geometry></collision>
    <collision><origin xyz="0 0.0068 0.0022" rpy="0 0 0"/><geometry><box size="0.022 0.0088 0.0038"/></geometry></collision>
    <collision><origin xyz="0 0.0159 0.02835" rpy="0.5235987755982988 0 0"/><geometry><box size="0.0175 0.007 0.0235"/></geometry></collision>
    <collision><origin xyz="0 0.00758 0.04525" rpy="0 0 0"/><geometry><box size="0.0175 0.0152 0.0185"/></geometry></collision>
  </link>
</robot>
