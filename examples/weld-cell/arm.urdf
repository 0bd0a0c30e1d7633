<robot name="puma560-full">
  <link name="base" />
  <link name="mount1" />
  <link name="body1">
    <collision name="link0">
      <origin xyz="0.0 0.0 0.33591499999999996" rpy="0.0 -0.0 0.0" />
      <geometry>
        <capsule radius="0.04" length="0.6718299999999999" />
      </geometry>
    </collision>
  </link>
  <link name="mount2" />
  <link name="body2">
    <collision name="link1">
      <origin xyz="0.2159 0.0 0.0" rpy="0.0 1.5707963267948966 0.0" />
      <geometry>
        <capsule radius="0.04" length="0.4318" />
      </geometry>
    </collision>
  </link>
  <link name="mount3" />
  <link name="body3">
    <collision name="link2">
      <origin xyz="0.01015 0.0 0.075025" rpy="0.0 0.13447179528216183 0.0" />
      <geometry>
        <capsule radius="0.04" length="0.15141694918337245" />
      </geometry>
    </collision>
  </link>
  <link name="mount4" />
  <link name="body4">
    <collision name="link3">
      <origin xyz="0.0 0.0 0.2159" rpy="0.0 -0.0 0.0" />
      <geometry>
        <capsule radius="0.04" length="0.4318" />
      </geometry>
    </collision>
  </link>
  <link name="mount5" />
  <link name="body5" />
  <link name="mount6" />
  <link name="body6" />
  <link name="flange" />
  <link name="tool" />
  <joint name="C0" type="fixed">
    <parent link="base" />
    <child link="mount1" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
  </joint>
  <joint name="q1" type="revolute">
    <parent link="mount1" />
    <child link="body1" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-2.792526803190927" upper="2.792526803190927" effort="0" velocity="0" />
  </joint>
  <joint name="C1" type="fixed">
    <parent link="body1" />
    <child link="mount2" />
    <origin xyz="0.0 0.0 0.6718299999999999" rpy="1.5707963267948966 -0.0 0.0" />
  </joint>
  <joint name="q2" type="revolute">
    <parent link="mount2" />
    <child link="body2" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-0.7853981633974483" upper="3.9269908169872414" effort="0" velocity="0" />
  </joint>
  <joint name="C2" type="fixed">
    <parent link="body2" />
    <child link="mount3" />
    <origin xyz="0.4318 0.0 0.0" rpy="0.0 -0.0 0.0" />
  </joint>
  <joint name="q3" type="revolute">
    <parent link="mount3" />
    <child link="body3" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-3.9269908169872414" upper="0.7853981633974483" effort="0" velocity="0" />
  </joint>
  <joint name="C3" type="fixed">
    <parent link="body3" />
    <child link="mount4" />
    <origin xyz="0.0203 0.0 0.15005" rpy="-1.5707963267948966 -0.0 0.0" />
  </joint>
  <joint name="q4" type="revolute">
    <parent link="mount4" />
    <child link="body4" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-1.9198621771937625" upper="2.9670597283903604" effort="0" velocity="0" />
  </joint>
  <joint name="C4" type="fixed">
    <parent link="body4" />
    <child link="mount5" />
    <origin xyz="0.0 0.0 0.4318" rpy="1.5707963267948966 -0.0 0.0" />
  </joint>
  <joint name="q5" type="revolute">
    <parent link="mount5" />
    <child link="body5" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-1.7453292519943295" upper="1.7453292519943295" effort="0" velocity="0" />
  </joint>
  <joint name="C5" type="fixed">
    <parent link="body5" />
    <child link="mount6" />
    <origin xyz="0.0 0.0 0.0" rpy="-1.5707963267948966 -0.0 0.0" />
  </joint>
  <joint name="q6" type="revolute">
    <parent link="mount6" />
    <child link="body6" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0 0 1" />
    <limit lower="-4.642575810304916" upper="4.642575810304916" effort="0" velocity="0" />
  </joint>
  <joint name="C6" type="fixed">
    <parent link="body6" />
    <child link="flange" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 -0.0 0.0" />
  </joint>
  <joint name="tool" type="fixed">
    <parent link="flange" />
    <child link="tool" />
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0" />
  </joint>
</robot>
