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
      <geom name="torso" type="capsule" fromto="-0.3683947568354349 0.0 0.0 0.3683947568354349 0.0 0.0" size="0.08" material="body" />
      <geom name="leg0_connector" type="capsule" fromto="0.061973160492143506 0.0 0.0 0.061973160492143506 -0.31646412734895096 0.2136240547603772" size="0.08" material="body" />
      <body name="leg0_seg0" pos="0.061973160492143506 -0.31646412734895096 0.2136240547603772">
        <joint name="leg0_seg0" type="ball" pos="0 0 0" limited="false" />
        <geom name="leg0_seg0" type="capsule" fromto="0.0 0.0 0.0 0.058291526260068276 -0.2976639700676483 0.0" size="0.08" class="segment" />
      </body>
      <geom name="leg1_connector" type="capsule" fromto="-0.34685743781526013 0.0 0.0 -0.34685743781526013 -0.17084219612037987 0.011327627703157256" size="0.08" material="body" />
      <body name="leg1_seg0" pos="-0.34685743781526013 -0.17084219612037987 0.011327627703157256">
        <joint name="leg1_seg0" type="ball" pos="0 0 0" range="0.0 85.0" />
        <geom name="leg1_seg0" type="capsule" fromto="0.0 0.0 0.0 -0.017941740372658384 -0.008837078272829778 0.0" size="0.08" class="segment" />
        <body name="leg1_seg1" pos="-0.017941740372658384 -0.008837078272829778 0.0">
          <joint name="leg1_seg1" type="ball" pos="0 0 0" range="0.0 5.0" />
          <geom name="leg1_seg1" type="capsule" fromto="0.0 0.0 0.0 -0.38717330299881797 -0.19069949250657012 0.0" size="0.08" class="segment" />
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="leg0_seg0" joint="leg0_seg0" gear="100.0" />
    <motor name="leg1_seg0" joint="leg1_seg0" gear="100.0" />
    <motor name="leg1_seg1" joint="leg1_seg1" gear="100.0" />
  </actuator>
</mujoco>
