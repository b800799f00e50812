<?xml version="1.0"?>
<!--
  KUKA LWR IV, written for taskdsl (not copied from any published model file).

  Kinematics (FACTS.md, after the published DH parameters: alpha = [pi/2, -pi/2, -pi/2, pi/2,
  pi/2, -pi/2, 0], a = 0, d = [0.3105, 0, 0.40, 0, 0.39, 0, 0.078] m): joint axes from the
  base z, -y, z, y, z, -y, z; the arm points straight up at q = 0. Base to J2 0.3105 m
  (J1 sits on top of a 0.110 m base, J2 0.2005 m above it), J2 to J4 0.40 m, J4 to J6 0.39 m,
  J6 to flange 0.078 m. J3 and J5 sit half-way (their axes are along z, so where they sit on
  the z axis does not change the kinematics). J7 is placed at the wrist centre (J6), as in
  the DH convention (d6 = 0); the fixed "tool" link is the flange.

  Limits: +-170 deg (J1, J3, J5, J7), +-120 deg (J2, J4, J6); velocity 110/110/128/128/204/
  184/184 deg/s; torque 176/176/100/100/100/38/38 Nm (KUKA LWR IV data as summarized in
  FACTS.md), written here in rad and rad/s.

  Masses (FACTS.md, rounded figures of the LWR IV): base 1.2 kg, links 1-4 2.3 kg each,
  link5 1.6, link6 1.5, link7 0.1 kg (13.6 kg in all).

  Inertias are NOT copied from a published set (those disagree with each other): each link is
  modelled as a solid homogeneous cylinder along its link's z axis with the mass above,
  radius r and length h as listed, centre of mass at the cylinder centre; about the centre
  of mass Ixx = Iyy = m (3 r^2 + h^2) / 12, Izz = m r^2 / 2, products zero.
    link       m [kg]  r [m]   h [m]    centre z [m] (in the link frame, origin at its joint)
    base_link  1.2     0.07    0.11     0.055
    link1      2.3     0.06    0.2005   0.10025
    link2      2.3     0.06    0.2      0.1
    link3      2.3     0.06    0.2      0.1
    link4      2.3     0.06    0.195    0.0975
    link5      1.6     0.055   0.195    0.0975
    link6      1.5     0.055   0.11     0.0
    link7      0.1     0.04    0.078    0.039
  The lengths span joint to joint (link6: the wrist housing, 0.110 m centred on J6).
  The collision and visual shapes are the same cylinders (no meshes, no capsules, so that
  both Pinocchio's URDF parser and MuJoCo read this file).

  Armature (reflected rotor inertia) cannot be written in URDF: taskdsl sets it from
  taskdsl.model.robot.LWR4_ARMATURE in Pinocchio (model.armature) and the simulation sets
  the same value in MuJoCo (Robot.armature).
-->
<robot name="lwr4">
  <!-- Tells MuJoCo to keep fixed links (the tool frame) and every inertia as written. -->
  <mujoco>
    <compiler discardvisual="false" fusestatic="false" balanceinertia="false" strippath="false"/>
  </mujoco>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00268" ixy="0" ixz="0" iyy="0.00268" iyz="0" izz="0.00294"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.11"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.11"/></geometry>
    </collision>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.0097750479" ixy="0" ixz="0" iyy="0.0097750479" iyz="0" izz="0.00414"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2005"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2005"/></geometry>
    </collision>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.0097366667" ixy="0" ixz="0" iyy="0.0097366667" iyz="0" izz="0.00414"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </collision>
  </link>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.0097366667" ixy="0" ixz="0" iyy="0.0097366667" iyz="0" izz="0.00414"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </collision>
  </link>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.009358125" ixy="0" ixz="0" iyy="0.009358125" iyz="0" izz="0.00414"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.195"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.195"/></geometry>
    </collision>
  </link>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.00628" ixy="0" ixz="0" iyy="0.00628" iyz="0" izz="0.00242"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.195"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.0975" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.195"/></geometry>
    </collision>
  </link>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002646875" ixy="0" ixz="0" iyy="0.002646875" iyz="0" izz="0.00226875"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.11"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.11"/></geometry>
    </collision>
  </link>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.039" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="9.07e-05" ixy="0" ixz="0" iyy="9.07e-05" iyz="0" izz="8e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.039" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.078"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.039" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.078"/></geometry>
    </collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" velocity="1.9198621772" effort="176"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.2005" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" velocity="1.9198621772" effort="176"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" velocity="2.2340214426" effort="100"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" velocity="2.2340214426" effort="100"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.195" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" velocity="3.5604716741" effort="100"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.195" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0943951024" upper="2.0943951024" velocity="3.2114058237" effort="38"/>
  </joint>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597284" upper="2.9670597284" velocity="3.2114058237" effort="38"/>
  </joint>
  <!-- The flange: 0.078 m from J6 along the last axis. Massless, fixed to link7. -->
  <link name="tool"/>
  <joint name="tool_joint" type="fixed">
    <parent link="link7"/>
    <child link="tool"/>
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
  </joint>
</robot>
