<mujoco model="evojax-morph">
  <compiler angle="degree" inertiafromgeom="auto" />
  <option timestep="0.01" integrator="RK4" solver="Newton" cone="elliptic" iterations="4" ls_iterations="8" />
  <default>
    <joint armature="1" damping="1" limited="true" />
    <geom contype="1" conaffinity="0" condim="3" density="5.0" friction="1 0.5 0.5" margin="0.01" rgba="0.8 0.6 0.4 1" />
    <motor ctrllimited="true" ctrlrange="-1 1" />
    <default class="segment">
      <geom conaffinity="0" material="leg" />
    </default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".2 .3 .4" rgb2=".1 .15 .2" width="512" height="512" mark="edge" markrgb=".3 .4 .5" />
    <material name="grid" texture="grid" texrepeat="8 8" reflectance=".1" />
    <material name="body" rgba="0.8 0.6 0.4 1" />
    <material name="leg" rgba="0.55 0.7 0.85 1" />
  </asset>
  <worldbody>
    <light directional="true" diffuse=".8 .8 .8" pos="0 0 5" dir="0 0 -1" castshadow="false" />
    <geom name="floor" type="plane" size="40 40 40" material="grid" conaffinity="1" condim="3" />
    <body name="torso" pos="0.0 0.0 0.75">
      <camera name="track" mode="trackcom" pos="0 -4 1.5" xyaxes="1 0 0 0 0.35 1" />
      <freejoint name="root" />
      <geom name="torso" type="sphere" size="0.25" material="body" />
      <geom name="leg0_connector" type="capsule" fromto="0.0 0.0 0.0 0.2 0.2 0.0" size="0.08" material="body" />
      <body name="leg0_seg0" pos="0.2 0.2 0.0">
        <joint name="leg0_seg0" type="hinge" pos="0 0 0" axis="0.0 0.0 1.0" range="-30.0 30.0" />
        <geom name="leg0_seg0" type="capsule" fromto="0.0 0.0 0.0 0.20000000000000004 0.20000000000000004 0.0" size="0.08" class="segment" />
        <body name="leg0_seg1" pos="0.20000000000000004 0.20000000000000004 0.0">
          <joint name="leg0_seg1" type="hinge" pos="0 0 0" axis="-1.0 1.0 0.0" range="30.0 70.0" />
          <geom name="leg0_seg1" type="capsule" fromto="0.0 0.0 0.0 0.4000000000000001 0.4000000000000001 0.0" size="0.08" class="segment" />
        </body>
      </body>
      <geom name="leg1_connector" type="capsule" fromto="0.0 0.0 0.0 -0.2 0.2 0.0" size="0.08" material="body" />
      <body name="leg1_seg0" pos="-0.2 0.2 0.0">
        <joint name="leg1_seg0" type="hinge" pos="0 0 0" axis="0.0 0.0 1.0" range="-30.0 30.0" />
        <geom name="leg1_seg0" type="capsule" fromto="0.0 0.0 0.0 -0.20000000000000004 0.20000000000000004 0.0" size="0.08" class="segment" />
        <body name="leg1_seg1" pos="-0.20000000000000004 0.20000000000000004 0.0">
          <joint name="leg1_seg1" type="hinge" pos="0 0 0" axis="1.0 1.0 0.0" range="-70.0 -30.0" />
          <geom name="leg1_seg1" type="capsule" fromto="0.0 0.0 0.0 -0.4000000000000001 0.4000000000000001 0.0" size="0.08" class="segment" />
        </body>
      </body>
      <geom name="leg2_connector" type="capsule" fromto="0.0 0.0 0.0 -0.2 -0.2 0.0" size="0.08" material="body" />
      <body name="leg2_seg0" pos="-0.2 -0.2 0.0">
        <joint name="leg2_seg0" type="hinge" pos="0 0 0" axis="0.0 0.0 1.0" range="-30.0 30.0" />
        <geom name="leg2_seg0" type="capsule" fromto="0.0 0.0 0.0 -0.20000000000000004 -0.20000000000000004 0.0" size="0.08" class="segment" />
        <body name="leg2_seg1" pos="-0.20000000000000004 -0.20000000000000004 0.0">
          <joint name="leg2_seg1" type="hinge" pos="0 0 0" axis="-1.0 1.0 0.0" range="-70.0 -30.0" />
          <geom name="leg2_seg1" type="capsule" fromto="0.0 0.0 0.0 -0.4000000000000001 -0.4000000000000001 0.0" size="0.08" class="segment" />
        </body>
      </body>
      <geom name="leg3_connector" type="capsule" fromto="0.0 0.0 0.0 0.2 -0.2 0.0" size="0.08" material="body" />
      <body name="leg3_seg0" pos="0.2 -0.2 0.0">
        <joint name="leg3_seg0" type="hinge" pos="0 0 0" axis="0.0 0.0 1.0" range="-30.0 30.0" />
        <geom name="leg3_seg0" type="capsule" fromto="0.0 0.0 0.0 0.20000000000000004 -0.20000000000000004 0.0" size="0.08" class="segment" />
        <body name="leg3_seg1" pos="0.20000000000000004 -0.20000000000000004 0.0">
          <joint name="leg3_seg1" type="hinge" pos="0 0 0" axis="1.0 1.0 0.0" range="30.0 70.0" />
          <geom name="leg3_seg1" type="capsule" fromto="0.0 0.0 0.0 0.4000000000000001 -0.4000000000000001 0.0" size="0.08" class="segment" />
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="leg0_seg0" joint="leg0_seg0" gear="150.0" />
    <motor name="leg0_seg1" joint="leg0_seg1" gear="150.0" />
    <motor name="leg1_seg0" joint="leg1_seg0" gear="150.0" />
    <motor name="leg1_seg1" joint="leg1_seg1" gear="150.0" />
    <motor name="leg2_seg0" joint="leg2_seg0" gear="150.0" />
    <motor name="leg2_seg1" joint="leg2_seg1" gear="150.0" />
    <motor name="leg3_seg0" joint="leg3_seg0" gear="150.0" />
    <motor name="leg3_seg1" joint="leg3_seg1" gear="150.0" />
  </actuator>
</mujoco>
