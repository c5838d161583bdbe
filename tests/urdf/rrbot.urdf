<?xml version="1.0"?>
<!-- The shape of rrbot (gazebo_ros_demos, rrbot.xacro expanded): links 2, 1, 1 m tall, 0.1 m
     wide, joints 0.05 m inside the ends and 0.1 m apart along the axis; the last link carries a
     camera and a laser on fixed joints (so the tool link is named on the command line). -->
<robot name="rrbot">
  <link name="world"/>
  <joint name="fixed" type="fixed"><parent link="world"/><child link="link1"/></joint>
  <link name="link1">
    <inertial><origin xyz="0 0 1" rpy="0 0 0"/><mass value="1"/>
      <inertia ixx="1.0" ixy="0.0" ixz="0.0" iyy="1.0" iyz="0.0" izz="1.0"/></inertial>
  </link>
  <joint name="joint1" type="continuous">
    <parent link="link1"/><child link="link2"/><origin xyz="0 0.1 1.95" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><dynamics damping="0.7"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0 0 0.45" rpy="0 0 0"/><mass value="1"/>
      <inertia ixx="1.0" ixy="0.0" ixz="0.0" iyy="1.0" iyz="0.0" izz="1.0"/></inertial>
  </link>
  <joint name="joint2" type="continuous">
    <parent link="link2"/><child link="link3"/><origin xyz="0 0.1 0.9" rpy="0 0 0"/>
    <axis xyz="0 1 0"/><dynamics damping="0.7"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0 0 0.45" rpy="0 0 0"/><mass value="1"/>
      <inertia ixx="1.0" ixy="0.0" ixz="0.0" iyy="1.0" iyz="0.0" izz="1.0"/></inertial>
  </link>
  <joint name="hokuyo_joint" type="fixed">
    <axis xyz="0 1 0"/><origin xyz="0 0 0.975" rpy="0 0 0"/>
    <parent link="link3"/><child link="hokuyo_link"/>
  </joint>
  <link name="hokuyo_link">
    <inertial><mass value="1e-5"/><origin xyz="0 0 0" rpy="0 0 0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <joint name="camera_joint" type="fixed">
    <axis xyz="0 1 0"/><origin xyz="0.05 0 0.9" rpy="0 0 0"/>
    <parent link="link3"/><child link="camera_link"/>
  </joint>
  <link name="camera_link">
    <inertial><mass value="1e-5"/><origin xyz="0 0 0" rpy="0 0 0"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
  </link>
  <gazebo reference="link3"><mu1>0.2</mu1></gazebo>
</robot>
