<?xml version="1.0"?>
<!--
  Schunk PowerCube LWA3 ("lwa" geometry) + BarrettHand BH8-280, for the planner (src/kinematics,
  src/collision). The simulator reads the MJCF (models/powercube_lwa3.xml,
  models/barrett_bh8_280.xml); tests check that both give the same `tcp` pose.
  Every figure is from shared HARDWARE.md; see the MJCF files for the source tags:
    link lengths 0.250 / 0.408 / 0.3165 / 0.1927 m, all DH a = 0 [COB-lwa];
    limits roll +-3.1415, pitch +-1.97 rad [COB-lwa HEAD];
    velocity = rated speed 0.436 0.436 0.419 0.419 0.436 0.436 0.873 rad/s [Krang datasheet];
    effort = peak torque 372 372 176 176 41.4 41.4 9.6 Nm [Krang];
    masses 5.991 5.735 4.215 3.670 2.313 2.058 1.120 kg [COB-lwa-v1];
    collision capsules diameter 0.132 / 0.112 / 0.090 / 0.080 m [COB-mesh].
  Hand: Barrett DH Aw 0.025, A1 0.050, A2 0.070, A3 0.050, Dw 0.076 m, distal bend 42 deg
  [BH-wiki280]; distal = proximal / 3 (mimic) [BH-man p.77]; palm cylinder r 0.045 m.
  The joint-space velocity limits of the hand are the driver defaults (1 rad/s fingers,
  0.7 rad/s spread) [RCPRG-ctl].
  Capsules are URDF <capsule radius length> (length of the cylindrical part, along z).
