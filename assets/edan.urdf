<?xml version="1.0"?>
<!-- EDAN: Permobil F5 Corpus VS power wheelchair with the DLR LWR III arm and its extra base
     axis A0, as described in ../shared/ROBOT.md. Written for edan; public LWR4+ kinematics and
     masses, estimated chair numbers. Inertias are derived from solid cylinders/boxes of each
     part's size (Ixx = Iyy = m(3r^2 + h^2)/12, Izz = m r^2/2 for a cylinder along z), so every
     tensor is positive definite and satisfies the triangle inequality. Collision shapes are
     primitives only (boxes, cylinders) for fast simulation. Units: SI. -->
<robot name="edan">
  <!-- Frame C of the paper (Fig. 2): the drive-axle midpoint on the floor, x forward, y left, z up. Chassis and power module of the Permobil F5 (190 kg chair = 176 kg chassis + drive wheels + casters). Inertia: solid box 1.0 x 0.6 x 0.5 m. -->
  <link name="base_link">
    <inertial>
      <origin xyz="-0.15 0 0.4" rpy="0 0 0"/>
      <mass value="176"/>
      <inertia ixx="8.94667" ixy="0" ixz="0" iyy="18.3333" iyz="0" izz="19.9467"/>
    </inertial>
    <collision>
      <origin xyz="-0.05 0 0.445" rpy="0 0 0"/>
      <geometry><box size="1.15 0.64 0.45"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.05 0 0.445" rpy="0 0 0"/>
      <geometry><box size="1.15 0.64 0.45"/></geometry>
    </visual>
  </link>
  <!-- Driven front wheel, phi_1 of Eq. (4); +y axis: positive rotation rolls the chair forward. r = 0.175 m, track l = 0.52 m. -->
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right"/>
    <origin xyz="0 -0.26 0.175" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="120" velocity="30"/>
  </joint>
  <!-- 5 kg pneumatic 14-inch wheel: solid cylinder r 0.175 m, width 0.08 m. -->
  <link name="wheel_right">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.0409479" ixy="0" ixz="0" iyy="0.0765625" iyz="0" izz="0.0409479"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.175" length="0.08"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.175" length="0.08"/></geometry>
    </visual>
  </link>
  <!-- Driven front wheel, phi_2 of Eq. (4); +y axis: positive rotation rolls the chair forward. r = 0.175 m, track l = 0.52 m. -->
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left"/>
    <origin xyz="0 0.26 0.175" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="120" velocity="30"/>
  </joint>
  <!-- 5 kg pneumatic 14-inch wheel: solid cylinder r 0.175 m, width 0.08 m. -->
  <link name="wheel_left">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.0409479" ixy="0" ixz="0" iyy="0.0765625" iyz="0" izz="0.0409479"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.175" length="0.08"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.175" length="0.08"/></geometry>
    </visual>
  </link>
  <!-- Passive caster swivel, beta_3 of Eq. (4): 0.48 m behind the drive axle; beta = 0 when the wheel trails straight behind (rolling forward). -->
  <joint name="caster_right_swivel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="caster_right_fork"/>
    <origin xyz="-0.48 -0.24 0.25" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" velocity="20"/>
  </joint>
  <!-- Caster fork, 0.8 kg box. -->
  <link name="caster_right_fork">
    <inertial>
      <origin xyz="-0.025 0 -0.07" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.00141333" ixy="0" ixz="0" iyy="0.00154667" iyz="0" izz="0.000346667"/>
    </inertial>
  </link>
  <!-- Caster wheel rolling, phi_3 of Eq. (4): trail 0.05 m behind the swivel axis, radius 0.10 m. -->
  <joint name="caster_right_wheel_joint" type="continuous">
    <parent link="caster_right_fork"/>
    <child link="caster_right_wheel"/>
    <origin xyz="-0.05 0 -0.15" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" velocity="40"/>
  </joint>
  <!-- 1.2 kg caster wheel: solid cylinder r 0.10 m, width 0.05 m. -->
  <link name="caster_right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00325" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.00325"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.1" length="0.05"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.1" length="0.05"/></geometry>
    </visual>
  </link>
  <!-- Passive caster swivel, beta_4 of Eq. (4): 0.48 m behind the drive axle; beta = 0 when the wheel trails straight behind (rolling forward). -->
  <joint name="caster_left_swivel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="caster_left_fork"/>
    <origin xyz="-0.48 0.24 0.25" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="0" velocity="20"/>
  </joint>
  <!-- Caster fork, 0.8 kg box. -->
  <link name="caster_left_fork">
    <inertial>
      <origin xyz="-0.025 0 -0.07" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.00141333" ixy="0" ixz="0" iyy="0.00154667" iyz="0" izz="0.000346667"/>
    </inertial>
  </link>
  <!-- Caster wheel rolling, phi_4 of Eq. (4): trail 0.05 m behind the swivel axis, radius 0.10 m. -->
  <joint name="caster_left_wheel_joint" type="continuous">
    <parent link="caster_left_fork"/>
    <child link="caster_left_wheel"/>
    <origin xyz="-0.05 0 -0.15" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0" velocity="40"/>
  </joint>
  <!-- 1.2 kg caster wheel: solid cylinder r 0.10 m, width 0.05 m. -->
  <link name="caster_left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00325" ixy="0" ixz="0" iyy="0.006" iyz="0" izz="0.00325"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.1" length="0.05"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.1" length="0.05"/></geometry>
    </visual>
  </link>
  <!-- Seat/user frame: seat centre 0.2 m behind the drive axle, 0.5 m high. -->
  <joint name="seat_joint" type="fixed">
    <parent link="base_link"/>
    <child link="user"/>
    <origin xyz="-0.2 0 0.5" rpy="0 0 0"/>
  </joint>
  <!-- The seated user as a 75 kg rigid load; the collision box is the user's keep-out volume. -->
  <link name="user">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="75"/>
      <inertia ixx="5.26563" ixy="0" ixz="0" iyy="5.26563" iyz="0" izz="2.53125"/>
    </inertial>
    <collision>
      <origin xyz="0.05 0 0.4" rpy="0 0 0"/>
      <geometry><box size="0.55 0.5 0.8"/></geometry>
    </collision>
    <visual>
      <origin xyz="0.05 0 0.4" rpy="0 0 0"/>
      <geometry><box size="0.55 0.5 0.8"/></geometry>
    </visual>
  </link>
  <!-- Computers and batteries of the arm (30 kg arm and electronics = arm mount 2 kg + arm 13.61 kg + hand 1.5 kg + 12.89 kg here). -->
  <joint name="electronics_joint" type="fixed">
    <parent link="base_link"/>
    <child link="electronics"/>
    <origin xyz="-0.4 0 0.3" rpy="0 0 0"/>
  </joint>
  <link name="electronics">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="12.89"/>
      <inertia ixx="0.214833" ixy="0" ixz="0" iyy="0.139642" iyz="0" izz="0.268542"/>
    </inertial>
  </link>
  <!-- Asus Xtion Pro Live on a mast, pitched 15 degrees down. -->
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/>
    <child link="camera_link"/>
    <origin xyz="0.25 0.15 1.25" rpy="0 0.26 0"/>
  </joint>
  <link name="camera_link">
  </link>
  <!-- Optical frame K: z along the view, x right, y down. -->
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_optical"/>
    <origin xyz="0 0 0" rpy="-1.5708 0 -1.5708"/>
  </joint>
  <link name="camera_optical">
  </link>
  <!-- Arm mount, frame W of the paper: on the right side, 0.3 m ahead of the drive axle, axes aligned with C. -->
  <joint name="arm_mount_joint" type="fixed">
    <parent link="base_link"/>
    <child link="arm_mount"/>
    <origin xyz="0.3 -0.4 0.45" rpy="0 0 0"/>
  </joint>
  <!-- Housing of the extra base axis A0 (2 kg box). -->
  <link name="arm_mount">
    <inertial>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.00406667" ixy="0" ixz="0" iyy="0.00406667" iyz="0" izz="0.0048"/>
    </inertial>
  </link>
  <!-- A0, EDAN's extra base axis: about the chair's forward axis; positive tilts the arm outward (to -y) and down. -->
  <joint name="arm_joint_0" type="revolute">
    <parent link="arm_mount"/>
    <child link="arm_link_0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="176" velocity="0.698132"/>
  </joint>
  <!-- LWR base, 1.21 kg: solid cylinder r 0.06 m, length 0.1105 m. -->
  <!-- Arm collision volumes: the LWR's links are round-ended tubes, capsules of the visual
       cylinder's radius and overall length (a capsule's length is its cylindrical part;
       links shorter than their diameter are spheres). -->
  <link name="arm_link_0">
    <inertial>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <mass value="1.21"/>
      <inertia ixx="0.0023202" ixy="0" ixz="0" iyy="0.0023202" iyz="0" izz="0.002178"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.1105"/></geometry>
    </visual>
  </link>
  <!-- A1 (LWR III / LWR4+): 0.1105 m above A0, axis (0, 0, 1), +-170 deg, 110 deg/s, 176 N m. -->
  <joint name="arm_joint_1" type="revolute">
    <parent link="arm_link_0"/>
    <child link="arm_link_1"/>
    <origin xyz="0 0 0.1105" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="176" velocity="1.91986"/>
  </joint>
  <!-- L1: 2.3 kg, centre of mass from the public CAD values; inertia of a solid cylinder r 0.06 m, length 0.2 m about the centre of mass. -->
  <link name="arm_link_1">
    <inertial>
      <origin xyz="0 0.023 0.118" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.00973667" ixy="0" ixz="0" iyy="0.00973667" iyz="0" izz="0.00414"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><capsule radius="0.06" length="0.08"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </visual>
  </link>
  <!-- A2 (LWR III / LWR4+): 0.2 m above A1, axis (0, -1, 0), +-120 deg, 110 deg/s, 176 N m. -->
  <joint name="arm_joint_2" type="revolute">
    <parent link="arm_link_1"/>
    <child link="arm_link_2"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="176" velocity="1.91986"/>
  </joint>
  <!-- L2: 2.3 kg, centre of mass from the public CAD values; inertia of a solid cylinder r 0.06 m, length 0.2 m about the centre of mass. -->
  <link name="arm_link_2">
    <inertial>
      <origin xyz="0 -0.033 0.074" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.00973667" ixy="0" ixz="0" iyy="0.00973667" iyz="0" izz="0.00414"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><capsule radius="0.06" length="0.08"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </visual>
  </link>
  <!-- A3 (LWR III / LWR4+): 0.2 m above A2, axis (0, 0, 1), +-170 deg, 128 deg/s, 100 N m. -->
  <joint name="arm_joint_3" type="revolute">
    <parent link="arm_link_2"/>
    <child link="arm_link_3"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="100" velocity="2.23402"/>
  </joint>
  <!-- L3: 2.3 kg, centre of mass from the public CAD values; inertia of a solid cylinder r 0.06 m, length 0.2 m about the centre of mass. -->
  <link name="arm_link_3">
    <inertial>
      <origin xyz="0 -0.023 0.118" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.00973667" ixy="0" ixz="0" iyy="0.00973667" iyz="0" izz="0.00414"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><capsule radius="0.06" length="0.08"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </visual>
  </link>
  <!-- Elbow frame: the centre of A4, moved by A0-A3 only (J_elbow of Eq. 20). -->
  <joint name="elbow_joint" type="fixed">
    <parent link="arm_link_3"/>
    <child link="elbow"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
  </joint>
  <link name="elbow">
  </link>
  <!-- A4 (LWR III / LWR4+): 0.2 m above A3, axis (0, 1, 0), +-120 deg, 128 deg/s, 100 N m. -->
  <joint name="arm_joint_4" type="revolute">
    <parent link="arm_link_3"/>
    <child link="arm_link_4"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="100" velocity="2.23402"/>
  </joint>
  <!-- L4: 2.3 kg, centre of mass from the public CAD values; inertia of a solid cylinder r 0.06 m, length 0.19 m about the centre of mass. -->
  <link name="arm_link_4">
    <inertial>
      <origin xyz="0 0.033 0.074" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.00898917" ixy="0" ixz="0" iyy="0.00898917" iyz="0" izz="0.00414"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><capsule radius="0.06" length="0.07"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.19"/></geometry>
    </visual>
  </link>
  <!-- A5 (LWR III / LWR4+): 0.19 m above A4, axis (0, 0, 1), +-170 deg, 204 deg/s, 100 N m. -->
  <joint name="arm_joint_5" type="revolute">
    <parent link="arm_link_4"/>
    <child link="arm_link_5"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="100" velocity="3.56047"/>
  </joint>
  <!-- L5: 1.6 kg, centre of mass from the public CAD values; inertia of a solid cylinder r 0.055 m, length 0.2 m about the centre of mass. -->
  <link name="arm_link_5">
    <inertial>
      <origin xyz="0 0.021 0.086" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.00654333" ixy="0" ixz="0" iyy="0.00654333" iyz="0" izz="0.00242"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><capsule radius="0.055" length="0.09"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.2"/></geometry>
    </visual>
  </link>
  <!-- A6 (LWR III / LWR4+): 0.2 m above A5, axis (0, -1, 0), +-120 deg, 184 deg/s, 38 N m. -->
  <joint name="arm_joint_6" type="revolute">
    <parent link="arm_link_5"/>
    <child link="arm_link_6"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.0944" upper="2.0944" effort="38" velocity="3.21141"/>
  </joint>
  <!-- L6: 1.49 kg, centre of mass from the public CAD values; inertia of a solid cylinder r 0.05 m, length 0.078 m about the centre of mass. -->
  <link name="arm_link_6">
    <inertial>
      <origin xyz="0 -0.0045 -0.003" rpy="0 0 0"/>
      <mass value="1.49"/>
      <inertia ixx="0.00168668" ixy="0" ixz="0" iyy="0.00168668" iyz="0" izz="0.0018625"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.039" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.039" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.078"/></geometry>
    </visual>
  </link>
  <!-- A7 (LWR III / LWR4+): 0.078 m above A6, axis (0, 0, 1), +-170 deg, 184 deg/s, 38 N m. -->
  <joint name="arm_joint_7" type="revolute">
    <parent link="arm_link_6"/>
    <child link="arm_link_7"/>
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="38" velocity="3.21141"/>
  </joint>
  <!-- L7: 0.11 kg, centre of mass from the public CAD values; inertia of a solid cylinder r 0.04 m, length 0.03 m about the centre of mass. -->
  <link name="arm_link_7">
    <inertial>
      <origin xyz="0 0 -0.016" rpy="0 0 0"/>
      <mass value="0.11"/>
      <inertia ixx="5.225e-05" ixy="0" ixz="0" iyy="5.225e-05" iyz="0" izz="8.8e-05"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.015" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 -0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
    </visual>
  </link>
  <!-- Flange (arm_link_7 origin) to the DLR-HIT hand. -->
  <joint name="hand_joint" type="fixed">
    <parent link="arm_link_7"/>
    <child link="hand"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- Five-finger hand as a 1.5 kg rigid load (box 0.1 x 0.08 x 0.15 m). -->
  <link name="hand">
    <inertial>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0036125" ixy="0" ixz="0" iyy="0.0040625" iyz="0" izz="0.00205"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><box size="0.1 0.08 0.15"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><box size="0.1 0.08 0.15"/></geometry>
    </visual>
  </link>
  <!-- Palm/tool frame E, 0.15 m from the flange: the end-effector of Eqs. (5), (7), (19). -->
  <joint name="tcp_joint" type="fixed">
    <parent link="hand"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
  </joint>
  <link name="tcp">
  </link>
</robot>
