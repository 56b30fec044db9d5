<?xml version="1.0"?>
<!-- Asterix (thesis 1.3): tractor track width 1.5 m so the wheels run in the tractor tracks; the rear caster is mounted off-centre, in the left wheel's track, so it never runs over the crop.
     base_link: centre of the drive-wheel axle projected on the ground (x forward, y left, z up; REP-103/105).
     Drive wheels: visual cylinders; collision spheres of the wheel radius (a point contact like a tyre on firm
     soil; a cylinder's line contact scrubs in turns and makes the track ill-defined). Camera: forward camera, 45 deg down (640x480). -->
<robot name="asterix">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.2 0 0.6" rpy="0 0 0"/>
      <mass value="120.0"/>
      <inertia ixx="27.20000" ixy="0" ixz="0" iyy="21.20000" iyz="0" izz="45.20000"/>
    </inertial>
    <visual>
      <origin xyz="-0.2 0 0.6" rpy="0 0 0"/>
      <geometry><box size="1.4 1.6 0.4"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.2 0 0.6" rpy="0 0 0"/>
      <geometry><box size="1.4 1.6 0.4"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.75 0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.19500" ixy="0" ixz="0" iyy="0.36000" iyz="0" izz="0.19500"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.3" length="0.15"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.3"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.75 0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.19500" ixy="0" ixz="0" iyy="0.36000" iyz="0" izz="0.19500"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.3" length="0.15"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.3"/></geometry>
    </collision>
  </link>
  <joint name="caster_swivel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="caster_swivel"/>
    <origin xyz="-0.9 0.75 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="caster_swivel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00100" ixy="0" ixz="0" iyy="0.00100" iyz="0" izz="0.00100"/>
    </inertial>
  </link>
  <joint name="caster_wheel_joint" type="continuous">
    <parent link="caster_swivel"/>
    <child link="caster_wheel"/>
    <origin xyz="-0.05 0 -0.11" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="caster_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00324" ixy="0" ixz="0" iyy="0.00324" iyz="0" izz="0.00324"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.09" length="0.06"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
    </collision>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/>
    <child link="camera_link"/>
    <origin xyz="0.6 0 1.3" rpy="0 0.7853982 0"/>
  </joint>
  <link name="camera_link"/>
</robot>