-->
<robot name="powercube_lwa3_bh8">
  <link name="arm_base">
    <collision><origin xyz="0 0 0.005"/><geometry><cylinder radius="0.075" length="0.01"/></geometry></collision>
  </link>
  <joint name="arm_1_joint" type="revolute">
    <parent link="arm_base"/><child link="arm_1_link"/>
    <origin xyz="0 0 0.0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1415" upper="3.1415" effort="372" velocity="0.436"/>
  </joint>
  <link name="arm_1_link">
    <inertial><origin xyz="0 0 0.14"/><mass value="5.991"/><inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.013"/></inertial>
    <collision><origin xyz="0 0 0.1125"/><geometry><cylinder radius="0.066" length="0.205"/></geometry></collision>
  </link>
  <joint name="arm_2_joint" type="revolute">
    <parent link="arm_1_link"/><child link="arm_2_link"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.97" upper="1.97" effort="372" velocity="0.436"/>
  </joint>
  <link name="arm_2_link">
    <inertial><origin xyz="0 0 0.03"/><mass value="5.735"/><inertia ixx="0.015" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="0.012"/></inertial>
    <collision><origin xyz="0 0 0.03"/><geometry><capsule radius="0.066" length="0.06"/></geometry></collision>
  </link>
  <joint name="arm_3_joint" type="revolute">
    <parent link="arm_2_link"/><child link="arm_3_link"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1415" upper="3.1415" effort="176" velocity="0.419"/>
  </joint>
  <link name="arm_3_link">
    <inertial><origin xyz="0 0 0.17"/><mass value="4.215"/><inertia ixx="0.045" ixy="0" ixz="0" iyy="0.045" iyz="0" izz="0.007"/></inertial>
    <collision><origin xyz="0 0 0.207"/><geometry><capsule radius="0.056" length="0.282"/></geometry></collision>
  </link>
  <joint name="arm_4_joint" type="revolute">
    <parent link="arm_3_link"/><child link="arm_4_link"/>
    <origin xyz="0 0 0.348" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.97" upper="1.97" effort="176" velocity="0.419"/>
  </joint>
  <link name="arm_4_link">
    <inertial><origin xyz="0 0 0.03"/><mass value="3.67"/><inertia ixx="0.008" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.006"/></inertial>
    <collision><origin xyz="0 0 0.03"/><geometry><capsule radius="0.056" length="0.06"/></geometry></collision>
  </link>
  <joint name="arm_5_joint" type="revolute">
    <parent link="arm_4_link"/><child link="arm_5_link"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1415" upper="3.1415" effort="41.4" velocity="0.436"/>
  </joint>
  <link name="arm_5_link">
    <inertial><origin xyz="0 0 0.13"/><mass value="2.313"/><inertia ixx="0.014" ixy="0" ixz="0" iyy="0.014" iyz="0" izz="0.0025"/></inertial>
    <collision><origin xyz="0 0 0.15625"/><geometry><capsule radius="0.045" length="0.2005"/></geometry></collision>
  </link>
  <joint name="arm_6_joint" type="revolute">
    <parent link="arm_5_link"/><child link="arm_6_link"/>
    <origin xyz="0 0 0.2565" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.97" upper="1.97" effort="41.4" velocity="0.436"/>
  </joint>
  <link name="arm_6_link">
    <inertial><origin xyz="0 0 0.03"/><mass value="2.058"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.002"/></inertial>
    <collision><origin xyz="0 0 0.03"/><geometry><capsule radius="0.045" length="0.06"/></geometry></collision>
  </link>
  <joint name="arm_7_joint" type="revolute">
    <parent link="arm_6_link"/><child link="arm_7_link"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1415" upper="3.1415" effort="9.6" velocity="0.873"/>
  </joint>
  <link name="arm_7_link">
    <inertial><origin xyz="0 0 0.07"/><mass value="1.12"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0009"/></inertial>
    <collision><origin xyz="0 0 0.08385"/><geometry><capsule radius="0.04" length="0.0777"/></geometry></collision>
  </link>
  <joint name="flange_joint" type="fixed">
    <parent link="arm_7_link"/><child link="flange"/><origin xyz="0 0 0.1327" rpy="0 0 0"/>
  </joint>
  <link name="flange">
    <collision><origin xyz="0 0 0.005"/><geometry><cylinder radius="0.045" length="0.01"/></geometry></collision>
  </link>
  <!-- tool-centre frame: on the hand axis 0.100 m past the flange, the grasp centre between the
       open fingers (0.015 m in front of the palm face) -->
  <joint name="tcp_joint" type="fixed">
    <parent link="flange"/><child link="tcp"/><origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
  <link name="tcp"/>
  <joint name="bh_base_joint" type="fixed">
    <parent link="flange"/><child link="bh_base"/><origin xyz="0 0 0.01" rpy="0 0 0"/>
  </joint>
  <link name="bh_base">
    <inertial><origin xyz="0 0 0.0375"/><mass value="0.634"/><inertia ixx="0.00063" ixy="0" ixz="0" iyy="0.00063" iyz="0" izz="0.00064"/></inertial>
    <collision name="bh_palm"><origin xyz="0 0 0.0375"/><geometry><cylinder radius="0.045" length="0.075"/></geometry></collision>
  </link>
  <joint name="bh_f1_spread" type="revolute">
    <parent link="bh_base"/><child link="bh_f1_knuckle"/>
    <origin xyz="-0.025 0 0.076" rpy="0 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="0" upper="3.14159" effort="4.6" velocity="0.7"/>
  </joint>
  <link name="bh_f1_knuckle">
    <inertial><origin xyz="0 -0.025 0"/><mass value="0.163"/><inertia ixx="4e-5" ixy="0" ixz="0" iyy="4e-5" iyz="0" izz="4e-5"/></inertial>
  </link>
  <joint name="bh_f1_proximal" type="revolute">
    <parent link="bh_f1_knuckle"/><child link="bh_f1_proximal"/>
    <origin xyz="0 -0.05 0" rpy="0 0 -1.5707963267948966"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.443" effort="4.6" velocity="1.0"/>
  </joint>
  <link name="bh_f1_proximal">
    <inertial><origin xyz="0.035 0 0"/><mass value="0.058"/><inertia ixx="3e-6" ixy="0" ixz="0" iyy="2.6e-5" iyz="0" izz="2.6e-5"/></inertial>
    <collision><origin xyz="0.035 0 0"/><geometry><box size="0.07 0.022 0.021"/></geometry></collision>
  </link>
  <joint name="bh_f1_distal" type="revolute">
    <parent link="bh_f1_proximal"/><child link="bh_f1_distal"/>
    <origin xyz="0.07 0 0" rpy="0 -0.7330382858376184 0"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.91" effort="4.6" velocity="0.34"/>
    <mimic joint="bh_f1_proximal" multiplier="0.3333333333333333" offset="0"/>
  </joint>
  <link name="bh_f1_distal">
    <inertial><origin xyz="0.025 0 0"/><mass value="0.034"/><inertia ixx="2e-6" ixy="0" ixz="0" iyy="8e-6" iyz="0" izz="8e-6"/></inertial>
    <collision><origin xyz="0.025 0 0"/><geometry><box size="0.05 0.022 0.021"/></geometry></collision>
  </link>
  <joint name="bh_f2_spread" type="revolute">
    <parent link="bh_base"/><child link="bh_f2_knuckle"/>
    <origin xyz="0.025 0 0.076" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="3.14159" effort="4.6" velocity="0.7"/>
    <mimic joint="bh_f1_spread" multiplier="1" offset="0"/>
  </joint>
  <link name="bh_f2_knuckle">
    <inertial><origin xyz="0 -0.025 0"/><mass value="0.163"/><inertia ixx="4e-5" ixy="0" ixz="0" iyy="4e-5" iyz="0" izz="4e-5"/></inertial>
  </link>
  <joint name="bh_f2_proximal" type="revolute">
    <parent link="bh_f2_knuckle"/><child link="bh_f2_proximal"/>
    <origin xyz="0 -0.05 0" rpy="0 0 -1.5707963267948966"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.443" effort="4.6" velocity="1.0"/>
  </joint>
  <link name="bh_f2_proximal">
    <inertial><origin xyz="0.035 0 0"/><mass value="0.058"/><inertia ixx="3e-6" ixy="0" ixz="0" iyy="2.6e-5" iyz="0" izz="2.6e-5"/></inertial>
    <collision><origin xyz="0.035 0 0"/><geometry><box size="0.07 0.022 0.021"/></geometry></collision>
  </link>
  <joint name="bh_f2_distal" type="revolute">
    <parent link="bh_f2_proximal"/><child link="bh_f2_distal"/>
    <origin xyz="0.07 0 0" rpy="0 -0.7330382858376184 0"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.91" effort="4.6" velocity="0.34"/>
    <mimic joint="bh_f2_proximal" multiplier="0.3333333333333333" offset="0"/>
  </joint>
  <link name="bh_f2_distal">
    <inertial><origin xyz="0.025 0 0"/><mass value="0.034"/><inertia ixx="2e-6" ixy="0" ixz="0" iyy="8e-6" iyz="0" izz="8e-6"/></inertial>
    <collision><origin xyz="0.025 0 0"/><geometry><box size="0.05 0.022 0.021"/></geometry></collision>
  </link>
  <joint name="bh_f3_proximal" type="revolute">
    <parent link="bh_base"/><child link="bh_f3_proximal"/>
    <origin xyz="0 0.05 0.076" rpy="0 0 1.5707963267948966"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.443" effort="4.6" velocity="1.0"/>
  </joint>
  <link name="bh_f3_proximal">
    <inertial><origin xyz="0.035 0 0"/><mass value="0.058"/><inertia ixx="3e-6" ixy="0" ixz="0" iyy="2.6e-5" iyz="0" izz="2.6e-5"/></inertial>
    <collision><origin xyz="0.035 0 0"/><geometry><box size="0.07 0.022 0.021"/></geometry></collision>
  </link>
  <joint name="bh_f3_distal" type="revolute">
    <parent link="bh_f3_proximal"/><child link="bh_f3_distal"/>
    <origin xyz="0.07 0 0" rpy="0 -0.7330382858376184 0"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.91" effort="4.6" velocity="0.34"/>
    <mimic joint="bh_f3_proximal" multiplier="0.3333333333333333" offset="0"/>
  </joint>
  <link name="bh_f3_distal">
    <inertial><origin xyz="0.025 0 0"/><mass value="0.034"/><inertia ixx="2e-6" ixy="0" ixz="0" iyy="8e-6" iyz="0" izz="8e-6"/></inertial>
    <collision><origin xyz="0.025 0 0"/><geometry><box size="0.05 0.022 0.021"/></geometry></collision>
  </link>
</robot>
