<?xml version="1.0"?>
<!--
  z1_like: a 6-joint arm modelled on the Unitree Z1 (a light 4.5 kg cobot, 0.74 m reach), written
  for dynid-env from the arm's published figures; not the manufacturer's URDF.  Its point: the
  shoulder and elbow ranges are one-sided, q = 0 is the folded transport posture and zero is not
  inside the range of joint 3 (the middle of every range is the home posture of `dynid design`):

    joint 2 (shoulder pitch) in [0, 2.97]:  q2 = 0 puts the upper arm horizontal, pointing back;
                                            q2 = pi/2 upright; 2.97 forward, nearly horizontal
    joint 3 (elbow)          in [-2.88, 0]: q3 = 0 folds the forearm back onto the upper arm

  Geometry: shoulder 0.1035 m above the mounting plate, upper arm 0.35 m, forearm 0.218 m with a
  0.057 m offset, wrist pitch -> wrist yaw 0.07 m, wrist yaw -> flange roll 0.049 m.
  Inertials: masses near the Z1's (base 0.47, then 0.67, 1.52, 0.92, 0.55, 0.55, 0.35 kg: the
  actuator housings dominate), each tensor a solid box or cylinder of the link's size about its
  centre of mass (so it is physically consistent: positive, triangle inequality), with small
  products of inertia on the upper arm and forearm.
  Limits: 33 N m (shoulder, elbow) and 13 N m (wrist), 3.14 rad/s (the Z1's 180 deg/s).
  Friction (<dynamics damping = viscous Fv N m s/rad, friction = Coulomb Fc N m>): harmonic-drive
  class, 0.3/0.5 on joints 1-3 and 0.1/0.2 on the wrist.  No acceleration limit (not a URDF field):
  pass one to `dynid design` (docs/your-arm.md).
-->
<robot name="z1_like">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.47"/>
      <inertia ixx="0.0004348" ixy="0" ixz="0" iyy="0.0004348" iyz="0" izz="0.0005875"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.06"/></geometry>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link01"/>
    <origin xyz="0 0 0.0585" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.618" upper="2.618" velocity="3.1415" effort="33"/>
    <dynamics damping="0.3" friction="0.5"/>
  </joint>

  <link name="link01">
    <inertial>
      <origin xyz="0 0 0.022" rpy="0 0 0"/>
      <mass value="0.67"/>
      <inertia ixx="0.0007914" ixy="0" ixz="0" iyy="0.0007914" iyz="0" izz="0.0006784"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.022" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link01"/>
    <child link="link02"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.967" velocity="3.1415" effort="33"/>
    <dynamics damping="0.3" friction="0.5"/>
  </joint>

  <link name="link02">
    <!-- the upper arm points along -x; the elbow actuator sits near the shoulder -->
    <inertial>
      <origin xyz="-0.13 0 0.004" rpy="0 0 0"/>
      <mass value="1.52"/>
      <inertia ixx="0.0009183" ixy="0" ixz="-0.0002" iyy="0.01605" iyz="0" izz="0.0159"/>
    </inertial>
    <visual>
      <origin xyz="-0.175 0 0" rpy="0 1.5707963 0"/>
      <geometry><box size="0.065 0.055 0.35"/></geometry>
    </visual>
  </link>

  <joint name="joint3" type="revolute">
    <parent link="link02"/>
    <child link="link03"/>
    <origin xyz="-0.35 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.88" upper="0" velocity="3.1415" effort="33"/>
    <dynamics damping="0.3" friction="0.5"/>
  </joint>

  <link name="link03">
    <inertial>
      <origin xyz="0.1 0 0.03" rpy="0 0 0"/>
      <mass value="0.92"/>
      <inertia ixx="0.0004677" ixy="0.00005" ixz="0.0001" iyy="0.004692" iyz="0" izz="0.004608"/>
    </inertial>
    <visual>
      <origin xyz="0.11 0 0.03" rpy="0 1.5707963 0"/>
      <geometry><box size="0.06 0.05 0.24"/></geometry>
    </visual>
  </link>

  <joint name="joint4" type="revolute">
    <parent link="link03"/>
    <child link="link04"/>
    <origin xyz="0.218 0 0.057" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.518" upper="1.518" velocity="3.1415" effort="13"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>

  <link name="link04">
    <inertial>
      <origin xyz="0.035 0 0.002" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.00033" ixy="0" ixz="0" iyy="0.0003896" iyz="0" izz="0.0003896"/>
    </inertial>
    <visual>
      <origin xyz="0.035 0 0" rpy="0 0 0"/>
      <geometry><box size="0.07 0.06 0.06"/></geometry>
    </visual>
  </link>

  <joint name="joint5" type="revolute">
    <parent link="link04"/>
    <child link="link05"/>
    <origin xyz="0.07 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.344" upper="1.344" velocity="3.1415" effort="13"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>

  <link name="link05">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.0003036" ixy="0" ixz="0" iyy="0.00033" iyz="0" izz="0.0003036"/>
    </inertial>
    <visual>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.055 0.06"/></geometry>
    </visual>
  </link>

  <joint name="joint6" type="revolute">
    <parent link="link05"/>
    <child link="link06"/>
    <origin xyz="0.0492 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.792" upper="2.792" velocity="3.1415" effort="13"/>
    <dynamics damping="0.1" friction="0.2"/>
  </joint>

  <link name="link06">
    <!-- flange and a tool-changer plate; its centre of mass a little off the roll axis -->
    <inertial>
      <origin xyz="0.025 0.002 0.003" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.0002144" ixy="0" ixz="0" iyy="0.0001801" iyz="0" izz="0.0001801"/>
    </inertial>
    <visual>
      <origin xyz="0.025 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.035" length="0.05"/></geometry>
    </visual>
  </link>
</robot>
