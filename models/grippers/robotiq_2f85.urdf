<?xml version="1.0"?>
<!-- A Robotiq 2F-85 style adaptive gripper, its linkage approximated.

     The approximation: the real 2F-85 moves each fingertip pad on a four-bar linkage (the pads
     stay parallel and sweep an arc that rises a few millimetres along the approach axis over the
     stroke) and, when the pads meet resistance low on the fingers, wraps the object (the adaptive,
     encompassing grip). This model keeps the parallel-pad grip only: each finger is one rigid
     body sliding straight along y (a prismatic joint, 0 .. 42.5 mm: the 85 mm stroke); the arc's
     rise and the encompassing grip are not modelled.

     Sources: stroke 85 mm, grip force 20-235 N and mass 0.925 kg: Robotiq 2F-85 product data
     (2F-85 & 2F-140 instruction manual, specifications). The TCP 145 mm in front of the
     coupling: the pinch site of the MuJoCo Menagerie model robotiq_2f85 (2f85.xml, `pinch`).
     The housing, finger and pad sizes below are an approximate envelope, not read from a drawing:
     the housing 70 mm x 90 mm x 100 mm (it must hold the linkage pivots that span the 85 mm
     stroke), the pads 22 mm wide (x), 8 mm thick (y), 38 mm long (z) centred on the TCP, and the
     outer finger link behind each pad 22 mm x 12 mm x 30 mm; replace them with the manual's
     dimension drawing before quoting geometry-dependent results.

     Frames: the root link `base` sits on the arm's flange (+z out of it, the approach direction);
     the fingers slide along ±y; the `right_finger` (-y) mimics the `left_finger` (+y) joint as
     the real gripper's single motor drives both. -->
<robot name="robotiq_2f85">
  <link name="base">
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.07 0.09 0.1"/></geometry>
    </collision>
  </link>
  <joint name="left_finger_joint" type="prismatic">
    <parent link="base"/>
    <child link="left_finger"/>
    <origin xyz="0 0 0.145" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.0425" effort="235" velocity="0.075"/>
  </joint>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="base"/>
    <child link="right_finger"/>
    <origin xyz="0 0 0.145" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.0425" effort="235" velocity="0.075"/>
    <mimic joint="left_finger_joint" multiplier="1" offset="0"/>
  </joint>
  <!-- Finger frames at the TCP: the pad's inner face at y = 0 when closed. -->
  <link name="left_finger">
    <collision><origin xyz="0 0.004 0" rpy="0 0 0"/><geometry><box size="0.022 0.008 0.038"/></geometry></collision>
    <collision><origin xyz="0 0.014 -0.034" rpy="0 0 0"/><geometry><box size="0.022 0.012 0.03"/></geometry></collision>
  </link>
  <link name="right_finger">
    <collision><origin xyz="0 -0.004 0" rpy="0 0 0"/><geometry><box size="0.022 0.008 0.038"/></geometry></collision>
    <collision><origin xyz="0 -0.014 -0.034" rpy="0 0 0"/><geometry><box size="0.022 0.012 0.03"/></geometry></collision>
  </link>
</robot>
