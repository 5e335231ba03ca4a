<?xml version="1.0"?>
<!-- A synthetic xArm7-like arm for the tests (no xArm7 URDF ships with pybullet_data and the
     machine has no network): the UFactory xArm7's kinematics (d1 = 0.267, d3 = 0.293, a3 = 0.0525,
     a4 = 0.0775, d5 = 0.3425, a6 = 0.076, d7 = 0.097 m), joint limits, efforts and link masses as in
     the published xArm7 description (rounded), with plausible, physically consistent inertia
     tensors.  The point is the light wrist: link 7 has 0.2 kg and ZZ7 = 1.4e-4 kg m^2 about its
     axis, and every joint has the URDF's damping 2 N m s/rad and friction 1 N m (issue 17 section 6). -->
<robot name="xarm7_like">
  <link name="link_base">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.09"/>
      <mass value="2.7"/>
      <inertia ixx="0.0049" ixy="0" ixz="0" iyy="0.0049" iyz="0" izz="0.0022"/>
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin rpy="0 0 0" xyz="-0.0042 0.0282 -0.0088"/>
      <mass value="2.38"/>
      <inertia ixx="0.0056" ixy="0" ixz="0" iyy="0.0049" iyz="0" izz="0.0032"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="link_base"/>
    <child link="link1"/>
    <origin rpy="0 0 0" xyz="0 0 0.267"/>
    <axis xyz="0 0 1"/>
    <limit effort="50.0" lower="-6.2832" upper="6.2832" velocity="3.14"/>
    <dynamics damping="2.0" friction="1.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin rpy="0 0 0" xyz="0 -0.128 0.026"/>
      <mass value="1.87"/>
      <inertia ixx="0.0283" ixy="0" ixz="0" iyy="0.0027" iyz="0" izz="0.0282"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin rpy="-1.5708 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="50.0" lower="-2.059" upper="2.0944" velocity="3.14"/>
    <dynamics damping="2.0" friction="1.0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin rpy="0 0 0" xyz="0.042 -0.023 -0.0097"/>
      <mass value="1.64"/>
      <inertia ixx="0.0031" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.0021"/>
    </inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin rpy="1.5708 0 0" xyz="0 -0.293 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="30.0" lower="-6.2832" upper="6.2832" velocity="3.14"/>
    <dynamics damping="2.0" friction="1.0"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin rpy="0 0 0" xyz="0.067 -0.107 0.024"/>
      <mass value="1.73"/>
      <inertia ixx="0.0055" ixy="0" ixz="0" iyy="0.0041" iyz="0" izz="0.0054"/>
    </inertial>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin rpy="1.5708 0 0" xyz="0.0525 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="30.0" lower="-0.19198" upper="3.927" velocity="3.14"/>
    <dynamics damping="2.0" friction="1.0"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0.037 -0.080"/>
      <mass value="1.32"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.0048" iyz="0" izz="0.0011"/>
    </inertial>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin rpy="1.5708 0 0" xyz="0.0775 -0.3425 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="30.0" lower="-6.2832" upper="6.2832" velocity="3.14"/>
    <dynamics damping="2.0" friction="1.0"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin rpy="0 0 0" xyz="0.059 0.028 0.0068"/>
      <mass value="1.33"/>
      <inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0027" iyz="0" izz="0.003"/>
    </inertial>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin rpy="1.5708 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="20.0" lower="-1.69297" upper="3.14159" velocity="3.14"/>
    <dynamics damping="2.0" friction="1.0"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin rpy="0 0 0" xyz="0 -0.0046 -0.0127"/>
      <mass value="0.2"/>
      <inertia ixx="9.3e-05" ixy="0" ixz="0" iyy="9e-05" iyz="0" izz="0.000136"/>
    </inertial>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin rpy="-1.5708 0 0" xyz="0.076 0.097 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="20.0" lower="-6.2832" upper="6.2832" velocity="3.14"/>
    <dynamics damping="2.0" friction="1.0"/>
  </joint>
</robot>
