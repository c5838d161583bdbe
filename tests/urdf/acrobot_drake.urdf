<?xml version="1.0"?>
<!-- The shape of Drake's examples/acrobot/Acrobot.urdf: a default namespace on <robot>, drake:
     extension elements, an implicit `world`, and a chain that ends in a revolute joint (the
     tool point given by the tool offset option). Masses and lengths as Drake's (l1 = 1, l2 = 2). -->
<robot xmlns="https://drake.mit.edu" xmlns:drake="https://drake.mit.edu" name="Acrobot">
  <link name="base_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.01"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="upper_link">
    <inertial><origin xyz="0 0 -0.5" rpy="0 0 0"/><mass value="1"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="0.083" iyz="0" izz="1"/></inertial>
  </link>
  <link name="lower_link">
    <inertial><origin xyz="0 0 -1" rpy="0 0 0"/><mass value="1"/>
      <inertia ixx="1" ixy="0" ixz="0" iyy="0.33" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="base_weld" type="fixed">
    <parent link="world"/><child link="base_link"/><origin xyz="0 0 2"/>
  </joint>
  <joint name="shoulder" type="continuous">
    <parent link="base_link"/><child link="upper_link"/>
    <origin xyz="0 0.15 0"/><axis xyz="0 1 0"/><dynamics damping="0.1"/>
  </joint>
  <joint name="elbow" type="continuous">
    <parent link="upper_link"/><child link="lower_link"/>
    <origin xyz="0 0.1 -1"/><axis xyz="0 1 0"/><dynamics damping="0.1"/>
  </joint>
  <transmission type="SimpleTransmission" name="elbow_trans">
    <actuator name="elbow"/><joint name="elbow"/><mechanicalReduction>1</mechanicalReduction>
  </transmission>
  <drake:collision_filter_group name="group"><drake:member link="upper_link"/></drake:collision_filter_group>
</robot>
