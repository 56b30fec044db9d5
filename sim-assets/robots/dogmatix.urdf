<?xml version="1.0"?>
<!-- Dogmatix (thesis 1.3, 4.4): differential drive, wheel radius 0.2698 m, track 0.985 m (eq. 4.4), centred rear caster.
     base_link: centre of the drive-wheel axle projected on the ground (x forward, y left, z up; REP-103/105).
     Drive wheels: visual cylinders; collision spheres of the wheel radius (a point contact like a tyre on firm
     soil; a cylinder's line contact scrubs in turns and makes the track ill-defined). Camera: PlayStation Eye on the front head, 45 deg down (640x480, 56 or 75 deg field of view). -->
<robot name="dogmatix">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.1 0 0.45" rpy="0 0 0"/>
      <mass value="60.0"/>
      <inertia ixx="2.90000" ixy="0" ixz="0" iyy="5.45000" iyz="0" izz="7.45000"/>
    </inertial>
    <visual>
      <origin xyz="-0.1 0 0.45" rpy="0 0 0"/>
      <geometry><box size="1.0 0.7 0.3"/></geometry>
    </visual>
    <collision>
      <origin xyz="-0.1 0 0.45" rpy="0 0 0"/>
      <geometry><box size="1.0 0.7 0.3"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.4925 0.2698" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.09699" ixy="0" ixz="0" iyy="0.18198" iyz="0" izz="0.09699"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.2698" length="0.12"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.2698"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.4925 0.2698" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.09699" ixy="0" ixz="0" iyy="0.18198" iyz="0" izz="0.09699"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.2698" length="0.12"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.2698"/></geometry>
    </collision>
  </link>
  <joint name="caster_swivel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="caster_swivel"/>
    <origin xyz="-0.55 0 0.18" rpy="0 0 0"/>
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
    <origin xyz="-0.05 0 -0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="caster_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.00256" ixy="0" ixz="0" iyy="0.00256" iyz="0" izz="0.00256"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.08" length="0.06"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/>
    <child link="camera_link"/>
    <origin xyz="0.5 0 1.1" rpy="0 0.7853982 0"/>
  </joint>
  <link name="camera_link"/>
</robot>
