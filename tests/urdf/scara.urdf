<?xml version="1.0"?>
<!-- A horizontal two-link arm (joints about the vertical, a planar three-link arm's shape with
     two links): gravity acts along the joint axes, in no link's plane of bending. -->
<robot name="scara">
  <link name="world"/>
  <joint name="mount" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0 0 0.5"/></joint>
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm1"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="10" velocity="1"/></joint>
  <link name="arm1"><inertial><origin xyz="0.2 0 0"/><mass value="1.2"/>
    <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
  <joint name="j2" type="revolute"><parent link="arm1"/><child link="arm2"/><origin xyz="0.4 0 0.05"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="10" velocity="1"/></joint>
  <link name="arm2"><inertial><origin xyz="0.2 0 0"/><mass value="0.8"/>
    <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial></link>
  <joint name="tool" type="fixed"><parent link="arm2"/><child link="tool0"/><origin xyz="0.3 0 0"/></joint>
  <link name="tool0"/>
</robot>
