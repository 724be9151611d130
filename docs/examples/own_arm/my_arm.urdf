<?xml version="1.0"?>
<!-- A 7-joint arm with a two-finger gripper (finger2 mimics finger1): the worked example of docs/robots.md. -->
<robot name="my_arm">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.025" />
      <mass value="5.0" />
      <inertia ixx="0.0104167" iyy="0.0104167" izz="0.01875" ixy="0" ixz="0" iyz="0" />
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.1" />
      <mass value="3.0" />
      <inertia ixx="0.0125" iyy="0.0125" izz="0.005" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" />
      <geometry>
        <box size="0.1 0.1 0.2" />
      </geometry>
    </visual>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base_link" />
    <child link="link1" />
    <origin xyz="0 0 0.12" />
    <axis xyz="0 0 1" />
    <limit lower="-2.8" upper="2.8" velocity="2.0" effort="80.0" />
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.15" />
      <mass value="2.5" />
      <inertia ixx="0.0204375" iyy="0.0204375" izz="0.003375" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0.15" />
      <geometry>
        <box size="0.09 0.09 0.3" />
      </geometry>
    </visual>
  </link>
  <joint name="j2" type="revolute">
    <parent link="link1" />
    <child link="link2" />
    <origin xyz="0 0 0.20" />
    <axis xyz="0 1 0" />
    <limit lower="-2.8" upper="2.8" velocity="2.0" effort="80.0" />
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.1" />
      <mass value="2.0" />
      <inertia ixx="0.00773333" iyy="0.00773333" izz="0.00213333" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" />
      <geometry>
        <box size="0.08 0.08 0.2" />
      </geometry>
    </visual>
  </link>
  <joint name="j3" type="revolute">
    <parent link="link2" />
    <child link="link3" />
    <origin xyz="0.02 0 0.30" />
    <axis xyz="0 0 1" />
    <limit lower="-2.8" upper="2.8" velocity="2.0" effort="80.0" />
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.14" />
      <mass value="1.8" />
      <inertia ixx="0.01272" iyy="0.01272" izz="0.00192" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0.14" />
      <geometry>
        <box size="0.08 0.08 0.28" />
      </geometry>
    </visual>
  </link>
  <joint name="j4" type="revolute">
    <parent link="link3" />
    <child link="link4" />
    <origin xyz="0 0 0.20" />
    <axis xyz="0 1 0" />
    <limit lower="-2.8" upper="2.8" velocity="2.0" effort="80.0" />
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.06" />
      <mass value="1.2" />
      <inertia ixx="0.00193" iyy="0.00193" izz="0.00098" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0.06" />
      <geometry>
        <box size="0.07 0.07 0.12" />
      </geometry>
    </visual>
  </link>
  <joint name="j5" type="revolute">
    <parent link="link4" />
    <child link="link5" />
    <origin xyz="-0.02 0 0.28" />
    <axis xyz="0 0 1" />
    <limit lower="-2.8" upper="2.8" velocity="2.0" effort="80.0" />
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.04" />
      <mass value="0.8" />
      <inertia ixx="0.000666667" iyy="0.000666667" izz="0.00048" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0.04" />
      <geometry>
        <box size="0.06 0.06 0.08" />
      </geometry>
    </visual>
  </link>
  <joint name="j6" type="revolute">
    <parent link="link5" />
    <child link="link6" />
    <origin xyz="0 0 0.12" />
    <axis xyz="0 1 0" />
    <limit lower="-2.8" upper="2.8" velocity="2.0" effort="80.0" />
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.025" />
      <mass value="0.4" />
      <inertia ixx="0.000166667" iyy="0.000166667" izz="0.000166667" ixy="0" ixz="0" iyz="0" />
    </inertial>
    <visual>
      <origin xyz="0 0 0.025" />
      <geometry>
        <box size="0.05 0.05 0.05" />
      </geometry>
    </visual>
  </link>
  <joint name="j7" type="revolute">
    <parent link="link6" />
    <child link="link7" />
    <origin xyz="0 0 0.08" />
    <axis xyz="1 0 0" />
    <limit lower="-2.8" upper="2.8" velocity="2.0" effort="80.0" />
  </joint>
  <link name="tool" />
  <joint name="tool_joint" type="fixed">
    <parent link="link7" />
    <child link="tool" />
    <origin xyz="0 0 0.06" />
  </joint>
  <link name="finger1_link">
    <inertial>
      <origin xyz="0 0 0.02" />
      <mass value="0.05" />
      <inertia ixx="7.08333e-06" iyy="7.08333e-06" izz="8.33333e-07" ixy="0" ixz="0" iyz="0" />
    </inertial>
  </link>
  <joint name="finger1" type="prismatic">
    <parent link="link7" />
    <child link="finger1_link" />
    <origin xyz="0 0.02 0.02" />
    <axis xyz="0 1 0" />
    <limit lower="0" upper="0.04" velocity="0.1" effort="20" />
  </joint>
  <link name="finger2_link">
    <inertial>
      <origin xyz="0 0 0.02" />
      <mass value="0.05" />
      <inertia ixx="7.08333e-06" iyy="7.08333e-06" izz="8.33333e-07" ixy="0" ixz="0" iyz="0" />
    </inertial>
  </link>
  <joint name="finger2" type="prismatic">
    <parent link="link7" />
    <child link="finger2_link" />
    <origin xyz="0 -0.02 0.02" />
    <axis xyz="0 -1 0" />
    <limit lower="0" upper="0.04" velocity="0.1" effort="20" />
    <mimic joint="finger1" multiplier="1" />
  </joint>
</robot>
