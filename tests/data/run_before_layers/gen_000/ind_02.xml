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
      <geom name="torso" type="capsule" fromto="-0.41406557003502137 0.0 0.0 0.41406557003502137 0.0 0.0" size="0.08" material="body" />
      <geom name="leg0_connector" type="capsule" fromto="-0.055410855491350275 0.0 0.0 -0.055410855491350275 0.2573568076540396 0.3460073153935179" size="0.08" material="body" />
      <body name="leg0_seg0" pos="-0.055410855491350275 0.2573568076540396 0.3460073153935179">
        <joint name="leg0_seg0" type="ball" pos="0 0 0" limited="false" />
        <geom name="leg0_seg0" type="capsule" fromto="0.0 0.0 0.0 -0.008841944747380908 0.04106658620339419 0.0" size="0.08" class="segment" />
        <body name="leg0_seg1" pos="-0.008841944747380908 0.04106658620339419 0.0">
          <joint name="leg0_seg1" type="ball" pos="0 0 0" range="0.0 41.0" />
          <geom name="leg0_seg1" type="capsule" fromto="0.0 0.0 0.0 -0.025191724498271097 0.11700345967744823 0.0" size="0.08" class="segment" />
        </body>
      </body>
      <geom name="leg1_connector" type="capsule" fromto="0.18908749211248435 0.0 0.0 0.18908749211248435 0.20571326229342976 0.333094469634662" size="0.08" material="body" />
      <body name="leg1_seg0" pos="0.18908749211248435 0.20571326229342976 0.333094469634662">
        <joint name="leg1_seg0" type="hinge" pos="0 0 0" axis="1.2136555194645846 0.595539133527766 0.2722591368573657" limited="false" />
        <geom name="leg1_seg0" type="capsule" fromto="0.0 0.0 0.0 0.07804118771283237 0.08490306332959563 0.0" size="0.08" class="segment" />
        <body name="leg1_seg1" pos="0.07804118771283237 0.08490306332959563 0.0">
          <joint name="leg1_seg1" type="ball" pos="0 0 0" range="0.0 61.0" />
          <geom name="leg1_seg1" type="capsule" fromto="0.0 0.0 0.0 0.10106823496062937 0.10995479444839082 0.0" size="0.08" class="segment" />
        </body>
      </body>
      <geom name="leg2_connector" type="capsule" fromto="0.1200715420469551 0.0 0.0 0.1200715420469551 -0.4177433229925785 0.009863698270707075" size="0.08" material="body" />
      <body name="leg2_seg0" pos="0.1200715420469551 -0.4177433229925785 0.009863698270707075">
        <joint name="leg2_seg0" type="hinge" pos="0 0 0" axis="2.8637714810722117 1.499687441062941 1.2756858745472266" limited="false" />
        <geom name="leg2_seg0" type="capsule" fromto="0.0 0.0 0.0 0.12806062159610357 -0.4455382907394591 0.0" size="0.08" class="segment" />
        <body name="leg2_seg1" pos="0.12806062159610357 -0.4455382907394591 0.0">
          <joint name="leg2_seg1" type="ball" pos="0 0 0" range="0.0 80.0" />
          <geom name="leg2_seg1" type="capsule" fromto="0.0 0.0 0.0 0.13744491313436705 -0.4781873686499625 0.0" size="0.08" class="segment" />
          <body name="leg2_seg2" pos="0.13744491313436705 -0.4781873686499625 0.0">
            <joint name="leg2_seg2" type="ball" pos="0 0 0" limited="false" />
            <geom name="leg2_seg2" type="capsule" fromto="0.0 0.0 0.0 0.06870511434083525 -0.23903334863561376 0.0" size="0.08" class="segment" />
          </body>
        </body>
      </body>
      <geom name="leg3_connector" type="capsule" fromto="-0.09532144762904224 0.0 0.0 -0.09532144762904224 -0.27547584992924 -0.3225691079220972" size="0.08" material="body" />
      <body name="leg3_seg0" pos="-0.09532144762904224 -0.27547584992924 -0.3225691079220972">
        <joint name="leg3_seg0" type="hinge" pos="0 0 0" axis="2.187045351228928 2.7822717858736796 2.903778569773939" range="-92.0 92.0" />
        <geom name="leg3_seg0" type="capsule" fromto="0.0 0.0 0.0 -0.15239249158310453 -0.4404092907302827 0.0" size="0.08" class="segment" />
        <body name="leg3_seg1" pos="-0.15239249158310453 -0.4404092907302827 0.0">
          <joint name="leg3_seg1" type="ball" pos="0 0 0" range="0.0 4.0" />
          <geom name="leg3_seg1" type="capsule" fromto="0.0 0.0 0.0 -0.1604261605048031 -0.46362632980492585 0.0" size="0.08" class="segment" />
          <body name="leg3_seg2" pos="-0.1604261605048031 -0.46362632980492585 0.0">
            <joint name="leg3_seg2" type="ball" pos="0 0 0" range="0.0 113.0" />
            <geom name="leg3_seg2" type="capsule" fromto="0.0 0.0 0.0 -0.14550516306248137 -0.4205051377284928 0.0" size="0.08" class="segment" />
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="leg0_seg0" joint="leg0_seg0" gear="100.0" />
    <motor name="leg0_seg1" joint="leg0_seg1" gear="100.0" />
    <motor name="leg1_seg0" joint="leg1_seg0" gear="100.0" />
    <motor name="leg1_seg1" joint="leg1_seg1" gear="100.0" />
    <motor name="leg2_seg0" joint="leg2_seg0" gear="100.0" />
    <motor name="leg2_seg1" joint="leg2_seg1" gear="100.0" />
    <motor name="leg2_seg2" joint="leg2_seg2" gear="100.0" />
    <motor name="leg3_seg0" joint="leg3_seg0" gear="100.0" />
    <motor name="leg3_seg1" joint="leg3_seg1" gear="100.0" />
    <motor name="leg3_seg2" joint="leg3_seg2" gear="100.0" />
  </actuator>
</mujoco>
