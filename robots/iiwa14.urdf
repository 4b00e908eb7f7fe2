<?xml version="1.0"?>
<!--
  KUKA LBR iiwa 14 R820, kinematic model for rnnctl.

  Source of the numbers: KUKA LBR iiwa 14 R820 specification / data sheet (KUKA Roboter
  GmbH, "LBR iiwa 7 R800, LBR iiwa 14 R820" specifications: principal dimensions and axis data):
    base -> axis 2:  360 mm (axis 1 placed at 157.5 mm, as in KUKA's CAD / iiwa_stack)
    axis 2 -> axis 4: 420 mm, axis 4 -> axis 6: 400 mm, axis 6 -> flange: 126 mm
    range of motion: A1 +-170, A2 +-120, A3 +-170, A4 +-120, A5 +-170, A6 +-120, A7 +-175 deg
    maximum axis speed: A1 85, A2 85, A3 100, A4 75, A5 130, A6 135, A7 135 deg/s
  Limits below are converted to rad and rad/s.

  Sign convention (our choice): in the zero pose the arm points straight up (+z); every
  link frame is aligned with the world frame; joints 1, 3, 5, 7 turn about +z and
  joints 2, 4, 6 about +y (positive angle tilts the distal links towards +x).
  KUKA's controller uses the opposite sign on A4 (and iiwa_stack on A2/A4/A6 axes);
  convert signs when comparing with data from the real robot.

  Collision geometry: one simple cylinder per link (radius 50-75 mm), approximating the
  housings; the critical points of iiwa14.toml use the same radii. Masses and inertias are
  nominal values that rnnctl never reads (kinematic control only).
-->
<robot name="iiwa14">
  <link name="base_link">
    <collision><origin xyz="0 0 0.07875"/><geometry><cylinder radius="0.08" length="0.1575"/></geometry></collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.1575" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" velocity="1.483530" effort="176"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0 0 0.1013"/><mass value="2.0"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.10125"/><geometry><cylinder radius="0.075" length="0.2025"/></geometry></collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.2025" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.094395" velocity="1.483530" effort="176"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0 0 0.1022"/><mass value="2.0"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.10225"/><geometry><cylinder radius="0.075" length="0.2045"/></geometry></collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.2045" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" velocity="1.745329" effort="176"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0 0 0.1077"/><mass value="2.0"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.10775"/><geometry><cylinder radius="0.07" length="0.2155"/></geometry></collision>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.2155" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.094395" velocity="1.308997" effort="176"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0 0 0.0922"/><mass value="2.0"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.09225"/><geometry><cylinder radius="0.07" length="0.1845"/></geometry></collision>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0.1845" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" velocity="2.268928" effort="176"/>
  </joint>
  <link name="link5">
    <inertial><origin xyz="0 0 0.1077"/><mass value="2.0"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.10775"/><geometry><cylinder radius="0.065" length="0.2155"/></geometry></collision>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.2155" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.094395" upper="2.094395" velocity="2.356194" effort="176"/>
  </joint>
  <link name="link6">
    <inertial><origin xyz="0 0 0.0405"/><mass value="2.0"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.04050"/><geometry><cylinder radius="0.06" length="0.081"/></geometry></collision>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="0 0 0.081" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.054326" upper="3.054326" velocity="2.356194" effort="176"/>
  </joint>
  <link name="link7">
    <inertial><origin xyz="0 0 0.0225"/><mass value="2.0"/><inertia ixx="0.01" iyy="0.01" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.02250"/><geometry><cylinder radius="0.05" length="0.045"/></geometry></collision>
  </link>
  <joint name="flange_joint" type="fixed">
    <parent link="link7"/><child link="flange"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
  </joint>
  <link name="flange"/>
</robot>
