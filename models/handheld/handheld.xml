<!--
  Handheld laminae-grinding robot H: MJCF for MuJoCo, generated from the bench's URDF by the command: surgbench model handheld, with format mjcf (issue 14). Do not edit: regenerate.
  The URDF's tree as bodies at the home pose (joint ref = home), ball joints as ball, the surgbench:loop_joint closures as connect equalities, masses and inertias as in the URDF (the base body is fixed to the world and keeps its mass).
  Step 0.0005 s; SI units.
-->
<mujoco model="surgbench_handheld">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast"/>
  <asset>
    <mesh name="base" file="meshes/base.stl"/>
    <mesh name="burr" file="meshes/burr.stl"/>
    <mesh name="link" file="meshes/link.stl"/>
    <mesh name="platform" file="meshes/platform.stl"/>
    <mesh name="slider" file="meshes/slider.stl"/>
    <mesh name="tool" file="meshes/tool.stl"/>
  </asset>
  <worldbody>
    <body name="base" pos="0 0 0" quat="0 1 0 0">
      <inertial pos="0 0 -0.1121550297862546" mass="0.629" fullinertia="0.005962426 0.005962426 0.0005961978 0 0 0"/>
      <geom name="base" type="mesh" mesh="base" rgba="0.35 0.35 0.38 1"/>
      <body name="slider_1" pos="0.038 0 0" quat="1 0 0 0">
        <inertial pos="0 0 0" mass="0.02" fullinertia="0.0000005333333 0.0000002133333 0.0000005333333 0 0 0"/>
        <joint name="slider_1_joint" type="slide" axis="0 0 1" range="0 0.025" ref="0" armature="235.15319446035502"/>
        <geom name="slider_1" type="mesh" mesh="slider" rgba="0.2 0.35 0.7 1"/>
        <body name="link_1a" pos="0 -0.006 0" quat="0.9850283700658119 0 -0.1723923146938108 0">
          <inertial pos="0 0 0.0265" mass="0.005" fullinertia="0.000001175417 0.000001175417 0.00000001 0 0 0"/>
          <joint name="link_1a_joint" type="ball"/>
          <geom name="link_1a" type="mesh" mesh="link" rgba="0.75 0.75 0.78 1"/>
          <body name="platform" pos="0 0 0.053" quat="0.9850283700658119 0 0.1723923146938108 0">
            <inertial pos="-0.02 0.006 0" mass="0.05" fullinertia="0.000007879167 0.000007879167 0.000015625 0 0 0"/>
            <joint name="platform_joint" type="ball"/>
            <geom name="platform" type="mesh" mesh="platform" rgba="0.9 0.55 0.15 1"/>
            <body name="tool" pos="-0.02 0.006 0" quat="1 0 0 0">
              <inertial pos="0 0 0.03466061760314946" mass="0.3" fullinertia="0.0003116635 0.0003116635 0.00001464698 0 0 0"/>
              <geom name="tool" type="mesh" mesh="tool" rgba="0.85 0.85 0.85 1"/>
              <body name="burr" pos="0 0 0.1158422256775419" quat="1 0 0 0">
                <inertial pos="0 0 0" mass="0.001" fullinertia="0.0000000009 0.0000000009 0.0000000009 0 0 0"/>
                <geom name="burr" type="mesh" mesh="burr" rgba="0.85 0.7 0.25 1"/>
              </body>
            </body>
          </body>
        </body>
        <body name="link_1b" pos="0 0.006 0" quat="0.9850283700658119 0 -0.1723923146938108 0">
          <inertial pos="0 0 0.0265" mass="0.005" fullinertia="0.000001175417 0.000001175417 0.00000001 0 0 0"/>
          <joint name="link_1b_joint" type="ball"/>
          <geom name="link_1b" type="mesh" mesh="link" rgba="0.75 0.75 0.78 1"/>
        </body>
      </body>
      <body name="slider_2" pos="-0.018999999999999993 0.03290896534380867 0" quat="0.5000000000000001 0 0 0.8660254037844386">
        <inertial pos="0 0 0" mass="0.02" fullinertia="0.0000005333333 0.0000002133333 0.0000005333333 0 0 0"/>
        <joint name="slider_2_joint" type="slide" axis="0 0 1" range="0 0.025" ref="0" armature="235.15319446035502"/>
        <geom name="slider_2" type="mesh" mesh="slider" rgba="0.2 0.35 0.7 1"/>
        <body name="link_2a" pos="0 -0.0059999999999999915 0" quat="0.985028370065812 0 -0.1723923146938108 0">
          <inertial pos="0 0 0.0265" mass="0.005" fullinertia="0.000001175417 0.000001175417 0.00000001 0 0 0"/>
          <joint name="link_2a_joint" type="ball"/>
          <geom name="link_2a" type="mesh" mesh="link" rgba="0.75 0.75 0.78 1"/>
        </body>
        <body name="link_2b" pos="0 0.005999999999999998 0" quat="0.985028370065812 0 -0.1723923146938108 0">
          <inertial pos="0 0 0.0265" mass="0.005" fullinertia="0.000001175417 0.000001175417 0.00000001 0 0 0"/>
          <joint name="link_2b_joint" type="ball"/>
          <geom name="link_2b" type="mesh" mesh="link" rgba="0.75 0.75 0.78 1"/>
        </body>
      </body>
      <body name="slider_3" pos="-0.019000000000000017 -0.03290896534380866 0" quat="0.4999999999999998 0 0 -0.8660254037844387">
        <inertial pos="0 0 0" mass="0.02" fullinertia="0.0000005333333 0.0000002133333 0.0000005333333 0 0 0"/>
        <joint name="slider_3_joint" type="slide" axis="0 0 1" range="0 0.025" ref="0" armature="235.15319446035502"/>
        <geom name="slider_3" type="mesh" mesh="slider" rgba="0.2 0.35 0.7 1"/>
        <body name="link_3a" pos="0 -0.005999999999999995 0" quat="0.9850283700658118 0 -0.17239231469381078 0">
          <inertial pos="0 0 0.0265" mass="0.005" fullinertia="0.000001175417 0.000001175417 0.00000001 0 0 0"/>
          <joint name="link_3a_joint" type="ball"/>
          <geom name="link_3a" type="mesh" mesh="link" rgba="0.75 0.75 0.78 1"/>
        </body>
        <body name="link_3b" pos="0 0.005999999999999998 0" quat="0.9850283700658118 0 -0.17239231469381078 0">
          <inertial pos="0 0 0.0265" mass="0.005" fullinertia="0.000001175417 0.000001175417 0.00000001 0 0 0"/>
          <joint name="link_3b_joint" type="ball"/>
          <geom name="link_3b" type="mesh" mesh="link" rgba="0.75 0.75 0.78 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <!-- self-collision off for the link pairs whose meshes touch at home (by design: the envelopes overlap at the joints); every other pair collides -->
  <contact>
    <exclude body1="base" body2="link_1a"/>
    <exclude body1="base" body2="link_1b"/>
    <exclude body1="base" body2="link_2a"/>
    <exclude body1="base" body2="link_2b"/>
    <exclude body1="base" body2="link_3a"/>
    <exclude body1="base" body2="link_3b"/>
    <exclude body1="base" body2="slider_1"/>
    <exclude body1="base" body2="slider_2"/>
    <exclude body1="base" body2="slider_3"/>
    <exclude body1="base" body2="tool"/>
    <exclude body1="burr" body2="tool"/>
    <exclude body1="link_1a" body2="platform"/>
    <exclude body1="link_1a" body2="slider_1"/>
    <exclude body1="link_1b" body2="platform"/>
    <exclude body1="link_1b" body2="slider_1"/>
    <exclude body1="link_2a" body2="platform"/>
    <exclude body1="link_2a" body2="slider_2"/>
    <exclude body1="link_2b" body2="platform"/>
    <exclude body1="link_2b" body2="slider_2"/>
    <exclude body1="link_3a" body2="platform"/>
    <exclude body1="link_3a" body2="slider_3"/>
    <exclude body1="link_3b" body2="platform"/>
    <exclude body1="link_3b" body2="slider_3"/>
    <exclude body1="platform" body2="tool"/>
  </contact>
  <!-- the loop closures (surgbench:loop_joint) as connect constraints, as stiff as MuJoCo allows at this step (time constant 2 steps) -->
  <equality>
    <connect name="platform_ball_1b" body1="link_1b" body2="platform" anchor="0 0 0.053" solref="0.001 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <connect name="platform_ball_2a" body1="link_2a" body2="platform" anchor="0 0 0.053" solref="0.001 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <connect name="platform_ball_2b" body1="link_2b" body2="platform" anchor="0 0 0.053" solref="0.001 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <connect name="platform_ball_3a" body1="link_3a" body2="platform" anchor="0 0 0.053" solref="0.001 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <connect name="platform_ball_3b" body1="link_3b" body2="platform" anchor="0 0 0.053" solref="0.001 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </equality>
  <!-- not written: rrr_c_support (base to platform, free about 0 0 1), which MJCF has no constraint for; the parallelograms hold the platform's orientation without it -->
  <actuator>
    <position name="slider_1_joint_servo" joint="slider_1_joint" kp="750000" kv="5000" ctrlrange="0 0.025" forcerange="-200.16531928641223 200.16531928641223"/>
    <position name="slider_2_joint_servo" joint="slider_2_joint" kp="750000" kv="5000" ctrlrange="0 0.025" forcerange="-200.16531928641223 200.16531928641223"/>
    <position name="slider_3_joint_servo" joint="slider_3_joint" kp="750000" kv="5000" ctrlrange="0 0.025" forcerange="-200.16531928641223 200.16531928641223"/>
  </actuator>
</mujoco>
