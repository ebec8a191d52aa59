<?xml version="1.0"?>
<!-- The golf cart and its sensor mounts: the one description the driver, the simulator and the
     controllers read (agv_description.cart), published on /robot_description and /tf_static by
     description_publisher. REP-103/105: x forward, y left, z up; base_link is the midpoint of the
     drive axle on the ground, taken as the centroid. Edit this file for a real cart. -->
<robot name="agv_cart">
  <material name="body"><color rgba="0.85 0.85 0.80 1.0"/></material>
  <material name="tyre"><color rgba="0.10 0.10 0.10 1.0"/></material>
  <material name="sensor"><color rgba="0.20 0.40 0.80 1.0"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.75" rpy="0 0 0"/>
      <geometry><box size="2.4 1.2 1.0"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.75" rpy="0 0 0"/>
      <geometry><box size="2.4 1.2 1.0"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <mass value="300.0"/>
      <inertia ixx="61.0" ixy="0" ixz="0" iyy="169.0" iyz="0" izz="180.0"/>
    </inertial>
  </link>

  <!-- Drive wheels: track 0.9 m, radius 0.23 m (encoders and jog speeds in agv_motion). -->
  <link name="left_wheel_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.23" length="0.15"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.23" length="0.15"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel_link"/>
    <origin xyz="0 0.45 0.23" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="right_wheel_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.23" length="0.15"/></geometry>
      <material name="tyre"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.23" length="0.15"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel_link"/>
    <origin xyz="0 -0.45 0.23" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <!-- The line camera: 0.5 m ahead of base_link, 1.5 m high, tilted 45 degrees down. -->
  <link name="camera_link">
    <visual>
      <geometry><box size="0.08 0.12 0.06"/></geometry>
      <material name="sensor"/>
    </visual>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/>
    <child link="camera_link"/>
    <origin xyz="0.5 0 1.5" rpy="0 0.7853982 0"/>
  </joint>
  <link name="camera_optical_link"/>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_optical_link"/>
    <origin xyz="0 0 0" rpy="-1.5707963 0 -1.5707963"/>
  </joint>

  <!-- Six ultrasonic transducers, left to right, 0.5 m high; yaw +-60, +-20, 0 degrees.
       Their names are the topics sonar/<name> and the frames sonar_<name>_link. -->
  <link name="sonar_left_corner_link"/>
  <joint name="sonar_left_corner_joint" type="fixed">
    <parent link="base_link"/><child link="sonar_left_corner_link"/>
    <origin xyz="1.15 0.58 0.5" rpy="0 0 1.0472"/>
  </joint>
  <link name="sonar_left_front_link"/>
  <joint name="sonar_left_front_joint" type="fixed">
    <parent link="base_link"/><child link="sonar_left_front_link"/>
    <origin xyz="1.2 0.35 0.5" rpy="0 0 0.3491"/>
  </joint>
  <link name="sonar_center_left_link"/>
  <joint name="sonar_center_left_joint" type="fixed">
    <parent link="base_link"/><child link="sonar_center_left_link"/>
    <origin xyz="1.2 0.12 0.5" rpy="0 0 0"/>
  </joint>
  <link name="sonar_center_right_link"/>
  <joint name="sonar_center_right_joint" type="fixed">
    <parent link="base_link"/><child link="sonar_center_right_link"/>
    <origin xyz="1.2 -0.12 0.5" rpy="0 0 0"/>
  </joint>
  <link name="sonar_right_front_link"/>
  <joint name="sonar_right_front_joint" type="fixed">
    <parent link="base_link"/><child link="sonar_right_front_link"/>
    <origin xyz="1.2 -0.35 0.5" rpy="0 0 -0.3491"/>
  </joint>
  <link name="sonar_right_corner_link"/>
  <joint name="sonar_right_corner_joint" type="fixed">
    <parent link="base_link"/><child link="sonar_right_corner_link"/>
    <origin xyz="1.15 -0.58 0.5" rpy="0 0 -1.0472"/>
  </joint>
</robot>
