<?xml version="1.0"?>
<!--
  planar2: the paper's torque-sensed 2-DOF arm moving in a vertical plane.

  Joint 1 turns about the world +y axis (see docs/robots.md): the joint-1 frame has its x axis pointing down (world -z) and its z axis
  along world +y, so q = 0 is the arm hanging down and the gravity torques are
  (MX1 + M2*L1)*g*sin(q1) + MX2*g*sin(q1+q2) and MX2*g*sin(q1+q2), the sin q1 /
  sin(q1+q2) columns of the paper's section 4.1.  Links extend along their
  own x axis; joint 2 sits at x = L1 = 0.30 m of link 1.

  Numbers (chosen so that the paper's identified scale is met):
    link 1: m1 = 1.2 kg, c1 = 0.22 m, Izz_c = m1*0.3^2/12 = 0.009 kg m^2
    link 2: m2 = 0.5 kg, c2 = 0.25 m, Izz_c = m2*0.3^2/12 = 0.00375 kg m^2
    p3 = m2*c2^2 + Izz_c2 = 0.035, p4 = g*(m1*c1 + m2*L1) = 4.061 N m,
    p5 = g*m2*c2 = 1.226 N m    (paper: 0.033, 4.05, 1.26)
  Friction (<dynamics damping = viscous Fv, friction = Coulomb Fc>):
    Fv = 0.07 / 0.03 N m s/rad, Fc = 0.25 / 0.09 N m   (paper: near these)
  Limits: |q| <= 3.14 rad, |dq| <= 5.2 rad/s (the paper's); effort 15 / 6 N m.
  Acceleration limits (4.5 rad/s^2), gear ratio 80 and the encoder are not
  URDF fields: they are in dynid_env/robots.py.
-->
<robot name="planar2">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry><box size="0.08 0.08 0.08"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0.06 0" rpy="-1.5707963267948966 1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" velocity="5.2" effort="15"/>
    <dynamics damping="0.07" friction="0.25"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.22 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.009" iyz="0" izz="0.009"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.30"/></geometry>
      <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.30 0 0.04" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" velocity="5.2" effort="6"/>
    <dynamics damping="0.03" friction="0.09"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.00375" iyz="0" izz="0.00375"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.015" length="0.30"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
  </link>
</robot>
