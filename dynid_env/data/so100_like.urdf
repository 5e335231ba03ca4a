<?xml version="1.0"?>
<!--
  so100_like: a 5-joint hobby arm modelled on the open-source SO-100 (3D-printed links driven by
  STS3215-class serial-bus servos), written for dynid-env from the arm's published figures; not
  the project's URDF.  The gripper's jaw is not a joint here (locked, part of the last link).
  One-sided ranges, as on the SO-100, where q = 0 is the folded rest posture:

    shoulder_lift in [0, 3.32]:  q = 0 puts the upper arm horizontal, pointing back;
                                 pi/2 upright; 3.32 forward, a little below horizontal
    elbow_flex    in [0, 3.1]:   q = 0 folds the forearm back onto the upper arm; the joint axis
                                 is -y, so that unfolding is positive
    wrist_flex    in [-1.8, 1.7] and wrist_roll in [-2.74, 2.84]: off-centre

  Geometry: shoulder-lift axis 0.0304 m in front of and 0.0994 m above the pan axis's foot,
  upper arm 0.116 m with a 0.028 m kink, forearm 0.135 m, wrist 0.06 m, gripper to 0.09 m.
  Inertials: light printed links each carrying a 55 g servo (0.12, 0.105, 0.09, 0.065, 0.11 kg);
  every tensor a solid box of the link's size about its centre of mass (physically consistent).
  Limits: the servo's 1.9 N m stall torque (7.4 V), 4.7 rad/s (0.222 s per 60 deg).
  Friction (<dynamics damping = viscous Fv N m s/rad, friction = Coulomb Fc N m>): the gearbox's,
  0.02/0.05 at the shoulder down to 0.005/0.02 at the wrist roll.  Rotor inertia behind the
  1:345 gearbox is left out (the URDF has no field for it).  No acceleration limit: pass one to
  `dynid design` (docs/your-arm.md).
-->
<robot name="so100_like">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0.0001854" ixy="0" ixz="0" iyy="0.0002604" iyz="0" izz="0.0003417"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><box size="0.1 0.08 0.05"/></geometry>
    </visual>
  </link>

  <joint name="shoulder_pan" type="revolute">
    <parent link="base"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0.0452" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.92" upper="1.92" velocity="4.7" effort="1.9"/>
    <dynamics damping="0.02" friction="0.05"/>
  </joint>

  <link name="shoulder">
    <inertial>
      <origin xyz="0.01 0 0.03" rpy="0 0 0"/>
      <mass value="0.12"/>
      <inertia ixx="6.1e-05" ixy="0" ixz="0" iyy="5.625e-05" iyz="0" izz="4.525e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.01 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.045 0.05 0.06"/></geometry>
    </visual>
  </link>

  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder"/>
    <child link="upper_arm"/>
    <origin xyz="0.0304 0 0.0542" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="3.32" velocity="4.7" effort="1.9"/>
    <dynamics damping="0.02" friction="0.05"/>
  </joint>

  <link name="upper_arm">
    <!-- points along -x; the elbow servo sits at its far end -->
    <inertial>
      <origin xyz="-0.075 0 0.012" rpy="0 0 0"/>
      <mass value="0.105"/>
      <inertia ixx="2.472e-05" ixy="0" ixz="3e-06" iyy="0.0001317" iyz="0" izz="0.0001285"/>
    </inertial>
    <visual>
      <origin xyz="-0.058 0 0.014" rpy="0 0 0"/>
      <geometry><box size="0.116 0.035 0.04"/></geometry>
    </visual>
  </link>

  <joint name="elbow_flex" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="-0.116 0 0.028" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="3.1" velocity="4.7" effort="1.9"/>
    <dynamics damping="0.015" friction="0.04"/>
  </joint>

  <link name="forearm">
    <inertial>
      <origin xyz="0.07 0 0.003" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="1.594e-05" ixy="0" ixz="0" iyy="0.0001459" iyz="0" izz="0.0001434"/>
    </inertial>
    <visual>
      <origin xyz="0.0675 0 0" rpy="0 0 0"/>
      <geometry><box size="0.135 0.03 0.035"/></geometry>
    </visual>
  </link>

  <joint name="wrist_flex" type="revolute">
    <parent link="forearm"/>
    <child link="wrist"/>
    <origin xyz="0.135 0 0.005" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8" upper="1.7" velocity="4.7" effort="1.9"/>
    <dynamics damping="0.01" friction="0.03"/>
  </joint>

  <link name="wrist">
    <inertial>
      <origin xyz="0.03 0 -0.004" rpy="0 0 0"/>
      <mass value="0.065"/>
      <inertia ixx="1.151e-05" ixy="0" ixz="0" iyy="1.842e-05" iyz="0" izz="2.018e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.025 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.035 0.03"/></geometry>
    </visual>
  </link>

  <joint name="wrist_roll" type="revolute">
    <parent link="wrist"/>
    <child link="gripper"/>
    <origin xyz="0.06 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.74" upper="2.84" velocity="4.7" effort="1.9"/>
    <dynamics damping="0.005" friction="0.02"/>
  </joint>

  <link name="gripper">
    <!-- fixed jaw, jaw servo (off the roll axis) and the closed moving jaw -->
    <inertial>
      <origin xyz="0.045 0.008 -0.005" rpy="0 0 0"/>
      <mass value="0.11"/>
      <inertia ixx="2.59e-05" ixy="0" ixz="0" iyy="8.548e-05" iyz="0" izz="8.892e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.045 0 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.04 0.035"/></geometry>
    </visual>
  </link>
</robot>
