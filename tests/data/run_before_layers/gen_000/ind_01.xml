<mujoco model="evojax-morph">
  <compiler angle="degree" inertiafromgeom="auto" />
  <option timestep="0.01" integrator="Euler" solver="Newton" cone="elliptic" iterations="4" ls_iterations="8" />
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
      <geom name="torso" type="sphere" size="0.3866463470549686" material="body" />
      <geom name="leg0_connector" type="capsule" fromto="0.0 0.0 0.0 -0.22969448080552332 0.12137788570183747 0.31197200243660733" size="0.08" material="body" />
      <body name="leg0_seg0" pos="-0.22969448080552332 0.12137788570183747 0.31197200243660733">
        <joint name="leg0_seg0" type="ball" pos="0 0 0" limited="false" />
        <geom name="leg0_seg0" type="capsule" fromto="0.0 0.0 0.0 -0.44083954320074054 0.23295366740994436 0.0" size="0.08" class="segment" />
        <body name="leg0_seg1" pos="-0.44083954320074054 0.23295366740994436 0.0">
          <joint name="leg0_seg1" type="ball" pos="0 0 0" range="0.0 28.0" />
          <geom name="leg0_seg1" type="capsule" fromto="0.0 0.0 0.0 -0.28755045445235206 0.15195082647014013 0.0" size="0.08" class="segment" />
          <body name="leg0_seg2" pos="-0.28755045445235206 0.15195082647014013 0.0">
            <joint name="leg0_seg2" type="ball" pos="0 0 0" limited="false" />
            <geom name="leg0_seg2" type="capsule" fromto="0.0 0.0 0.0 -0.059722511203182754 0.031559278713292935 0.0" size="0.08" class="segment" />
          </body>
        </body>
      </body>
      <geom name="leg1_connector" type="capsule" fromto="0.0 0.0 0.0 0.19099786547984204 -0.35140534321257505 -0.06966186975720778" size="0.08" material="body" />
      <body name="leg1_seg0" pos="0.19099786547984204 -0.35140534321257505 -0.06966186975720778">
        <joint name="leg1_seg0" type="ball" pos="0 0 0" range="0.0 104.0" />
        <geom name="leg1_seg0" type="capsule" fromto="0.0 0.0 0.0 0.08543175290764371 -0.15718068040362934 0.0" size="0.08" class="segment" />
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="leg0_seg0" joint="leg0_seg0" gear="100.0" />
    <motor name="leg0_seg1" joint="leg0_seg1" gear="100.0" />
    <motor name="leg0_seg2" joint="leg0_seg2" gear="100.0" />
    <motor name="leg1_seg0" joint="leg1_seg0" gear="100.0" />
  </actuator>
</mujoco>
