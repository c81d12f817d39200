<mujoco model="mjx_push_spray_bottle">
  <!-- mjx_push scene: object spray_bottle, convex surface (python -m mjx_push.scenes.export) -->
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" solver="Newton" iterations="10" ls_iterations="10" cone="elliptic" impratio="1.0" integrator="Euler"/>
  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>
  <custom><numeric name="max_contact_points" data="12"/></custom>
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="visual"><geom group="1" mass="0" density="0"/></default>
  </default>
  <asset>
    <hfield name="surface" nrow="3" ncol="65" size="0.4 0.4 0.045 0.02" elevation="0 0 0 0 0 0.0712469 0.139742 0.205505 0.268553 0.328904 0.386573 0.441576 0.493928 0.543642 0.590731 0.635208 0.677084 0.716369 0.753074 0.787208 0.818779 0.847796 0.874266 0.898195 0.91959 0.938455 0.954795 0.968615 0.979917 0.988705 0.994981 0.998745 1 0.998745 0.994981 0.988705 0.979917 0.968615 0.954795 0.938455 0.91959 0.898195 0.874266 0.847796 0.818779 0.787208 0.753074 0.716369 0.677084 0.635208 0.590731 0.543642 0.493928 0.441576 0.386573 0.328904 0.268553 0.205505 0.139742 0.0712469 0 0 0 0 0 0 0 0 0 0 0.0712469 0.139742 0.205505 0.268553 0.328904 0.386573 0.441576 0.493928 0.543642 0.590731 0.635208 0.677084 0.716369 0.753074 0.787208 0.818779 0.847796 0.874266 0.898195 0.91959 0.938455 0.954795 0.968615 0.979917 0.988705 0.994981 0.998745 1 0.998745 0.994981 0.988705 0.979917 0.968615 0.954795 0.938455 0.91959 0.898195 0.874266 0.847796 0.818779 0.787208 0.753074 0.716369 0.677084 0.635208 0.590731 0.543642 0.493928 0.441576 0.386573 0.328904 0.268553 0.205505 0.139742 0.0712469 0 0 0 0 0 0 0 0 0 0 0.0712469 0.139742 0.205505 0.268553 0.328904 0.386573 0.441576 0.493928 0.543642 0.590731 0.635208 0.677084 0.716369 0.753074 0.787208 0.818779 0.847796 0.874266 0.898195 0.91959 0.938455 0.954795 0.968615 0.979917 0.988705 0.994981 0.998745 1 0.998745 0.994981 0.988705 0.979917 0.968615 0.954795 0.938455 0.91959 0.898195 0.874266 0.847796 0.818779 0.787208 0.753074 0.716369 0.677084 0.635208 0.590731 0.543642 0.493928 0.441576 0.386573 0.328904 0.268553 0.205505 0.139742 0.0712469 0 0 0 0 0"/>
    <mesh name="spray_bottle_part1" vertex="-0.02 -0.015 0.17 0.04 -0.015 0.17 0.04 0.015 0.17 -0.02 0.015 0.17 -0.02 -0.015 0.23 0.04 -0.015 0.23 0.04 0.015 0.23 -0.02 0.015 0.23"/>
    <material name="foam" rgba="0.78 0.8 0.82 1"/>
  </asset>
  <worldbody>
    <light name="top" pos="0.1 -0.43 1.2" dir="0 0 -1" directional="true"/>
    <camera name="overview" pos="0.115 -0.43 1.1" xyaxes="0 -1 0 1 0 0"/>
    <geom name="surface" type="hfield" hfield="surface" pos="0.115 -0.43 0.04500001" material="foam"/>
    <body name="object" pos="-0.029 -0.33 0.0824862" quat="0.9986414 0 -0.05210854 0">
      <freejoint name="object"/>
      <inertial pos="0.001349737 0 0.100522" mass="0.25" fullinertia="0.0009895628 0.001000074 0.0001557069 0 -3.35673e-05 0"/>
      <geom name="spray_bottle_part0" type="cylinder" size="0.036 0.085" pos="0 0 0.085" rgba="0.75 0.85 0.95 0.6"/>
      <geom name="spray_bottle_part1" type="mesh" mesh="spray_bottle_part1" rgba="0.75 0.85 0.95 0.6"/>
      <geom name="foot0" type="sphere" group="3" size="0.005" pos="-7.574296e-05 -9.816293e-05 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot1" type="sphere" group="3" size="0.005" pos="0.01085853 0.02343132 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot2" type="sphere" group="3" size="0.005" pos="0.02335533 -0.01065372 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot3" type="sphere" group="3" size="0.005" pos="-0.02320211 0.01134852 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot4" type="sphere" group="3" size="0.005" pos="0.008707958 -0.02423487 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot5" type="sphere" group="3" size="0.005" pos="-0.02431881 -0.008211227 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot6" type="sphere" group="3" size="0.005" pos="0.02388868 0.009130607 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot7" type="sphere" group="3" size="0.005" pos="-0.008501652 0.02402007 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="foot8" type="sphere" group="3" size="0.005" pos="-0.01126121 -0.02317868 0.005" mass="0" rgba="0.9 0.2 0.2 0.5"/>
      <geom name="notch" class="visual" type="box" pos="0.034 0 0.17" size="0.006 0.0015 0.0005" rgba="0.05 0.05 0.05 1"/>
    </body>
    <body name="sensor" mocap="true" pos="-0.085 -0.33 0.1004688" quat="0 -0.7071068 -0 -0.7071068">
      <geom name="tip" type="sphere" size="0.02" rgba="0.1 0.1 0.1 1"/>
      <geom name="skin_base" class="visual" type="cylinder" fromto="0 0 0 0 0 -0.02" size="0.02" rgba="0.1 0.1 0.1 1"/>
      <geom name="housing" class="visual" type="cylinder" fromto="0 0 -0.02 0 0 -0.08" size="0.022" rgba="0.9 0.9 0.9 1"/>
      <geom name="mount" class="visual" type="box" pos="0.06 0 -0.09" size="0.06 0.022 0.008" rgba="0.3 0.3 0.35 1"/>
      <geom name="flange" class="visual" type="cylinder" fromto="0.12 0 -0.09 0.14 0 -0.09" size="0.032" rgba="0.6 0.6 0.65 1"/>
    </body>
  </worldbody>
  <contact>
    <pair name="tip_spray_bottle_part0" geom1="tip" geom2="spray_bottle_part0" condim="4" margin="0" gap="0" friction="0.24 0.24 0.005 0.0001 0.0001" solref="0.045 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="tip_spray_bottle_part1" geom1="tip" geom2="spray_bottle_part1" condim="4" margin="0" gap="0" friction="0.24 0.24 0.005 0.0001 0.0001" solref="0.045 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot0_surface" geom1="surface" geom2="foot0" condim="3" margin="0" gap="0" friction="0.4 0.4 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot1_surface" geom1="surface" geom2="foot1" condim="3" margin="0" gap="0" friction="0.4 0.4 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot2_surface" geom1="surface" geom2="foot2" condim="3" margin="0" gap="0" friction="0.4 0.4 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot3_surface" geom1="surface" geom2="foot3" condim="3" margin="0" gap="0" friction="0.4 0.4 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot4_surface" geom1="surface" geom2="foot4" condim="3" margin="0" gap="0" friction="0.4 0.4 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot5_surface" geom1="surface" geom2="foot5" condim="3" margin="0" gap="0" friction="0.4 0.4 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot6_surface" geom1="surface" geom2="foot6" condim="3" margin="0" gap="0" friction="0.4 0.4 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot7_surface" geom1="surface" geom2="foot7" condim="3" margin="0" gap="0" friction="0.4 0.4 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
    <pair name="foot8_surface" geom1="surface" geom2="foot8" condim="3" margin="0" gap="0" friction="0.4 0.4 0.005 0.0001 0.0001" solref="0.065 1" solimp="0.9 0.95 0.001 0.5 2"/>
  </contact>
</mujoco>
