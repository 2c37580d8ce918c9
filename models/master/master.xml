<!--
  Master arm M: MJCF for MuJoCo, generated from the bench's URDF by the command: surgbench model master, with format mjcf (issue 14). Do not edit: regenerate.
  The URDF's tree as bodies at the home pose (joint ref = home), ball joints as ball, the surgbench:loop_joint closures as connect equalities, masses and inertias as in the URDF (the base body is fixed to the world and keeps its mass).
  Step 0.0005 s; SI units.
-->
<mujoco model="surgbench_master">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast"/>
  <asset>
    <mesh name="bar_a" file="meshes/bar_a.stl"/>
    <mesh name="bar_b" file="meshes/bar_b.stl"/>
    <mesh name="base" file="meshes/base.stl"/>
    <mesh name="elbow_plate" file="meshes/elbow_plate.stl"/>
    <mesh name="gripper" file="meshes/gripper.stl"/>
    <mesh name="link1" file="meshes/link1.stl"/>
    <mesh name="link2" file="meshes/link2.stl"/>
    <mesh name="link3" file="meshes/link3.stl"/>
    <mesh name="link4" file="meshes/link4.stl"/>
    <mesh name="link5" file="meshes/link5.stl"/>
    <mesh name="link6" file="meshes/link6.stl"/>
    <mesh name="link7" file="meshes/link7.stl"/>
  </asset>
  <worldbody>
    <body name="base" pos="0 0 0" quat="1 0 0 0">
      <inertial pos="0 0 0.06384163907536074" mass="1.5" fullinertia="0.003198926 0.003198926 0.005479297 0 0 0"/>
      <geom name="base" type="mesh" mesh="base" rgba="0.55 0.55 0.58 1"/>
      <body name="link1" pos="0 0 0" quat="1 0 0 0">
        <inertial pos="0 0 0.0031338411316648514" mass="1" fullinertia="0.002337563 0.0005382986 0.002138462 0 0 0"/>
        <joint name="j1" type="hinge" axis="0 0 1" range="-1.3962634015954636 1.3962634015954636" ref="0"/>
        <geom name="link1" type="mesh" mesh="link1" rgba="0.12 0.12 0.12 1"/>
        <body name="link2" pos="0 0 0" quat="0.5609855267969311 0.560985526796931 0.4304593345768793 -0.43045933457687935">
          <inertial pos="0.13304 0 0" mass="0.15" fullinertia="0.00001 0.0008899821 0.0008899821 0 0 0"/>
          <joint name="j2" type="hinge" axis="0 0 1" range="-2.0943951023931953 -0.5235987755982988" ref="-1.308996938995747"/>
          <geom name="link2" type="mesh" mesh="link2" rgba="0.25 0.4 0.75 1"/>
          <body name="link3" pos="0.26608 0 0" quat="0.7071067811865475 0 0 0.7071067811865476">
            <inertial pos="0.075845 0 0" mass="0.1" fullinertia="0.000004266667 0.0001938821 0.0001938821 0 0 0"/>
            <joint name="j3" type="hinge" axis="0 0 1" range="0.7853981633974483 2.356194490192345" ref="1.5707963267948966"/>
            <geom name="link3" type="mesh" mesh="link3" rgba="0.25 0.4 0.75 1"/>
            <body name="link4" pos="0.15168999999999996 0 0" quat="0.9914448613738105 0 0 -0.13052619222005166">
              <inertial pos="0.06456316115749867 0.007967691183586516 0" mass="0.12" fullinertia="0.00002233339 0.0001180003 0.0001339943 -0.00002625211 0 0"/>
              <joint name="j4" type="hinge" axis="0 0 1" range="-1.8325957145940461 1.308996938995747" ref="-0.2617993877991496"/>
              <geom name="link4" type="mesh" mesh="link4" rgba="0.55 0.55 0.58 1"/>
              <body name="link5" pos="0.09202000000000005 0 0" quat="0.7071067811865477 0.7071067811865475 0 0">
                <inertial pos="0 -0.035 0" mass="0.09" fullinertia="0.000009 0.0000045 0.000009 0 0 0"/>
                <joint name="j5" type="hinge" axis="0 0 1" range="-1.5707963267948966 1.5707963267948966" ref="0"/>
                <geom name="link5" type="mesh" mesh="link5" rgba="0.12 0.12 0.12 1"/>
                <body name="link6" pos="0 0 0" quat="0.7071067811865476 -0.7071067811865475 0 0">
                  <inertial pos="0 0.07 0" mass="0.07" fullinertia="0.000007 0.0000035 0.000007 0 0 0"/>
                  <joint name="j6" type="hinge" axis="0 0 1" range="0 3.141592653589793" ref="0"/>
                  <geom name="link6" type="mesh" mesh="link6" rgba="0.12 0.12 0.12 1"/>
                  <body name="link7" pos="0 0 0" quat="0.7071067811865476 0.7071067811865475 0 0">
                    <inertial pos="0 0 0" mass="0.04" fullinertia="0.00003382333 0.00003382333 0.00000098 0 0 0"/>
                    <joint name="j7" type="hinge" axis="0 0 1" range="-1.5707963267948966 1.5707963267948966" ref="0"/>
                    <geom name="link7" type="mesh" mesh="link7" rgba="0.55 0.55 0.58 1"/>
                    <body name="gripper" pos="0.009000000000000008 0 -0.03" quat="1 0 0 0">
                      <inertial pos="0.002 0 0.025" mass="0.01" fullinertia="0.000002136667 0.000002096667 0.00000006666667 0 0 0"/>
                      <joint name="j8" type="hinge" axis="0 1 0" range="0 0.3490658503988659" ref="0"/>
                      <geom name="gripper" type="mesh" mesh="gripper" rgba="0.25 0.4 0.75 1"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
          <body name="elbow_plate" pos="0.26608 0 0" quat="0.7933533402912354 0 0 0.6087614290087207">
            <inertial pos="0.014142135623730949 0.019318516525781367 0" mass="0.03" fullinertia="0.00001866027 0.00002154939 0.00001570966 0 0 0"/>
            <joint name="elbow_plate_joint" type="hinge" axis="0 0 1" range="0.5235987755982988 2.0943951023931953" ref="1.308996938995747"/>
            <geom name="elbow_plate" type="mesh" mesh="elbow_plate" rgba="0.55 0.55 0.58 1"/>
            <body name="bar_b" pos="-0.010352761804100837 0.03863703305156277 -0.03" quat="0.9914448613738105 0 0 0.13052619222005168">
              <inertial pos="0.075845 0 0" mass="0.025" fullinertia="0.0000004166667 0.00004814553 0.00004814553 0 0 0"/>
              <joint name="bar_b_joint" type="hinge" axis="0 0 1" range="-1.308996938995747 1.8325957145940461" ref="0.2617993877991496"/>
              <geom name="bar_b" type="mesh" mesh="bar_b" rgba="0.55 0.55 0.58 1"/>
            </body>
          </body>
        </body>
        <body name="bar_a" pos="0.038637033051562734 -0.03 0.01035276180410083" quat="0.5609855267969311 0.560985526796931 0.4304593345768793 -0.43045933457687935">
          <inertial pos="0.13304 0 0" mass="0.04" fullinertia="0.0000006666667 0.0002363286 0.0002363286 0 0 0"/>
          <joint name="bar_a_joint" type="hinge" axis="0 0 1" range="-2.0943951023931953 -0.5235987755982988" ref="-1.308996938995747"/>
          <geom name="bar_a" type="mesh" mesh="bar_a" rgba="0.55 0.55 0.58 1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <!-- self-collision off for the link pairs whose meshes touch at home (by design: the envelopes overlap at the joints); every other pair collides -->
  <contact>
    <exclude body1="bar_a" body2="elbow_plate"/>
    <exclude body1="bar_b" body2="elbow_plate"/>
    <exclude body1="elbow_plate" body2="link2"/>
    <exclude body1="elbow_plate" body2="link3"/>
    <exclude body1="gripper" body2="link4"/>
    <exclude body1="link1" body2="link2"/>
    <exclude body1="link2" body2="link3"/>
    <exclude body1="link3" body2="link4"/>
    <exclude body1="link4" body2="link7"/>
  </contact>
  <!-- the loop closures (surgbench:loop_joint) as connect constraints, as stiff as MuJoCo allows at this step (time constant 2 steps) -->
  <equality>
    <connect name="bar_a_closure" body1="bar_a" body2="elbow_plate" anchor="0.26608 0 0" solref="0.001 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
    <connect name="bar_b_closure" body1="bar_b" body2="link4" anchor="0.15169 0 0" solref="0.001 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </equality>
  <actuator>
    <motor name="j1_motor" joint="j1" ctrlrange="-1.77 1.77"/>
    <motor name="j2_motor" joint="j2" ctrlrange="-1.77 1.77"/>
    <motor name="j3_motor" joint="j3" ctrlrange="-1.77 1.77"/>
    <motor name="j5_motor" joint="j5" ctrlrange="-0.05 0.05"/>
    <motor name="j6_motor" joint="j6" ctrlrange="-0.05 0.05"/>
    <motor name="j7_motor" joint="j7" ctrlrange="-0.05 0.05"/>
    <motor name="j8_motor" joint="j8" ctrlrange="-0.05 0.05"/>
  </actuator>
</mujoco>
