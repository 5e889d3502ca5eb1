<?xml version="1.0"?>
<!-- The Otto Bock hand prosthesis of the paper (Sec. 2), used as a calliper gripper: only the thumb
     and index fingertips touch the object. Its numbers and where they come from are in
     ottobock_calliper.toml (the geometry below is that file's former `finger_*`, `tcp_to_palm_m`,
     `tip_beyond_tcp_m`, `palm_half` and `wrist_*` values, re-expressed as URDF shapes).

     Frames: the root link `palm` is the hand frame itself: origin at the tool centre point (TCP,
     midway between the fingertip pads), +y the closing axis (thumb at -y, index at +y), +z the
     approach direction (the palm lies at negative z). Metres.

     The fingers are modelled as sliding pads (one rigid box each from the palm's front face to
     the fingertip), as the former model had them: the pads move straight along y and stay
     parallel; the prosthesis' real fingers swing about their knuckles (a calliper), which this
     model does not represent. At joint value 0 both pads' inner faces lie at y = 0 (closed); the
     joint value is each pad's distance from the TCP plane, half the opening.

     Two numbers are written with 17 digits on purpose: they are the former file's arithmetic
     (-0.095 - 0.035 - 0.035 - 0.040 = -0.20500000000000002 in binary floating point), kept bit
     for bit so that the paper campaign's trials stay identical. -->
<robot name="ottobock_calliper">
  <!-- Palm: 80 x 130 x 70 mm (x half 40 mm: an adult palm is 80-85 mm wide at the knuckles; y half
       65 mm: it carries both fingers at full opening, 100 mm + two 12 mm fingers + the thumb's
       base; z half 35 mm: the part of the palm that can touch the object). Its front face is
       95 mm behind the TCP (the finger depth `tcp_to_palm_m` of the former file: an adult
       size-7 3/4 index finger is 95-100 mm long; the paper's Fig. 9 needs at least 89.4 mm). -->
  <link name="palm">
    <collision>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <geometry><box size="0.08 0.13 0.07"/></geometry>
    </collision>
  </link>
  <!-- Wrist: quick-disconnect coupling and rotator, about 70 mm across and 80 mm long. -->
  <joint name="palm_to_wrist" type="fixed">
    <parent link="palm"/>
    <child link="wrist"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="wrist">
    <collision>
      <origin xyz="0 0 -0.20500000000000002" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.08"/></geometry>
    </collision>
  </link>
  <!-- Fingers: 20 mm wide (x), 12 mm thick (y, an adult index finger's middle phalanx with the
       glove), 107 mm long (z): from the palm's front face (95 mm behind the TCP) to 12 mm past it
       (half an adult distal phalanx pad). Travel 0-50 mm each: the 100 mm opening. The limits' effort and velocity are
       not read: the grip force is the TOML file's, the closing speed the drive's damping. -->
  <joint name="thumb" type="prismatic">
    <parent link="palm"/>
    <child link="thumb"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.05" effort="100" velocity="0.4"/>
  </joint>
  <link name="thumb">
    <collision>
      <origin xyz="0 -0.006 -0.0415" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.107"/></geometry>
    </collision>
  </link>
  <joint name="index" type="prismatic">
    <parent link="palm"/>
    <child link="index"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.05" effort="100" velocity="0.4"/>
  </joint>
  <link name="index">
    <collision>
      <origin xyz="0 0.006 -0.0415" rpy="0 0 0"/>
      <geometry><box size="0.02 0.012 0.107"/></geometry>
    </collision>
  </link>
</robot>
